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


def readme_commands() -> list[str]:
    """Every `quadcosim ...` or `fmpy ...` line of the README's sh blocks (the set-up block excluded)."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", README, flags=re.S):
        for line in block.splitlines():
            line = line.strip()
            if line.startswith(("quadcosim ", "fmpy ")) or line == "quadcosim run":
                commands.append(line)
    return commands


def test_readme_opens_with_the_install_and_the_test_command():
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    assert "pip install -e" in blocks[0] and "quadcosim run" in blocks[0]
    assert blocks[1].strip() == ".venv/bin/python -m pytest -q -n 2"
    ci = (REPO / ".ci" / "run").read_text()
    assert blocks[0].strip() in ci and blocks[1].strip() in ci


def test_the_interface_tables_are_up_to_date():
    assert (REPO / "docs" / "blocks.md").read_text(encoding="utf-8") == document()


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_runs(built, command):
    argv = shlex.split(command, comments=True)
    exe = Path(sys.executable).with_name(argv[0])
    done = subprocess.run([str(exe), *argv[1:]], cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    if argv[0] == "fmpy" and argv[1] == "validate":
        assert "No problems found" in done.stdout
    for i, arg in enumerate(argv):  # every output the command names exists and is not empty
        if arg in ("--out", "--output-file") and i + 1 < len(argv):
            out = REPO / argv[i + 1]
            assert out.exists() and (out.is_dir() or out.stat().st_size > 0), out
