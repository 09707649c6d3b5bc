"""docs/own-block.md, the block kit's tutorial, runs as written and in its order: its sh lines (`quadcosim` and
`fmpy`) and its Python blocks, in a folder of their own with a copy of docs/my_pd_attitude.py, whose text the page
shows. The PD it writes flies the realistic loop in the ISMC's place, and less closely than the ISMC, as the page
says."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from .conftest import REPO

PAGE = REPO / "docs" / "own-block.md"
BLOCK_FILE = REPO / "docs" / "my_pd_attitude.py"


def _fenced(language: str) -> list[tuple[int, str]]:
    text = PAGE.read_text(encoding="utf-8")
    return [(m.start(), m.group(1)) for m in re.finditer(rf"```{language}\n(.*?)```", text, flags=re.S)]


def test_the_page_shows_the_block_file_as_it_is():
    (_, shown), *_ = _fenced("python")
    assert shown == BLOCK_FILE.read_text(encoding="utf-8")
    lines = [line for line in shown.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    assert len(lines) <= 40  # "a PD attitude controller in about 30 lines"


def test_the_tutorial_runs_as_written(built, tmp_path, monkeypatch):
    (tmp_path / "docs").mkdir()
    shutil.copy(BLOCK_FILE, tmp_path / "docs" / BLOCK_FILE.name)
    steps = sorted([(at, "sh", block) for at, block in _fenced("sh")]
                   + [(at, "python", block) for at, block in _fenced("python")[1:]])  # the first: the file itself
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for _, kind, block in steps:
        if kind == "python":
            exec(compile(block, str(PAGE.relative_to(REPO)), "exec"), namespace)  # noqa: S102 - the page's code
            continue
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            if not argv:
                continue
            exe = str(Path(sys.executable).with_name(argv[0]))  # the installed quadcosim, fmpy
            done = subprocess.run([exe, *argv[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=900)
            assert done.returncode == 0, (line, done.stdout[-2000:], done.stderr[-2000:])
            if argv[:2] == ["fmpy", "validate"]:
                assert "No problems found" in done.stdout
    assert (tmp_path / "results" / "own-block" / "stiffer" / "results.csv").is_file()
    pd, ismc = namespace["pd"], namespace["ismc"]
    assert pd.status == "ok" and ismc.status == "ok" and pd.rows == ismc.rows == 5001
    p, i = pd.metrics(), ismc.metrics()
    assert p.max_position_error_m < 0.5 and np.isfinite(p.rmse_phi_rad)  # it flies the helix
    assert i.max_attitude_error_rad < p.max_attitude_error_rad / 2  # "about four times less closely"
    assert np.max(np.abs(pd["AttitudeController.u2"])) > 0  # our law, not the template's zeros
