"""The package as a user gets it: the sdist and the wheel that `python -m build` makes (the wheel from the
sdist, so the sdist is complete), their metadata checked by twine, and the wheel installed with its extras
into a fresh virtual environment (no system site-packages, so a missing dependency shows) where the
"Install from a wheel" commands (docs/install.md) run as written in an empty folder and fly the checkout's numbers.

The sdist and the wheel are built once per test session and shared by the xdist workers (a lock, as for the
FMUs in conftest.py). Installing the wheel and its dependencies into the new environment takes about half a
minute with pip's cache warm (31 s measured); an environment with the system site-packages would be
quicker but would hide a missing dependency."""

from __future__ import annotations

import fcntl
import os
import re
import shlex
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path
from typing import Iterator

import pytest

import fmus
from orchestrator import simulate
from orchestrator.ssp.model import NS

from .conftest import FMU_NAMES, REPO
from .helpers import snapshot

pytestmark = pytest.mark.slow  # builds the sdist and the wheel, installs them in fresh environments

VERSION = fmus.__version__
WHEEL = f"quadcosim-{VERSION}-py3-none-any.whl"
SDIST = f"quadcosim-{VERSION}.tar.gz"
SHIPPED = sorted(p.relative_to(REPO / "ssp").as_posix() for p in (REPO / "ssp").rglob("*")
                 if p.suffix in (".ssd", ".ssv", ".toml"))
EXTRAS = "sweep,analysis,interop"


def _clean_env(**extra: str) -> dict[str, str]:
    """This environment without the test venv's marks (so nothing of the checkout's install leaks in)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME",
                                                            "QUADCOSIM_HOME", "XDG_CACHE_HOME")}
    venv_bin = str(Path(sys.executable).parent)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != venv_bin)
    env.update(extra)
    return env


def _shared(tmp_path_factory, name: str) -> Path:
    """A folder shared by the xdist workers of this session (each has its own base temp below the shared one)."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    folder = root / name
    folder.mkdir(exist_ok=True)
    return folder


def _once(folder: Path, make) -> None:
    """Run `make()` unless an earlier worker did; one worker at a time."""
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".done").exists():
            make()
            (folder / ".done").write_text("")


@pytest.fixture(scope="session")
def dist(tmp_path_factory) -> Path:
    """dist/ with the sdist and the wheel, as `python -m build` makes them (the wheel built from the sdist),
    from a copy of the project's files."""
    folder = _shared(tmp_path_factory, "dist")

    def make() -> None:
        tmp, source = folder / "tmp", folder / "source"
        tmp.mkdir()
        for rel in _tracked_files():  # a clean copy: no egg-info of an earlier build in the tree to fill gaps
            (source / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / rel, source / rel)
        done = subprocess.run([sys.executable, "-m", "build", "--outdir", str(folder / "out"), str(source)],
                              capture_output=True, text=True, timeout=600, env=_clean_env(TMPDIR=str(tmp)))
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        assert f"Successfully built {SDIST} and {WHEEL}" in done.stdout, done.stdout[-2000:]

    _once(folder, make)
    return folder / "out"


@pytest.fixture
def wheel_venv(dist, tmp_path) -> Iterator[Path]:
    """A fresh virtual environment with the wheel and its extras installed from the configured index
    (removed afterwards: it takes about 560 MB)."""
    venv = tmp_path / "venv"
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300, env=_clean_env())
        done = subprocess.run([str(venv / "bin" / "pip"), "install", "-q", f"{dist / WHEEL}[{EXTRAS}]"],
                              capture_output=True, text=True, timeout=900, env=_clean_env())
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        yield venv
    finally:
        shutil.rmtree(venv, ignore_errors=True)


def _tracked_files() -> list[str]:
    """The project's files: what git tracks, or (in an unpacked sdist, without git) every file there."""
    if (REPO / ".git").exists():
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True, timeout=60).stdout
        return sorted(f for f in out.decode().split("\0") if f and (REPO / f).is_file())
    skip = {".venv", "build", "dist", "results", "__pycache__", ".pytest_cache", ".hypothesis"}
    return sorted(p.relative_to(REPO).as_posix() for p in REPO.rglob("*") if p.is_file()
                  and not skip & set(p.relative_to(REPO).parts) and ".egg-info" not in p.as_posix()
                  and p.name not in ("PKG-INFO", "setup.cfg"))


