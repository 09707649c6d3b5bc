"""Shared fixtures: the project's FMUs and .ssp are built once per test session (xdist-safe)."""

from __future__ import annotations

import fcntl
import os
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# the suite works on this checkout's ssp/ and build/: a home named for a user's own runs must not redirect it
os.environ.pop("QUADCOSIM_HOME", None)
BUILD = REPO / "build"
FMU_NAMES = ("QuadrotorPlant", "IsmcAttitudeController", "PdPositionController", "ReferenceTrajectory",
             "PidAttitudeController", "WindDisturbance", "SuperTwistingAttitudeController", "ControlAllocator",
             "MotorDynamics", "SensorModel", "AttitudeEstimator", "LqgAttitudeController", "IndiAttitudeController",
             "LoopInjection")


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


#: set (to 1) by .ci/run: a test whose optional outside resource is missing fails instead of skipping, so CI
#: runs every test and cannot pass by skipping
REQUIRE_ALL_VARIABLE = "QUADCOSIM_TEST_REQUIRE_ALL"


def need(what: str, present: bool, how: str, *, ci_provides: bool = True) -> None:
    """Go on only with an optional outside resource (a third-party source, valgrind, cmake): without it the
    calling test skips with `how` to provide it, or fails where REQUIRE_ALL_VARIABLE is set (CI). A resource
    our CI cannot provide (`ci_provides=False`: OMSimulator, built from source on a developer's machine) always
    skips, saying so."""
    if present:
        return
    message = f"{what} is not available: {how}"
    if not ci_provides:
        pytest.skip(f"{message} (our CI does not provide it, so this test skips there too)")
    if os.environ.get(REQUIRE_ALL_VARIABLE, "") not in ("", "0"):
        pytest.fail(f"{message} ({REQUIRE_ALL_VARIABLE} is set, so a missing resource is a failure)", pytrace=False)
    pytest.skip(message)


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 600):
    """Run the installed `quadcosim` console script as a user would; returns the CompletedProcess."""
    import subprocess

    exe = Path(sys.executable).with_name("quadcosim")
    return subprocess.run([str(exe), *args], cwd=cwd or REPO, capture_output=True, text=True, timeout=timeout)


#: the Modelica Reference FMUs' source (https://github.com/modelica/Reference-FMUs), for the third-party tests:
#: the folder this variable names, else the copy our CI keeps beside the checkout
REFERENCE_FMUS_VARIABLE = "QUADCOSIM_REFERENCE_FMUS"


def reference_fmus_source() -> Path:
    named = os.environ.get(REFERENCE_FMUS_VARIABLE)
    return Path(named) if named else REPO.parent / "shared" / "third_party" / "Reference-FMUs"


def _build_reference_fmus(fmi_version: int) -> Path:
    """The Modelica Reference FMUs of one FMI version, built with CMake once (cached by the source's hash)."""
    import hashlib
    import subprocess

    source = reference_fmus_source()
    need(f"the Reference FMUs' source ({source})", (source / "CMakeLists.txt").is_file(),
         f"clone https://github.com/modelica/Reference-FMUs and set {REFERENCE_FMUS_VARIABLE} to its folder")
    cmake = shutil.which("cmake")
    need("cmake", cmake is not None, "install it (Debian: apt-get install cmake; or pip install cmake)")
    digest = hashlib.sha256()
    for path in sorted(p for p in source.rglob("*") if p.is_file() and "build" not in p.relative_to(source).parts):
        digest.update(path.relative_to(source).as_posix().encode() + path.read_bytes())
    out = BUILD / "reference-fmus" / f"fmi{fmi_version}"
    stamp = out / "source.sha256"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.parent / f".fmi{fmi_version}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # xdist workers build one at a time
        if stamp.exists() and stamp.read_text() == digest.hexdigest() and (out / "fmus").is_dir():
            return out / "fmus"
        shutil.rmtree(out, ignore_errors=True)
        flags = ["-DCMAKE_C_FLAGS=-Wno-error=stringop-truncation"] if fmi_version == 3 else []
        assert cmake is not None
        subprocess.run([cmake, "-S", str(source), "-B", str(out), f"-DFMI_VERSION={fmi_version}",
                        "-DCMAKE_BUILD_TYPE=Release", *flags], check=True, capture_output=True, timeout=600)
        subprocess.run([cmake, "--build", str(out), "-j2"], check=True, capture_output=True, timeout=900)
        stamp.write_text(digest.hexdigest())
    return out / "fmus"


@pytest.fixture(scope="session")
def reference_fmus() -> dict[str, Path]:
    """name -> .fmu of the FMI 2.0 Reference FMUs (BouncingBall, Dahlquist, Feedthrough, Resource, Stair, VanDerPol)."""
    return {p.stem: p for p in sorted(_build_reference_fmus(2).glob("*.fmu"))}


@pytest.fixture(scope="session")
def reference_fmus3() -> dict[str, Path]:
    """name -> .fmu of the FMI 3.0 Reference FMUs (-DFMI_VERSION=3: also Clocks and StateSpace)."""
    return {p.stem: p for p in sorted(_build_reference_fmus(3).glob("*.fmu"))}


@pytest.fixture(scope="session")
def fmu3_paths(built: Path) -> dict[str, Path]:
    """name -> build/fmus3/<name>.fmu, the FMI 3.0 FMUs of the same blocks."""
    return {name: built / "fmus3" / f"{name}.fmu" for name in FMU_NAMES}


@pytest.fixture(scope="session")
def faulty_system(built, tmp_path_factory) -> Path:
    """The default loop plus a component `Faulty` (tests/faulty_fmu.py) that fails when told to."""
    from lxml import etree

    from .faulty_fmu import build_faulty_fmu
    from .helpers import SSD, edited_copy

    ssc = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
    folder = tmp_path_factory.mktemp("faulty")
    fmu = build_faulty_fmu(folder / "fmu")

    def add(root):
        elements = root.find(f"{SSD}System/{SSD}Elements")
        comp = etree.SubElement(elements, f"{SSD}Component", name="Faulty", type="application/x-fmu-sharedlibrary",
                                source=str(fmu))
        y = etree.SubElement(etree.SubElement(comp, f"{SSD}Connectors"), f"{SSD}Connector", name="y", kind="output")
        etree.SubElement(y, f"{ssc}Real", unit="s")

    return edited_copy(folder, add, name="faulty.ssd")
