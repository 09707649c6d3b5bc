"""build/quadrotor.ssp (FMI 2.0) and build/quadrotor-fmi3.ssp (FMI 3.0) on ecos (ecospy, fmi4c) against our
master's Jacobi run (orchestrator.adapters.ecos; figures in docs/interop.md).

ecos runs in a fresh interpreter with no LD_LIBRARY_PATH or LD_PRELOAD: it proves that the adapter finds
libtbb.so.12 by itself (the system's or the `tbb` wheel's), and keeps fmi4c's stdout messages and the C++
engine out of the test worker; its private TMPDIR must be empty after the run (ecos itself leaves the .ssp
it unpacked there). A machine where ecospy cannot load fails these tests with the adapter's message.

Tolerances, over 1 s at 1 ms (measured: the plant's states 4.9e-16, its other outputs 1.3e-12 (the rotor
speeds), the reference 3.9e-16, the PD one row later 2.7e-15, the times 7.8e-16 (ecos adds up its time)):
1e-12, and 1e-9 for the plant's outputs that are not states.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import orchestrator

from .conftest import REPO

STOP = 1.0
H = 1e-3
STATES = [f"Plant.{n}" for n in "x y z vx vy vz phi theta psi phi_dot theta_dot psi_dot p q r".split()]
ARCHIVES = {"fmi2": REPO / "build" / "quadrotor.ssp", "fmi3": REPO / "build" / "quadrotor-fmi3.ssp"}

_RUN = """
import sys
import numpy as np
from orchestrator.adapters.ecos import run_ssp
np.savez(sys.argv[2], **run_ssp(sys.argv[1], stop_time=float(sys.argv[3]), step=float(sys.argv[4])))
"""


def _clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("LD_LIBRARY_PATH", "LD_PRELOAD")}


def _ecos(ssp: Path, out: Path) -> tuple[dict[str, np.ndarray], str]:
    tmp = out.parent / "tmp"  # a private TMPDIR: ecos unpacks the .ssp there, and the adapter must remove it
    tmp.mkdir()
    done = subprocess.run([sys.executable, "-c", _RUN, str(ssp), str(out), str(STOP), str(H)], cwd=REPO,
                          env={**_clean_env(), "TMPDIR": str(tmp)}, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"ecos did not run {ssp.name}:\n{done.stderr[-3000:]}"
    assert list(tmp.iterdir()) == [], "the ecos run left files in TMPDIR"
    with np.load(out) as stored:
        return {key: stored[key] for key in stored.files}, done.stdout


def _diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)))


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
def test_ecos_flies_the_archive_as_our_jacobi_run(built, tmp_path, kind):
    ssp = ARCHIVES[kind]
    ecos, stdout = _ecos(ssp, tmp_path / "ecos.npz")
    ours = orchestrator.simulate(ssp, stop_time=STOP, step=H, algorithm="jacobi").data
    assert list(ecos) == list(ours)  # our recorded outputs, in our order, all read from ecos
    assert len(ecos["time"]) == round(STOP / H) + 1 and _diff(ecos["time"], ours["time"]) < 1e-12
    assert np.ptp(ours["Plant.z"]) > 0.1 and np.ptp(ours["Plant.x"]) > 0.01  # the helix has started
    worst = max(STATES, key=lambda n: _diff(ecos[n], ours[n]))
    assert _diff(ecos[worst], ours[worst]) <= 1e-12, worst  # every state, row by row
    for name in (n for n in ours if n.startswith("Plant.") and n not in STATES):  # u*_realised, rotor speeds
        assert _diff(ecos[name], ours[name]) <= 1e-9, name
    for name in (n for n in ours if n.startswith("Reference.")):  # a function of time alone
        assert _diff(ecos[name], ours[name]) <= 1e-12, name
    # ecos reads outputs after it set the next inputs: the PD's outputs are ours one row later, not row by row
    for name in (n for n in ours if n.startswith("PositionController.")):
        assert _diff(ecos[name][:-1], ours[name][1:]) <= 1e-12, name
    assert _diff(ecos["PositionController.u1"], ours["PositionController.u1"]) > 1e-5
    if kind == "fmi3":  # fmi4c's message for every FMI 3.0 FMU (the function is exported)
        assert 'Function "fmi3GetVersion" is not provided by this FMU.' in stdout


def test_ecos_refuses_an_enumeration_it_would_not_apply(built, tmp_path):
    """ecos leaves FMI Enumeration variables out of its model (and refuses an ssv:Enumeration): the adapter runs a
    copy without the ones that are the FMU's start value, and refuses another value before ecos is loaded."""
    from orchestrator.adapters.ecos import run_ssp
    from orchestrator.ssp.writer import pack

    from .helpers import edited_copy

    ssv = tmp_path / "AttitudeController.ssv"
    ssv.write_text((REPO / "ssp" / "parameters" / "AttitudeController.ssv").read_text().replace(
        '<ssv:Enumeration value="sat"/>', '<ssv:Enumeration value="tanh"/>'))

    def tanh(root):
        for binding in root.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}ParameterBinding"):
            if binding.get("source", "").endswith("AttitudeController.ssv"):
                binding.set("source", str(ssv))

    ssd = edited_copy(tmp_path, tanh)
    with pytest.raises(orchestrator.InputError, match=r"ecos does not see FMI Enumeration variables \(it leaves them "
                       r"out of the model\), so AttitudeController.switching = tanh from its parameter set would "
                       r"not be applied \(it would run with the FMU's sat\)"):
        run_ssp(pack(ssd, tmp_path / "tanh.ssp"), stop_time=0.01, step=H)


def test_ecos_without_libtbb_says_what_is_missing(tmp_path):
    # neither the system's libtbb.so.12 nor the `tbb` wheel's: the adapter's message, before ecospy is imported
    script = """
import ctypes
import orchestrator.adapters.ecos as ecos
from orchestrator.errors import InputError
real = ctypes.CDLL
def cdll(name, *args, **kwargs):
    if str(name).endswith(ecos.TBB_SONAME):
        raise OSError(name + ": cannot open shared object file")
    return real(name, *args, **kwargs)
ecos.ctypes.CDLL = cdll
ecos.tbb_library = lambda: None
try:
    ecos.load_ecospy()
except InputError as error:
    print(error)
"""
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=_clean_env(), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    message = done.stdout.strip()
    assert "libtbb.so.12" in message and "`tbb` package" in message and "quadcosim[interop]" in message, message


def test_the_tbb_wheel_provides_libtbb():
    from orchestrator.adapters.ecos import tbb_library

    found = tbb_library()
    assert found is not None, "the `tbb` package (pip install 'quadcosim[interop]') installs no libtbb.so.12"
    assert Path(found).name.startswith("libtbb.so.12")