def test_the_sdist_holds_every_file_of_the_project_and_nothing_built(dist):
    with tarfile.open(dist / SDIST) as sdist:
        names = {n.split("/", 1)[1] for n in sdist.getnames() if "/" in n}
    missing = [f for f in _tracked_files() if f not in names]
    assert missing == [], missing[:20]
    assert not [n for n in names if n.endswith((".fmu", ".ssp", ".pyc")) or n.startswith(("build/", ".venv/"))]


def test_the_wheel_carries_the_systems_parameter_sets_sweeps_and_every_module(dist):
    with zipfile.ZipFile(dist / WHEEL) as wheel:
        names = set(wheel.namelist())
        metadata = wheel.read(f"quadcosim-{VERSION}.dist-info/METADATA").decode()
        entry_points = wheel.read(f"quadcosim-{VERSION}.dist-info/entry_points.txt").decode()
        for rel in SHIPPED:  # as package data, byte for byte
            assert wheel.read(f"orchestrator/systems/{rel}") == (REPO / "ssp" / rel).read_bytes(), rel
    modules = sorted(p.relative_to(REPO).as_posix() for package in ("fmus", "orchestrator")
                     for p in [*(REPO / package).rglob("*.py"), *(REPO / package).rglob("*.pxd")])  # and the laws' types
    assert [m for m in modules if m not in names] == []
    assert "orchestrator/py.typed" in names  # PEP 561: users' type checkers read the annotations
    assert not [n for n in names if n.startswith(("tests/", "ssp/", "benchmarks/", "docs/")) or n.endswith(".fmu")]
    assert f"\nVersion: {VERSION}\n" in metadata and "\nRequires-Dist: platformdirs" in metadata
    assert "Description-Content-Type: text/markdown" in metadata and "## Things to try" in metadata  # the README
    assert "quadcosim = orchestrator.cli:main" in entry_points


def test_twine_finds_the_metadata_of_both_valid(dist):
    done = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", str(dist / SDIST), str(dist / WHEEL)],
                          capture_output=True, text=True, timeout=300, env=_clean_env())
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert done.stdout.count("PASSED") == 2, done.stdout


