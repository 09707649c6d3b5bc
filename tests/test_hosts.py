"""Our FMUs in hosts with no Python of their own, and every kind of host clean at exit.

* tests/fmi2_host.c, a plain C importer, runs every block FMU and the container FMU with no LD_PRELOAD
  and no environment variable (the FMU's launcher loads libpython), and gets the numbers this Python
  process gets from the same FMU; with the runtime pointed at a missing file, fmi2Instantiate returns
  NULL and the logger says what was looked for and how to point elsewhere.
* tests/cosim_host.c, a C program on libcosim's C library (libcosimc, shipped in the libcosimpy wheel),
  runs build/quadrotor.ssp for 2 s and agrees with our `--algorithm jacobi` run to 1e-9 (measured 2e-12).
* valgrind memcheck at exit, no invalid access: `fmpy simulate` of each FMU, a plain fmpy script with
  every FMU loaded twice (14 pythonfmu binaries; some instances left alive at exit), libcosimpy on the
  .ssp, and the C hosts. A control run with pythonfmu's own binary as the FMU binary (the layout before
  the launcher) shows the check catching pythonfmu's exit-time fault. Runs are kept short (valgrind
  runs Python about 30x slower).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.core.parameters import QuadrotorParameters
from fmus.fmi.build import FMI_HEADERS
from orchestrator.adapters.common import without_enumeration_parameters
from orchestrator.engine.fmu import FmuInstance, FmuModel

from .conftest import FMU_NAMES, REPO, need
from .helpers import initialize_alone, simulate

SSP = REPO / "build" / "quadrotor.ssp"
CONTAINER = "QuadrotorClosedLoop"
EVERY_FMU = (*FMU_NAMES, CONTAINER)
MISSING = "/nonexistent/lib/libpython3.11.so.1.0"
SUPPRESSIONS = REPO / "tests" / "valgrind.supp"
#: what each C-host run sets and reads (1000 steps of 1 ms from the FMU's defaults)
C_HOST_CASES = {
    "QuadrotorPlant": ("phi", {"u2": 1e-3}),  # a pure roll torque: phi = u2 t^2 / (2 Ix)
    "IsmcAttitudeController": ("u2", {}),  # its default 0.1 rad roll step
    "PidAttitudeController": ("u2", {}),
    "PdPositionController": ("theta_d", {"x_d": 2.0}),
    "ReferenceTrajectory": ("x_d", {}),
    "WindDisturbance": ("Fx", {}),  # the seeded gust
    "SuperTwistingAttitudeController": ("u2", {}),  # its default roll step, as the ISMC's
    "ControlAllocator": ("Omega1_cmd", {}),  # hover thrust: every rotor at the hover speed
    "MotorDynamics": ("Omega1", {"Omega1_cmd": 300.0}),  # the first-order lag from the hover speed
    "SensorModel": ("phi", {"phi_true": 0.1}),  # the measured roll: 0.1 rad plus the seeded noise
    "AttitudeEstimator": ("phi", {"phi_meas": 0.1}),  # the complementary filter converging to the measurement
    "LqgAttitudeController": ("phi_hat", {}),  # its default roll step: the filter's estimate moving with its commands
    "IndiAttitudeController": ("u2", {"Omega4": 230.0}),  # a roll step with a measured roll torque already applied
    "LoopInjection": ("u2", {"u2_c": 0.01}),  # axis 0 (an Integer the host cannot set): the torque passed through
    CONTAINER: ("Plant.x", {}),
}


def fmu_path(name: str) -> Path:
    return REPO / "build" / (f"{name}.fmu" if name == CONTAINER else f"fmus/{name}.fmu")


def host_environment(**extra: str) -> dict[str, str]:
    """This process's environment without anything that would hand the host a Python runtime."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "QUADCOSIM_LIBPYTHON")}
    return {**env, **extra}


