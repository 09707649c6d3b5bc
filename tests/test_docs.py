"""The documented commands run as written (the README's and every guide's in docs/), the notebook runs, the
site builds with `mkdocs build --strict`, and the interface tables match the blocks."""

from __future__ import annotations

import importlib
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from fmus.interface_doc import document

from .conftest import REPO

README = (REPO / "README.md").read_text(encoding="utf-8")
DOCS = REPO / "docs"
# the hand-written pages whose examples run: the README and docs/ without docs/results/ (what commands wrote)
GUIDES = [REPO / "README.md", *sorted(p for p in DOCS.rglob("*.md") if "results" not in p.relative_to(DOCS).parts)]


def _blocks(path: Path, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)


def documented_commands() -> list:
    """Every `quadcosim ...` or `fmpy ...` line of the sh blocks of the README and the guides, once (a command
    shown on two pages runs where it is first shown: two runs would write one folder at once), each marked with its page and block: a block's lines may use
    what the lines before them wrote (a saved state, the container FMU), so under `-n 2` they run on one worker
    in their order (`--dist loadgroup`, pyproject)."""
    commands, seen = [], set()
    for page in GUIDES:
        name = page.relative_to(REPO).as_posix()
        if page.name == "own-block.md":  # a tutorial run in its order by tests/test_own_block.py
            continue
        for number, block in enumerate(_blocks(page, "sh")):
            folders: tuple[str, ...] = ()
            for line in block.splitlines():
                line = line.strip()
                command = tuple(shlex.split(line, comments=True))  # the same command, commented otherwise
                if line.startswith("mkdir -p "):  # folders the block's next lines write into, as a shell makes them
                    folders += command[2:]
                elif (line.startswith(("quadcosim ", "fmpy ")) or line == "quadcosim run") and command not in seen:
                    seen.add(command)
                    commands.append(pytest.param(line, folders, marks=pytest.mark.xdist_group(f"sh-{name}-{number}")))
    return commands


def test_readme_opens_with_the_install_and_the_test_command():
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    assert "pip install -e" in blocks[0] and "quadcosim run" in blocks[0]
    assert blocks[1].strip() == ".venv/bin/python -m pytest -q -n 2"
    ci = (REPO / ".ci" / "run").read_text()
    assert blocks[0].strip() in ci and blocks[1].strip() in ci


def test_the_interface_tables_are_up_to_date():
    assert (REPO / "docs" / "blocks.md").read_text(encoding="utf-8") == document()


def test_documented_lines_that_read_an_earlier_output_share_its_block():
    """What keeps test_documented_command_runs in order under -n 2: a state a line starts from is saved earlier
    in the same sh block, and the run is grouped with it."""
    params = documented_commands()
    group = {p.values[0]: p.marks[0].args[0] for p in params}
    assert len(set(group.values())) > 1 and "--dist loadgroup" in (REPO / "pyproject.toml").read_text()
    lines = list(group)
    starts = [(i, line.split("--start-from ")[1].split()[0]) for i, line in enumerate(lines) if "--start-from " in line]
    assert starts, "the docs show --start-from"
    for i, state in starts:
        savers = [j for j, line in enumerate(lines[:i]) if f"--save-state {state}" in line]
        assert savers and group[lines[savers[-1]]] == group[lines[i]], lines[i]


def test_the_examples_moved_to_the_guides_are_collected():
    """The commands that moved from the README to the guides are still run: the command line's, the blocks',
    the other tools' (a page that shows only lines run elsewhere, e.g. getting-started.md, is not listed)."""
    pages = {p.values[0]: p.marks[0].args[0] for p in documented_commands()}
    shown = {group.split("-", 1)[1].rsplit("-", 1)[0] for group in pages.values()}
    assert {"README.md", "docs/cli.md", "docs/fmus.md", "docs/interop.md"} <= shown, shown
    commands = [shlex.split(line, comments=True) for line in pages]
    assert len(commands) > 30 and ["quadcosim", "build", "--container"] in commands and ["quadcosim", "run"] in commands


@pytest.mark.slow
@pytest.mark.parametrize("command, folders", documented_commands())
def test_documented_command_runs(built, command, folders):
    argv = shlex.split(command, comments=True)
    for folder in folders:  # the block's `mkdir -p` lines before it
        (REPO / folder).mkdir(parents=True, exist_ok=True)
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


