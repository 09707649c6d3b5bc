"""Every verb leaves the temporary directory as it found it: each one runs as a user would, in its own
process with a private TMPDIR, which must be empty afterwards (also after a failed run; Ctrl-C is checked in
test_run_faults.py). Between them they make every kind of work folder: FMU extraction, .ssp reading and
packing, validation, the diagram, the other engines, the container build, process pools and Dask."""

from __future__ import annotations

import pytest

from .conftest import REPO
from .helpers import Sandbox

SSD = str(REPO / "ssp" / "SystemStructure.ssd")
SSP = str(REPO / "build" / "quadrotor.ssp")
QUICK = str(REPO / "ssp" / "sweeps" / "quick.toml")

VERBS = {
    "build": ["build", "--out-dir", "out/build"],
    "build --container": ["build", "--container", "--out-dir", "out/build"],
    "init": ["init", "out/mine"],
    "pack": ["pack", SSD, "--out", "out/packed.ssp"],
    "pack by name": ["pack", "PidAttitude", "--out", "out/pid.ssp"],
    "validate an .ssd": ["validate"],
    "validate an .ssp": ["validate", SSP],
    "run": ["run", "--stop-time", "0.5", "--out", "out", "--quiet"],
    "run an .ssp": ["run", SSP, "--stop-time", "0.5", "--out", "out", "--quiet", "--no-plots"],
    "run on libcosim": ["run", SSP, "--engine", "libcosim", "--stop-time", "0.5", "--out", "out", "--quiet"],
    "run on fmpy-ssp": ["run", SSD, "--engine", "fmpy-ssp", "--stop-time", "0.5", "--out", "out", "--quiet"],
    "diagram": ["diagram", SSP, "--out", "out/loop.png"],
    "compare on processes": ["compare", "--stop-time", "0.5", "--functions", "sign", "sat", "--workers", "2",
                             "--out", "out"],
    "compare in this process": ["compare", "--stop-time", "0.5", "--functions", "sat", "--workers", "1",
                                "--no-plots", "--out", "out"],
    "sweep on Dask": ["sweep", QUICK, "--stop-time", "0.2", "--workers", "2", "--out", "out", "--quiet"],
    "sweep serially": ["sweep", QUICK, "--stop-time", "0.2", "--serial", "--out", "out", "--quiet", "--no-report"],
    "sweep by name": ["sweep", "quick", "--stop-time", "0.2", "--serial", "--out", "out", "--quiet", "--no-report"],
    "design lqg": ["design", "lqg", "--out", "out/Lqg.ssv"],
    "block new": ["block", "new", "Mine", "--interface", "attitude-controller", "--out", "out/mine.py"],
    "block build": ["block", "build", str(REPO / "docs" / "my_pd_attitude.py"), "--out", "out/blocks"],
    "a run that diverges": ["run", "--stop-time", "2", "--limit", "Plant.z=-1:0.1", "--out", "out", "--quiet"],
    "a run of an .ssp that fails": ["run", SSP, "--stop-time", "1", "--set", "Plant.m=-1", "--out", "out", "--quiet"],
    "a run on fmpy-ssp that fails": ["run", SSP, "--engine", "fmpy-ssp", "--stop-time", "1", "--set", "Plant.m=-1",
                                     "--out", "out", "--quiet"],
}


@pytest.mark.parametrize("verb", VERBS, ids=list(VERBS))
def test_the_verb_leaves_tmpdir_empty(built, tmp_path, verb):
    done = Sandbox(tmp_path).run(*VERBS[verb], timeout=900)
    if verb.startswith("a run"):
        assert done.code == 1, done.text[-3000:]  # the run failed, and said so
    else:
        assert done.code == 0, done.text[-3000:]
    assert "Traceback" not in done.text
    assert done.leftovers == [], done.leftovers
    if verb.startswith("validate"):
        assert done.written == [], done.written[:10]
    else:
        assert done.written and all(p.startswith("cwd/out/") for p in done.written), done.written[:10]


def test_building_the_container_without_the_interop_extra_names_the_extra(built, tmp_path):
    """As if fmu-manipulation-toolbox were not installed (a None in sys.modules makes its import fail)."""
    import subprocess
    import sys

    box = Sandbox(tmp_path)
    script = ("import sys; sys.modules['fmu_manipulation_toolbox'] = None\n"
              "from orchestrator.cli import main\n"
              "sys.exit(main(['build', '--container', '--out-dir', 'out/build']))")
    done = subprocess.run([sys.executable, "-c", script], cwd=box.cwd, env=box.env(), capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 2, done.stderr[-2000:]
    assert "quadcosim: error: the container FMU needs fmu-manipulation-toolbox" in done.stderr
    assert "pip install 'quadcosim[interop]'" in done.stderr and "Traceback" not in done.stderr
    assert list(box.tmp.iterdir()) == []


def test_validate_without_a_path_validates_the_default_system(built, tmp_path):
    done = Sandbox(tmp_path).run("validate")
    assert done.code == 0 and done.out.strip() == f"{SSD}: no problems found", done.text
