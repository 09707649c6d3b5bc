"""The layout stays what it claims: the layers and no-cycles contracts of pyproject.toml (import-linter),
the style and the no-print rule (ruff), the public API documented, and library imports without side effects
on matplotlib."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import orchestrator

from .conftest import REPO


def _tool(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def test_the_layers_hold_and_no_package_has_an_import_cycle():
    done = subprocess.run([_tool("lint-imports")], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "3 kept, 0 broken" in done.stdout, done.stdout[-2000:]


def test_import_linter_sees_a_cycle_when_there_is_one(tmp_path):
    """The contract is not vacuous: a copy of the package with one module importing its importer breaks it."""
    import shutil

    copy = tmp_path / "orchestrator"
    shutil.copytree(REPO / "orchestrator", copy, ignore=shutil.ignore_patterns("__pycache__"))
    with open(copy / "engine" / "schedule.py", "a") as f:
        f.write("\nfrom . import simulation  # noqa: E402,F401  (simulation imports schedule)\n")
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    done = subprocess.run([_tool("lint-imports")], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert done.returncode != 0 and "no import cycles among the modules of any package BROKEN" in done.stdout, \
        done.stdout[-3000:]


def test_import_linter_sees_a_law_that_imports_the_fmi_machinery(tmp_path):
    """The fmus layers are not vacuous: fmus.core importing fmus.fmi (a law that knows FMI) breaks them."""
    import shutil

    for package in ("orchestrator", "fmus"):
        shutil.copytree(REPO / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    with open(tmp_path / "fmus" / "core" / "mixer.py", "a") as f:
        f.write("\nfrom ..fmi import variables  # noqa: E402,F401\n")
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    done = subprocess.run([_tool("lint-imports")], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert done.returncode != 0 and "fmus layers: the blocks over the FMI machinery over the laws BROKEN" in \
        done.stdout, done.stdout[-3000:]
    assert "fmus.core.mixer -> fmus.fmi.variables" in done.stdout, done.stdout[-3000:]


def test_ruff_finds_nothing():
    done = subprocess.run([_tool("ruff"), "check", "orchestrator", "fmus", "tests", "benchmarks"], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:]


def test_every_public_name_is_there_and_documented():
    for name in orchestrator.__all__:
        value = getattr(orchestrator, name)
        assert inspect.getdoc(value), name
    for function in (orchestrator.simulate, orchestrator.run_sweep, orchestrator.load_system,
                     orchestrator.validate, orchestrator.compare):
        doc = inspect.getdoc(function)
        assert "Returns" in doc or "Returns:" in doc, function.__name__
    assert "Raises" in inspect.getdoc(orchestrator.simulate)


def test_importing_the_library_changes_no_matplotlib_state():
    """A notebook's backend and rcParams stay as they were after importing every module of the package."""
    script = """
import matplotlib
matplotlib.use("svg")
before = (matplotlib.get_backend(), dict(matplotlib.rcParams))
import pkgutil, importlib, orchestrator
for m in pkgutil.walk_packages(orchestrator.__path__, "orchestrator."):
    if not m.name.endswith("__main__"):
        importlib.import_module(m.name)
import sys
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
after = (matplotlib.get_backend(), dict(matplotlib.rcParams))
assert before[0] == after[0], (before[0], after[0])
changed = {k for k in before[1] if before[1][k] != after[1][k]}
assert not changed, changed
print("unchanged")
"""
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "unchanged" in done.stdout, done.stderr[-3000:]