@pytest.fixture(scope="session")
def c_hosts(tmp_path_factory) -> dict[str, Path]:
    """tests/fmi2_host.c and tests/cosim_host.c, compiled once per test session."""
    import libcosimpy

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler (cc) is needed for these tests: apt-get install gcc"
    out = tmp_path_factory.mktemp("c-hosts")
    headers = FMI_HEADERS  # the standard's FMI 2.0 headers, the ones the launcher includes
    libcosimc = Path(libcosimpy.__file__).parent / "libcosimc"
    assert (libcosimc / "libcosimc.so").is_file(), f"{libcosimc}: libcosimpy ships no libcosimc.so"
    subprocess.run([cc, "-std=c11", "-O1", "-I", str(headers), "-o", str(out / "fmi2_host"),
                    str(REPO / "tests" / "fmi2_host.c"), "-ldl"], check=True, capture_output=True, text=True)
    subprocess.run([cc, "-std=c11", "-O1", "-o", str(out / "cosim_host"), str(REPO / "tests" / "cosim_host.c"),
                    f"-L{libcosimc}", "-lcosimc", f"-Wl,-rpath,{libcosimc}"], check=True, capture_output=True, text=True)
    return {"fmi2": out / "fmi2_host", "cosim": out / "cosim_host"}


@pytest.fixture(scope="session")
def unzipped(built, tmp_path_factory):
    """name -> (extracted directory, model description) of every FMU, extracted once."""
    from fmpy import read_model_description

    base = tmp_path_factory.mktemp("unzipped")
    cache = {}

    def get(name: str):
        if name not in cache:
            target = base / name
            with zipfile.ZipFile(fmu_path(name)) as zf:
                zf.extractall(target)
            cache[name] = (target, read_model_description(str(target)))
        return cache[name]

    return get


def fmi2_host_argv(host: Path, directory: Path, md, output: str, steps: int, start: dict[str, float]) -> list[str]:
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    binary = directory / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return [str(host), str(binary), md.guid, (directory / "resources").as_uri(), str(vrs[output]), str(steps),
            "0.001", *(f"{vrs[k]}={v!r}" for k, v in start.items())]


def python_host_value(name: str, output: str, steps: int, start: dict[str, float], work: Path) -> float:
    """The same run in this Python process (our FmuInstance on fmpy)."""
    model = FmuModel.load(fmu_path(name), work)
    inst = FmuInstance(model, "python-host")
    try:
        for var, value in start.items():
            inst.set_value(model.variables[var], value)
        initialize_alone(inst)
        for k in range(steps):
            inst.check(inst.do_step_fn(inst.c, k * 1e-3, 1e-3, 1), "fmi2DoStep", k * 1e-3)
        return inst.get_value(model.variables[output])
    finally:
        inst.terminate()
        inst.free()


# ---- a plain C host ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", EVERY_FMU)
def test_a_plain_c_host_runs_every_fmu_as_a_python_host_does(c_hosts, unzipped, name, tmp_path):
    directory, md = unzipped(name)
    output, start = C_HOST_CASES[name]
    done = subprocess.run(fmi2_host_argv(c_hosts["fmi2"], directory, md, output, 1000, start),
                          capture_output=True, text=True, env=host_environment(), timeout=300)
    assert done.returncode == 0, done.stderr
    value = float(done.stdout)
    assert abs(value) > 1e-6  # it moved
    assert value == python_host_value(name, output, 1000, start, tmp_path / "fmu")  # bit for bit
    if name == "QuadrotorPlant":  # phi = u2 t^2 / (2 Ix) at t = 1 s
        assert value == pytest.approx(0.5 * 1e-3 / QuadrotorParameters().Ix, rel=1e-9)


@pytest.mark.parametrize("name", ["ReferenceTrajectory", CONTAINER])
def test_a_c_host_without_the_runtime_gets_null_and_the_message(c_hosts, unzipped, name):
    directory, md = unzipped(name)
    argv = fmi2_host_argv(c_hosts["fmi2"], directory, md, *C_HOST_CASES[name][:1], 10, {})
    done = subprocess.run(argv, capture_output=True, text=True, env=host_environment(QUADCOSIM_LIBPYTHON=MISSING),
                          timeout=300)
    assert done.returncode == 3 and "fmi2Instantiate failed" in done.stderr, done.stderr  # NULL, no crash
    assert f"QUADCOSIM_LIBPYTHON={MISSING}" in done.stderr and "cannot open shared object file" in done.stderr
    assert "Point QUADCOSIM_LIBPYTHON at a CPython 3.11 shared library" in done.stderr
    assert "undefined symbol" not in done.stderr


