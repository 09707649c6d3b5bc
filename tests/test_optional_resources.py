"""A test whose optional outside resource is missing (the Reference FMUs' source, valgrind, cmake) skips on a
user's clone, saying how to provide it, and fails under CI, which sets QUADCOSIM_TEST_REQUIRE_ALL (.ci/run):
shown on a real third-party test, run in a pytest of its own with the source pointed at a missing folder. A
resource CI cannot provide (OMSimulator) skips even there."""

from __future__ import annotations

import os
import subprocess
import sys

from .conftest import REFERENCE_FMUS_VARIABLE, REPO, REQUIRE_ALL_VARIABLE

THIRD_PARTY_TEST = "tests/test_fmi3.py::test_each_fmi3_reference_fmu_alone_equals_fmpy[Dahlquist]"


def _pytest(tmp_path, test: str = THIRD_PARTY_TEST, **env: str) -> subprocess.CompletedProcess:
    environment = {k: v for k, v in os.environ.items() if k not in (REQUIRE_ALL_VARIABLE, "PYTEST_XDIST_WORKER")}
    environment.update({REFERENCE_FMUS_VARIABLE: str(tmp_path / "no-such-folder"), **env})
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rsE", "-p", "no:cacheprovider", "-p", "no:xdist",
                           "-o", "addopts=", test], cwd=REPO, env=environment, capture_output=True,
                          text=True, timeout=300)


def test_a_missing_resource_skips_with_how_to_provide_it(tmp_path):
    done = _pytest(tmp_path)
    assert done.returncode == 0, done.stdout[-2000:]
    assert "1 skipped" in done.stdout and "passed" not in done.stdout, done.stdout[-2000:]
    assert f"set {REFERENCE_FMUS_VARIABLE} to its folder" in done.stdout, done.stdout[-2000:]


def test_under_ci_a_missing_resource_is_a_failure(tmp_path):
    done = _pytest(tmp_path, **{REQUIRE_ALL_VARIABLE: "1"})
    assert done.returncode == 1, done.stdout[-2000:]
    assert "1 error" in done.stdout and "skipped" not in done.stdout, done.stdout[-2000:]
    assert f"{REQUIRE_ALL_VARIABLE} is set" in done.stdout, done.stdout[-2000:]


def test_ci_requires_every_resource():
    """.ci/run turns the skips into failures and names the source our CI keeps."""
    ci = (REPO / ".ci" / "run").read_text()
    assert f"export {REQUIRE_ALL_VARIABLE}=1" in ci and REFERENCE_FMUS_VARIABLE in ci


def test_a_resource_ci_cannot_provide_skips_even_under_ci(tmp_path):
    from .test_omsimulator import OMSIMULATOR_VARIABLE

    done = _pytest(tmp_path, "tests/test_omsimulator.py", **{REQUIRE_ALL_VARIABLE: "1",
                                                             OMSIMULATOR_VARIABLE: str(tmp_path / "no-such-folder")})
    assert done.returncode == 0, done.stdout[-2000:]
    assert "1 skipped" in done.stdout and "passed" not in done.stdout and "error" not in done.stdout, done.stdout
    assert "our CI does not provide it" in done.stdout and OMSIMULATOR_VARIABLE in done.stdout, done.stdout[-2000:]
