"""Shared fixtures: the project's FMUs and .ssp are built once per test session (xdist-safe)."""

from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# the suite works on this checkout's ssp/ and build/: a home named for a user's own runs must not redirect it
os.environ.pop("QUADCOSIM_HOME", None)
BUILD = REPO / "build"
FMU_NAMES = ("QuadrotorPlant", "IsmcAttitudeController", "PdPositionController", "ReferenceTrajectory",
             "PidAttitudeController", "WindDisturbance")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def built() -> Path:
    """`quadcosim build --container` into the repository's build/ (what the .ssd files in ssp/ reference)."""
    BUILD.mkdir(exist_ok=True)
    with open(BUILD / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # xdist workers build one at a time; builds are reproducible
        from orchestrator.cli import main

        cwd = os.getcwd()
        os.chdir(REPO)
        try:
            assert main(["build", "--container"]) == 0
        finally:
            os.chdir(cwd)
    return BUILD


@pytest.fixture(scope="session")
def fmu_paths(built: Path) -> dict[str, Path]:
    return {name: built / "fmus" / f"{name}.fmu" for name in FMU_NAMES}


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 600):
    """Run the installed `quadcosim` console script as a user would; returns the CompletedProcess."""
    import subprocess

    exe = Path(sys.executable).with_name("quadcosim")
    return subprocess.run([str(exe), *args], cwd=cwd or REPO, capture_output=True, text=True, timeout=timeout)
