"""The README's commands run as written, and the interface tables match the blocks."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from fmus.interface_doc import document

from .conftest import REPO

README = (REPO / "README.md").read_text(encoding="utf-8")


def readme_commands() -> list:
    """Every `quadcosim ...` or `fmpy ...` line of the README's sh blocks (the set-up block excluded), each
    marked with its block: a block's lines may use what the lines before them wrote (a saved state, the
    container FMU), so under `-n 2` they run on one worker in their order (`--dist loadgroup`, pyproject)."""
    commands = []
    for number, block in enumerate(re.findall(r"```sh\n(.*?)```", README, flags=re.S)):
        for line in block.splitlines():
            line = line.strip()
            if line.startswith(("quadcosim ", "fmpy ")) or line == "quadcosim run":
                commands.append(pytest.param(line, marks=pytest.mark.xdist_group(f"readme-sh-block-{number}")))
    return commands


def test_readme_opens_with_the_install_and_the_test_command():
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    assert "pip install -e" in blocks[0] and "quadcosim run" in blocks[0]
    assert blocks[1].strip() == ".venv/bin/python -m pytest -q -n 2"
    ci = (REPO / ".ci" / "run").read_text()
    assert blocks[0].strip() in ci and blocks[1].strip() in ci


def test_the_interface_tables_are_up_to_date():
    assert (REPO / "docs" / "blocks.md").read_text(encoding="utf-8") == document()


def test_readme_lines_that_read_an_earlier_output_share_its_block():
    """What keeps test_readme_command_runs in order under -n 2: a state a line starts from is saved earlier
    in the same sh block, and the run is grouped with it."""
    params = readme_commands()
    group = {p.values[0]: p.marks[0].args[0] for p in params}
    assert len(set(group.values())) > 1 and "--dist loadgroup" in (REPO / "pyproject.toml").read_text()
    lines = list(group)
    starts = [(i, line.split("--start-from ")[1].split()[0]) for i, line in enumerate(lines) if "--start-from " in line]
    assert starts, "the README shows --start-from"
    for i, state in starts:
        savers = [j for j, line in enumerate(lines[:i]) if f"--save-state {state}" in line]
        assert savers and group[lines[savers[-1]]] == group[lines[i]], lines[i]


@pytest.mark.slow
@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_runs(built, command):
    argv = shlex.split(command, comments=True)
    exe = Path(sys.executable).with_name(argv[0])
    if argv[1] == "animate" and not (REPO / argv[2] / "results.csv").exists():  # it animates an earlier run's
        subprocess.run([str(exe), "run", "ssp/Realistic.ssd", "--stop-time", "5", "--out", argv[2], "--no-plots",
                        "--quiet"], cwd=REPO, check=True, capture_output=True, timeout=900)
    done = subprocess.run([str(exe), *argv[1:]], cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    if argv[0] == "fmpy" and argv[1] == "validate":
        assert "No problems found" in done.stdout
    for i, arg in enumerate(argv):  # every output the command names exists and is not empty
        if arg in ("--out", "--output-file") and i + 1 < len(argv):
            out = REPO / argv[i + 1]
            assert out.exists() and (out.is_dir() or out.stat().st_size > 0), out


def test_the_readme_python_example_runs(built, monkeypatch):
    """The README's Python block, as written, from the repository root (the 'Reinforcement learning' section's
    is tests/test_rl.py's)."""
    rl = re.search(r"^## Reinforcement learning\n.*?(?=^## |\Z)", README, flags=re.S | re.M)
    blocks = re.findall(r"```python\n(.*?)```", README if rl is None else README.replace(rl.group(0), ""), flags=re.S)
    assert blocks, "the README has no Python example"
    monkeypatch.chdir(REPO)
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the documented example itself
        r = namespace["r"]
        assert r.status == "ok" and r.rows == 5001 and r.metrics().rmse_x_m > 0


def test_the_quickstart_notebook_runs(built):
    """docs/quickstart.ipynb executed in a fresh kernel (nbclient): every cell runs, its asserts hold."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(REPO / "docs" / "quickstart.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(REPO / "docs")}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "ok 5001 rows" in text and "sign " in text and "sat " in text
    shown = [o for o in outputs if o.output_type in ("display_data", "execute_result")]
    assert sum("image/png" in o.data for o in shown) >= 2  # the 3-D tracking and the torques (Figure objects)
    assert any("application/vnd.plotly.v1+json" in o.data for o in shown)  # fmpy's plot_result of r.values