def test_a_c_host_where_the_recorded_runtime_is_gone_is_told_what_was_tried(c_hosts, unzipped, tmp_path):
    source, md = unzipped("PdPositionController")
    directory = tmp_path / "moved"
    shutil.copytree(source, directory)
    record = directory / "resources" / "python_runtime.txt"
    text = record.read_text()
    text = re.sub(r"(?m)^libpython=.*$", f"libpython={MISSING}", text)
    record.write_text(re.sub(r"(?m)^libpython_soname=.*$", "libpython_soname=libpython3.99.so.1.0", text))
    done = subprocess.run(fmi2_host_argv(c_hosts["fmi2"], directory, md, "u1", 10, {}), capture_output=True,
                          text=True, env=host_environment(), timeout=300)
    assert done.returncode == 3, done.stderr
    assert f"tried {MISSING} and libpython3.99.so.1.0" in done.stderr, done.stderr
    assert "or set QUADCOSIM_LIBPYTHON to the path of a libpython3.11.so" in done.stderr
    # and the variable is the way out
    libpython = re.search(r"(?m)^libpython=(.*)$", (source / "resources" / "python_runtime.txt").read_text())[1]
    done = subprocess.run(fmi2_host_argv(c_hosts["fmi2"], directory, md, "u1", 10, {}), capture_output=True,
                          text=True, env=host_environment(QUADCOSIM_LIBPYTHON=libpython), timeout=300)
    assert done.returncode == 0, done.stderr


# ---- libcosim's C API ------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def libcosim_ssd(built, tmp_path_factory) -> Path:
    """build/quadrotor.ssp as libcosim reads it: without its ssv:Enumeration (libcosim 0.11 aborts on one, and
    leaves FMI 2.0 Enumeration variables out of the model: the switching function is the FMU's start, sat)."""
    return without_enumeration_parameters(SSP, tmp_path_factory.mktemp("libcosim-ssp"))