def documented_wheel_commands() -> list[str]:
    """The `quadcosim` lines of docs/install.md, "Install from a wheel", as written."""
    page = (REPO / "docs" / "install.md").read_text(encoding="utf-8")
    section = page.split("# Install from a wheel\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```text\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 2 and f"dist/{WHEEL}[{EXTRAS}]" in blocks[0], blocks
    return [line.strip() for line in blocks[1].splitlines() if line.strip().startswith("quadcosim ")]


def test_the_installed_wheel_builds_and_flies_in_an_empty_folder(wheel_venv, built, tmp_path):
    """The documented commands in an empty folder, with HOME there too (the FMUs go to ~/.cache/quadcosim/),
    and a private TMPDIR that every command leaves empty; the FMUs and the numbers are the checkout's."""
    cwd, home, tmp = tmp_path / "empty", tmp_path / "home", tmp_path / "tmp"
    for folder in (cwd, home, tmp):
        folder.mkdir()
    env = _clean_env(HOME=str(home), TMPDIR=str(tmp), QUADCOSIM_DEBUG="",
                     PATH=f"{wheel_venv / 'bin'}{os.pathsep}{_clean_env()['PATH']}")
    cache = home / ".cache" / "quadcosim" / VERSION

    def run(*argv: str, code: int = 0) -> subprocess.CompletedProcess:
        done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == code, (argv, done.stdout[-2000:], done.stderr[-3000:])
        assert "Traceback" not in done.stderr and "internal error" not in done.stderr, done.stderr[-3000:]
        assert sorted(snapshot(tmp)) == [], (argv, sorted(snapshot(tmp)))
        return done

    python = str(wheel_venv / "bin" / "python")
    where = run(python, "-c", "import orchestrator, fmus; print(orchestrator.__file__); print(fmus.__file__)")
    assert all(Path(p).is_relative_to(wheel_venv) for p in where.stdout.split()), where.stdout  # not the checkout's

    early = run("quadcosim", "run", "--stop-time", "0.1", "--quiet", code=2)
    assert "FMU not found (run `quadcosim build`" in early.stderr and str(cache) in early.stderr, early.stderr

    commands = documented_wheel_commands()
    assert [c.split()[1] for c in commands] == ["build", "run", "compare", "sweep", "validate", "diagram", "init",
                                                "run"]
    outputs = {}
    for command in commands:
        outputs[command] = run(*shlex.split(command, comments=True)).stdout

    for name in FMU_NAMES:  # reproducible builds: the wheel's sources give the checkout's FMUs
        assert (cache / "build" / "fmus" / f"{name}.fmu").read_bytes() == (built / "fmus" / f"{name}.fmu").read_bytes()
    assert f"built {cache / 'build' / 'fmus' / 'QuadrotorPlant.fmu'}" in outputs[commands[0]]
    for rel in SHIPPED:
        assert (cache / "ssp" / rel).read_bytes() == (REPO / "ssp" / rel).read_bytes(), rel
    assert len((cwd / "results" / "results.csv").read_text().splitlines()) == 30002  # 30 s at 1 ms, and the header
    assert sorted(p.name for p in (cwd / "results").glob("*.png")) == ["attitude.png", "controls.png", "rotors.png",
                                                                   "sliding_variables.png", "tracking_3d.png",
                                                                   "tracking_xy.png"]
    summary = (cwd / "results" / "compare-short" / "summary.csv").read_text().splitlines()
    assert len(summary) == 6 and all(",ok," in row for row in summary[1:]), summary
    sweep = (cwd / "results" / "sweep-quick" / "results.csv").read_text().splitlines()
    assert len(sweep) == 7 and all(",ok," in row for row in sweep[1:]), sweep
    assert f"{cache / 'ssp' / 'SystemStructure.ssd'}: no problems found" in outputs["quadcosim validate"]
    svg = (cwd / "fig3.svg").read_text()
    assert all(name in svg for name in ("Reference", "PositionController", "AttitudeController", "Plant"))
    pid = (cwd / "my-loop" / "PidAttitude.ssd").read_text()
    assert f'source="{cache / "build" / "fmus" / "PidAttitudeController.fmu"}"' in pid
    assert f'xmlns:ssd="{NS["ssd"]}"' in pid
    assert len((cwd / "results" / "pid" / "results.csv").read_text().splitlines()) == 5002

    # the other engines read the plain files themselves: the home's copy, and a copy of init's (absolute sources)
    run("quadcosim", "run", "--engine", "libcosim", "--stop-time", "0.5", "--quiet", "--no-plots", "--out", "lc")
    assert len((cwd / "lc" / "results.csv").read_text().splitlines()) == 502
    run("quadcosim", "run", "my-loop/Wind.ssd", "--engine", "fmpy-ssp", "--stop-time", "0.5", "--quiet", "--no-plots",
        "--out", "fs")
    assert len((cwd / "fs" / "results.csv").read_text().splitlines()) == 501  # fmpy's runner records no t = 0
    run("quadcosim", "pack", "PidAttitude", "--out", "pid.ssp")
    assert "pid.ssp: no problems found" in run("quadcosim", "validate", "pid.ssp").stdout

    # the same flight from the wheel's command line, its Python API with no path, and the checkout: one result
    run("quadcosim", "run", "--stop-time", "1", "--quiet", "--no-plots", "--out", "short")
    api = run(python, "-c", "from orchestrator import simulate\n"
                            "r = simulate(stop_time=1, output='api.csv')\nprint(r.status, r.rows)")
    assert api.stdout.split() == ["ok", "1001"], api.stdout
    checkout_csv = tmp_path / "checkout.csv"
    simulate(REPO / "ssp" / "SystemStructure.ssd", stop_time=1, output=checkout_csv)
    assert (cwd / "short" / "results.csv").read_bytes() == checkout_csv.read_bytes()
    assert (cwd / "api.csv").read_bytes() == checkout_csv.read_bytes()