def _flight_blocks(page: Path) -> list[str]:
    """The Python blocks of a page that fly a system (`r = simulate(...)`); the reinforcement-learning ones (docs/rl.md
    and the README's 'Reinforcement learning' section) are tests/test_rl.py's, the block tutorial's (docs/own-block.md)
    tests/test_own_block.py's."""
    if page.name in ("rl.md", "own-block.md"):
        return []
    text = page.read_text(encoding="utf-8")
    text = re.sub(r"^## Reinforcement learning\n.*?(?=^## |\Z)", "", text, flags=re.S | re.M)
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


PYTHON_EXAMPLES = [pytest.param(page, number, id=f"{page.relative_to(REPO).as_posix()}-{number}")
                   for page in GUIDES for number, _ in enumerate(_flight_blocks(page))]


def test_the_readme_and_the_python_guide_show_python():
    assert {p.values[0].name for p in PYTHON_EXAMPLES} >= {"README.md", "python.md"}


@pytest.mark.parametrize("page, number", PYTHON_EXAMPLES)
def test_the_python_examples_run(built, monkeypatch, page, number):
    """Each Python block of the README and the guides, as written, from the repository root: each flies 5 s."""
    block = _flight_blocks(page)[number]
    monkeypatch.chdir(REPO)
    namespace: dict = {}
    exec(compile(block, str(page.relative_to(REPO)), "exec"), namespace)  # noqa: S102 - the documented example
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


def test_the_site_builds_strict_and_offline(tmp_path):
    """`mkdocs build --strict` (every warning fails: a broken link or anchor, a page missing from the nav, a
    docstring griffe cannot read), into a temporary folder; the pages load nothing from another site and the
    build leaves nothing in the work tree. About 10-20 s on this machine."""
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # Material's banner, not a warning of ours
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=REPO,
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-5000:]
    assert "WARNING" not in done.stderr, done.stderr[-5000:]
    pages = {p.relative_to(site).as_posix(): p.read_text(encoding="utf-8") for p in site.rglob("*.html")}
    for page in ("index.html", "cli/index.html", "quickstart/index.html", "reference/api/index.html",
                 "reference/laws/index.html", "blocks/index.html", "results/study/report/index.html"):
        assert page in pages, sorted(pages)
    assert "orchestrator.api.simulate" in pages["reference/api/index.html"]
    assert "stop_time" in pages["reference/api/index.html"]  # simulate's parameters, from its docstring
    assert "fmus.core.ismc.ismc_step" in pages["reference/laws/index.html"]
    assert "quick start" in pages["quickstart/index.html"] and "load_system" in pages["quickstart/index.html"]
    external = [(page, m) for page, html in pages.items()
                for m in re.findall(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)=\"(?:https?:)?//[^\"]+", html)]
    assert external == []
    assert not (REPO / ".cache" / "mkdocs-jupyter").exists() and not (REPO / "site").exists()


def test_the_api_reference_shows_every_public_name():
    """docs/reference/api.md documents exactly `orchestrator.__all__`, each name from the module that defines it."""
    import orchestrator

    text = (DOCS / "reference" / "api.md").read_text(encoding="utf-8")
    shown = re.findall(r"^::: ([\w.]+)$", text, flags=re.M)
    names = [path.rpartition(".")[2] for path in shown]
    assert sorted(names) == sorted(orchestrator.__all__)
    for path in shown:
        module, _, name = path.rpartition(".")
        assert getattr(importlib.import_module(module), name) is getattr(orchestrator, name), path


def test_the_laws_reference_shows_every_module_of_fmus_core():
    text = (DOCS / "reference" / "laws.md").read_text(encoding="utf-8")
    shown = set(re.findall(r"^::: fmus\.core\.(\w+)$", text, flags=re.M))
    modules = {p.stem for p in (REPO / "fmus" / "core").glob("*.py") if p.stem != "__init__"}
    assert shown == modules


def test_the_readme_links_resolve():
    """The README is not part of the site (GitHub and the package index show it): its relative links are
    checked here, since the docs moved under docs/ and docs/results/."""
    targets = [t.split("#", 1)[0] for t in re.findall(r"\]\(([^)\s]+)\)", README) if "://" not in t]
    assert len(targets) > 15
    missing = [t for t in targets if t and not (REPO / t).exists()]
    assert missing == []


def test_no_escaped_pipe_inside_code_on_a_page():
    r"""GitHub needs `\|` for a pipe in a table cell, but the site's Markdown keeps the backslash inside a code
    span: write such options as --help does, `--format {csv,parquet}`."""
    found = []
    for page in GUIDES[1:]:
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)  # the fenced blocks
        found += [(page.name, span) for span in re.findall(r"`[^`\n]*`", text) if "\\|" in span]
    assert found == []