def test_libcosim_c_api_runs_the_ssp_as_our_jacobi_run(built, c_hosts, libcosim_ssd):
    steps = 2000  # 2 s of 1 ms
    done = subprocess.run([str(c_hosts["cosim"]), str(libcosim_ssd), "1000000", str(steps)], capture_output=True,
                          text=True, env=host_environment(), timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    header, *rows = done.stdout.splitlines()
    names = header.split(",")
    data = np.array([[float(x) for x in row.split(",")] for row in rows])
    assert data.shape == (steps, len(names))
    ours = simulate(SSP, stop_time=2.0, algorithm="jacobi")
    assert set(names) == set(ours)  # every output of every component
    assert np.max(np.abs(data[:, 0] - ours["time"][1:])) <= 1e-12
    worst = max(names[1:], key=lambda n: float(np.max(np.abs(data[:, names.index(n)] - ours[n][1:]))))
    assert float(np.max(np.abs(data[:, names.index(worst)] - ours[worst][1:]))) <= 1e-9, worst
    assert data[-1, names.index("Plant.z")] > 0.4  # it climbed the helix


# ---- valgrind at exit -------------------------------------------------------------------------------
_FAULT = re.compile(r"Invalid (read|write|free)|Jump to the invalid|Process terminating")


def memcheck(argv: list[str], log: Path, env: dict[str, str] | None = None) -> tuple[str, str]:
    """valgrind memcheck's report of a whole process and the process's output (addressability only: invalid
    reads, writes and frees, which is what the exit path got wrong; no leak check)."""
    valgrind = shutil.which("valgrind")
    need("valgrind", valgrind is not None, "install it (Debian: apt-get install valgrind)")
    assert valgrind is not None
    done = subprocess.run([valgrind, "--error-exitcode=99", "--undef-value-errors=no", "--leak-check=no",
                           "--num-callers=12", f"--suppressions={SUPPRESSIONS}", f"--log-file={log}", *argv],
                          capture_output=True, text=True, env=env or host_environment(), timeout=900)
    report = log.read_text()
    assert done.returncode in (0, 99), done.stderr[-3000:]  # 99: valgrind found errors (reported by the caller)
    return report, done.stdout


def assert_clean(report: str) -> None:
    assert not _FAULT.search(report), report[-6000:]
    assert re.search(r"ERROR SUMMARY: 0 errors", report), report[-3000:]


@pytest.mark.slow
@pytest.mark.parametrize("name", EVERY_FMU)
def test_fmpy_simulate_is_valgrind_clean_at_exit(built, name, tmp_path):
    fmpy = Path(sys.executable).with_name("fmpy")
    report, _ = memcheck([str(fmpy), "simulate", str(fmu_path(name)), "--stop-time", "0.02",
                          "--output-file", str(tmp_path / "out.csv")], tmp_path / "memcheck.log")
    assert_clean(report)
    assert (tmp_path / "out.csv").stat().st_size > 0


_ALL_LOADED = """
# a plain fmpy script: nothing of quadcosim imported
import shutil, sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
paths, work = sys.argv[1:], tempfile.mkdtemp(dir={tmp!r})
instances = []
for copy in range(2):  # every FMU loaded twice: two binaries each
    for path in paths:
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=f"{{work}}/{{copy}}-{{len(instances)}}"),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{{len(instances)}}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(5):
            fmu.doStep(k * 1e-3, 1e-3)
        instances.append(fmu)
for fmu in instances[::2]:  # half freed, half left alive at exit, as a careless host does
    fmu.terminate()
    fmu.freeInstance()
print(len(instances), "instances")
"""


@pytest.mark.slow
def test_a_python_script_with_every_fmu_loaded_is_valgrind_clean_at_exit(built, tmp_path):
    script = tmp_path / "all_loaded.py"
    script.write_text(_ALL_LOADED.format(tmp=str(tmp_path)))
    report, out = memcheck([sys.executable, str(script), *(str(fmu_path(n)) for n in EVERY_FMU)],
                           tmp_path / "memcheck.log")
    assert_clean(report)
    assert f"{2 * len(EVERY_FMU)} instances" in out  # 20 pythonfmu binaries: 2 x 6 blocks + 2 x 4 in the container


_LIBCOSIMPY = """
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.WARNING)
execution = CosimExecution.from_ssp_file(sys.argv[1])
assert execution.step(20)
print("stepped", execution.status().current_time)
"""


@pytest.mark.slow
def test_libcosimpy_on_the_ssp_is_valgrind_clean_at_exit(built, tmp_path, libcosim_ssd):
    script = tmp_path / "libcosimpy_run.py"
    script.write_text(_LIBCOSIMPY)
    report, out = memcheck([sys.executable, str(script), str(libcosim_ssd)], tmp_path / "memcheck.log")
    assert_clean(report)
    assert "stepped 20000000" in out  # 20 steps of 1 ms, in ns


@pytest.mark.slow
def test_the_c_hosts_are_valgrind_clean_at_exit(built, c_hosts, unzipped, tmp_path, libcosim_ssd):
    directory, md = unzipped(CONTAINER)  # a C host with four of our FMUs inside the container's binary
    report, out = memcheck(fmi2_host_argv(c_hosts["fmi2"], directory, md, "Plant.x", 20, {}), tmp_path / "fmi2.log")
    assert_clean(report)
    assert float(out) != 0.0
    report, out = memcheck([str(c_hosts["cosim"]), str(libcosim_ssd), "1000000", "20"], tmp_path / "cosim.log")
    assert_clean(report)
    assert len(out.splitlines()) == 21


@pytest.mark.slow
def test_the_exit_check_catches_pythonfmus_own_fault(built, tmp_path):
    """The control: with pythonfmu's library itself as the FMU's binary (the layout before the launcher),
    the same script shows the library destructor reading the freed PyState at exit."""
    raw = tmp_path / "ReferenceTrajectory.fmu"
    with zipfile.ZipFile(fmu_path("ReferenceTrajectory")) as zin, zipfile.ZipFile(raw, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "binaries/linux64/ReferenceTrajectory.so":
                data = zin.read("binaries/linux64/libpythonfmu-export.so")
            zout.writestr(info, data)
    script = tmp_path / "all_loaded.py"
    script.write_text(_ALL_LOADED.format(tmp=str(tmp_path)))
    report, _ = memcheck([sys.executable, str(script), str(raw)], tmp_path / "memcheck.log")
    assert re.search(r"Invalid (read|write) of size \d+\n==\d+==\s+at 0x[0-9A-F]+: finalizePythonInterpreter", report), \
        report[-3000:]
