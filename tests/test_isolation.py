"""Process isolation (issue 26): an isolated FMU runs in a child process behind the proxy FMU binary
(orchestrator/engine/isolation.py), so that its crash or hang stops the run with a message instead of ending it.

* An isolated run equals the in-process run bit for bit: the default loop (C and Python step loops, ordered
  and Jacobi), the FMI 3.0 loop, and Reference FMUs of both versions through every type the master carries;
  saved states and --save-state/--start-from go across isolated and in-process runs.
* The test FMU (tests/faulty_fmu.py) segfaults, aborts, exits or hangs in fmi2DoStep at t = 0.05 s: through
  `run`, the API, and sweeps on a process pool, a local Dask cluster and an external scheduler, each case
  checks the message, the exit code or status, the rows kept, and that nothing is left behind (a private
  TMPDIR, no child process, nothing in /dev/shm). Its statuses and messages are those of an in-process run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from fmpy.util import read_csv
from lxml import etree

import orchestrator
from orchestrator import simulate
from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.errors import FmuCrashError, FmuTimeoutError

from .conftest import REPO
from .helpers import SSD, Sandbox, system_of

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"
FMI3_LOOP = REPO / "ssp" / "SystemStructure-fmi3.ssd"
#: Faulty's faults that end its process in fmi2DoStep from t = 0.05 s: (fault, exit code, status, the cause)
ENDINGS = {"segfault": (7, 4, "crashed", "signal 11 (SIGSEGV)"), "abort": (8, 4, "crashed", "signal 6 (SIGABRT)"),
           "exit": (9, 4, "crashed", "exited with status 3"),
           "hang": (10, 5, "timed out", "no answer within 1 s (the step timeout); its process was killed")}


def children() -> list[psutil.Process]:
    """This process's isolated-FMU children (and grandchildren: a pool worker's), still running or not reaped."""
    found = []
    for child in psutil.Process().children(recursive=True):
        try:
            if child.name() == "proxy_child":
                found.append(child)
        except psutil.NoSuchProcess:
            pass
    return found


def processes_naming(folder: Path) -> list[int]:
    """Processes of anyone whose command line names a path in `folder` (an isolated FMU's child names its
    binary, which is extracted under the run's TMPDIR)."""
    found = []
    for p in psutil.process_iter(["cmdline"]):
        if any(str(folder) in part for part in (p.info["cmdline"] or [])):
            found.append(p.pid)
    return found


def shared_memory() -> set[str]:
    return {name for name in os.listdir("/dev/shm") if "quadcosim" in name}


def same_rows(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype.names == b.dtype.names and len(a) == len(b) > 1
    for name in a.dtype.names:
        assert a[name].dtype == b[name].dtype, name
        if a[name].dtype == object:
            assert list(a[name]) == list(b[name]), name
        else:
            assert np.array_equal(a[name], b[name]), name


# ---- bit for bit -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("system, settings", [
    (DEFAULT, {}), (DEFAULT, {"algorithm": "jacobi"}), (FMI3_LOOP, {}),
], ids=["default-ordered", "default-jacobi", "fmi3-loop"])
def test_an_isolated_run_equals_the_in_process_run_bit_for_bit(built, system, settings):
    ours = simulate(system, stop_time=0.3, **settings)
    isolated = simulate(system, stop_time=0.3, isolate=True, **settings)
    assert isolated.settings["isolate"] is True
    same_rows(ours.values, isolated.values)
    assert children() == []  # every child ended with its instance


def test_the_python_step_loop_drives_isolated_fmus_as_the_c_loop_does(built):
    """Both loops call the proxy's functions as any FMU's: the same rows, from C and from Python."""
    rows = {}
    for native in (True, False):
        with load_system(DEFAULT) as system:
            sim = Simulation(system, RunSettings(stop_time=0.2, isolate=("Plant", "Reference")))
            sim.native_loop = native
            with sim:
                assert all(sim.instances[n].child_pid > 0 for n in ("Plant", "Reference"))
                assert sim.instances["AttitudeController"].child_pid == 0
                assert (sim._native_loop(False) is not None) == native
                rows[native] = sim.run().values
    same_rows(rows[True], simulate(DEFAULT, stop_time=0.2).values)
    same_rows(rows[False], rows[True])


def test_reference_fmus_of_both_versions_run_isolated_as_in_process(reference_fmus, reference_fmus3, tmp_path):
    """C FMUs: an FMI 3.0 -> FMI 2.0 -> FMI 3.0 chain of Feedthroughs through Float64/Real, Int32/Integer, Boolean
    and String (the proxy's typed calls and its strings), beside VanDerPol and Dahlquist of both versions."""
    start = {"Float64_continuous_input": 1.5, "Int32_input": 7, "Boolean_input": True, "String_input": "a text"}
    types = ("Float64_continuous", "Int32", "Boolean", "String")
    chain = [(f"A.{t}_output", f"B.{t}_input") for t in types] + [(f"B.{t}_output", f"C.{t}_input") for t in types]
    ssd = system_of(tmp_path / "mixed.ssd", {"A": reference_fmus3["Feedthrough"], "B": reference_fmus["Feedthrough"],
                                              "C": reference_fmus3["Feedthrough"], "V2": reference_fmus["VanDerPol"],
                                              "V3": reference_fmus3["VanDerPol"], "D": reference_fmus["Dahlquist"]},
                    chain, {f"A.{k}": v for k, v in start.items()}, stop_time=2.0, step=1e-2)
    ours = simulate(ssd, limits={})
    isolated = simulate(ssd, limits={}, isolate=True)
    same_rows(ours.values, isolated.values)
    assert list(isolated["C.String_output"])[-1] == "a text" and isolated["C.Int32_output"][-1] == 7
    assert np.ptp(isolated["V3.x0"]) > 1.0  # it oscillates


def test_an_isolated_fmu_that_asks_to_end_the_simulation_ends_it_as_in_process(reference_fmus, reference_fmus3,
                                                                                 tmp_path):
    """Stair asks to end at 9 s: fmi2GetBooleanStatus(fmi2Terminated) (FMI 2.0) and fmi3DoStep's terminateSimulation
    (FMI 3.0) go through the proxy."""
    for fmus in (reference_fmus, reference_fmus3):
        ssd = system_of(tmp_path / "stair.ssd", {"Stair": fmus["Stair"]}, stop_time=10.0, step=0.2)
        ours, isolated = simulate(ssd, limits={}), simulate(ssd, limits={}, isolate=["Stair"])
        assert isolated.settings["terminated_by"] == ours.settings["terminated_by"] == {"component": "Stair",
                                                                                        "time": 9.0}
        same_rows(ours.values, isolated.values)


def test_states_go_between_isolated_and_in_process_runs(built, tmp_path):
    """A state saved by an isolated run holds the same bytes as one saved in process, and either run goes on
    from the other's state exactly as a run that did not stop (--save-state, --start-from)."""
    whole = simulate(DEFAULT, stop_time=0.4)
    states = {}
    for isolate in (False, True):
        saved = tmp_path / f"state-{isolate}.json"
        simulate(DEFAULT, stop_time=0.2, isolate=isolate, save_state=saved)
        states[isolate] = json.loads(saved.read_text())
    assert states[True]["components"] == states[False]["components"]  # every FMU's serialized state, byte for byte
    for saved_by, going_on in ((False, True), (True, False), (True, True)):
        rest = simulate(DEFAULT, stop_time=0.4, start_from=tmp_path / f"state-{saved_by}.json", isolate=going_on)
        tail = whole.values[whole["time"] >= 0.2 - 1e-12]
        same_rows(rest.values, tail)


def test_save_state_and_start_from_on_the_command_line_with_isolated_fmus(built, tmp_path):
    box = Sandbox(tmp_path)
    box.run("run", str(DEFAULT), "--stop-time", "0.2", "--isolate", "--save-state", "out/state.json", "--out", "out",
            "--quiet", "--no-plots").refused(0)
    box.run("run", str(DEFAULT), "--stop-time", "0.4", "--start-from", "out/state.json", "--isolate", "Plant",
            "--out", "out/rest", "--quiet", "--no-plots").refused(0)
    whole = simulate(DEFAULT, stop_time=0.4)
    rest = read_csv(str(box.out / "rest" / "results.csv"))
    tail = whole.values[whole["time"] >= 0.2 - 1e-12]
    for name in rest.dtype.names:
        assert np.array_equal(rest[name], tail[name]), name  # results.csv writes every digit


# ---- crashes and hangs -----------------------------------------------------------------------------------
def faulty_run(box: Sandbox, faulty_system: Path, fault: int, *extra: str):
    return box.run("run", str(faulty_system), "--stop-time", "0.2", "--set", f"Faulty.fault={fault}", "--set",
                   "Faulty.fault_time=0.05", "--out", "out", "--quiet", "--no-plots", *extra)


@pytest.mark.parametrize("ending", ENDINGS)
def test_a_crash_or_hang_of_an_isolated_fmu_is_an_error_naming_its_cause(faulty_system, tmp_path, ending):
    fault, code, _status, cause = ENDINGS[ending]
    box = Sandbox(tmp_path)
    shm = shared_memory()
    done = faulty_run(box, faulty_system, fault, "--isolate", "Faulty", "--step-timeout", "1")
    verb = "timed out" if ending == "hang" else "crashed"
    message = f"quadcosim: error: component Faulty (Faulty.fmu) {verb} in fmi2DoStep at t = 0.05 s: {cause}"
    done.refused(code, message, "(FMU says: injected fault in fmi2DoStep at t = 0.05 s)",
                 "; the 51 rows computed so far are in out/results.csv")  # nothing in TMPDIR, no traceback
    assert done.err.count("\n") == 1
    rows = read_csv(str(box.out / "results.csv"))
    assert len(rows) == 51 and np.allclose(rows["time"], np.arange(51) * 1e-3)  # every row before the fault
    reference = simulate(faulty_system, stop_time=0.05)  # the same rows as a run that does not fail
    for name in rows.dtype.names:
        assert np.array_equal(rows[name], reference[name]), name
    assert processes_naming(box.root) == []  # no child left, killed or not
    assert shared_memory() <= shm


def test_without_isolation_an_fmu_that_crashes_ends_quadcosim(faulty_system, tmp_path):
    """What docs/errors.md says a crash does in quadcosim's own process: the signal's exit status (139, 134 from
    a shell), or the FMU's exit status, no message of ours, and the rows since the last flush lost."""
    for fault, code in ((7, -signal.SIGSEGV), (8, -signal.SIGABRT), (9, 3)):
        box = Sandbox(tmp_path / str(fault))
        done = faulty_run(box, faulty_system, fault)
        assert done.code == code, done.err[-2000:]
        assert "quadcosim: error" not in done.err
        assert len((box.out / "results.csv").read_text().splitlines()) - 1 < 51  # the block was not written


@pytest.mark.parametrize("case, parameters", [
    ("doStep Error", {"fault": 1, "status": 3}), ("doStep Fatal", {"fault": 1, "status": 4}),
    ("enterInitializationMode Error", {"fault": 2, "status": 3}), ("NaN output", {"fault": 4}),
    ("getReal Discard", {"fault": 6, "status": 2}),
], ids=lambda c: c.replace(" ", "-") if isinstance(c, str) else "")
def test_an_isolated_fmu_fails_with_the_statuses_and_messages_of_an_in_process_run(faulty_system, tmp_path, case,
                                                                                   parameters):
    outcomes = []
    for isolate in ((), ("--isolate", "Faulty")):
        box = Sandbox(tmp_path / ("isolated" if isolate else "in-process"))
        sets = [a for name, value in parameters.items() for a in ("--set", f"Faulty.{name}={value}")]
        done = box.run("run", str(faulty_system), "--stop-time", "0.1", "--out", "out", "--quiet", "--no-plots",
                       *sets, *isolate)
        log = box.out / "fmu.log"  # every message of the FMUs, written at the first one
        outcomes.append((done.code, done.err, (box.out / "results.csv").read_text(),
                         log.read_text() if log.exists() else None))
    assert outcomes[0] == outcomes[1]  # exit code, message, every row and every FMU message
    assert outcomes[0][0] == 1
    assert case == "NaN output" or "injected fault" in outcomes[0][3]


def test_the_api_raises_typed_errors_and_keeps_the_rows(faulty_system, tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    crash = {"Faulty.fault": 7, "Faulty.fault_time": 0.05}
    result = simulate(faulty_system, stop_time=0.2, parameters=crash, isolate=["Faulty"], check=False)
    assert result.status == "crashed" and result.rows == 51 and result["time"][-1] == pytest.approx(0.05)
    error = result.error
    assert isinstance(error, FmuCrashError) and error.exit_code == 4
    assert (error.component, error.call, error.time, error.cause) == ("Faulty", "fmi2DoStep", 0.05,
                                                                      "signal 11 (SIGSEGV)")
    with pytest.raises(FmuTimeoutError, match="timed out in fmi2DoStep at t = 0.05 s: no answer within 0.5 s") as hung:
        simulate(faulty_system, stop_time=0.2, parameters={**crash, "Faulty.fault": 10}, isolate=["Faulty"],
                 step_timeout=0.5)
    assert hung.value.result.status == "timed out" and hung.value.result.rows == 51
    assert children() == [] and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("system, component", [(None, "Faulty"), (FMI3_LOOP, "Plant")], ids=["fmi2", "fmi3"])
def test_a_child_killed_from_outside_is_a_crash_of_that_component(faulty_system, system, component):
    """A lost child: killed by someone else (an OOM killer, a user) between two calls; FMI 2.0 and FMI 3.0."""
    with load_system(system or faulty_system) as bound:
        sim = Simulation(bound, RunSettings(stop_time=2.0, isolate=(component,)))
        with sim:
            pid = sim.instances[component].child_pid

            def kill_it(t: float) -> None:
                if t > 0.3 and psutil.pid_exists(pid):
                    os.kill(pid, signal.SIGKILL)

            result = sim.run(progress=kill_it, check=False)
    version = "fmi3" if system else "fmi2"
    assert result.status == "crashed", result.error
    assert f"component {component} ({bound.models[component].path.name}) crashed in {version}" in result.error.describe()
    assert result.error.cause == "signal 9 (SIGKILL)" and 0.3 < result.final_time < 2.0
    assert np.allclose(np.diff(result["time"]), 1e-3)  # every row up to the call that found it gone
    assert children() == []


def test_ctrl_c_stops_a_run_of_isolated_fmus_and_ends_their_processes(built, tmp_path):
    box = Sandbox(tmp_path)
    exe = Path(sys.executable).with_name("quadcosim")
    csv = box.out / "results.csv"
    process = subprocess.Popen([str(exe), "run", str(DEFAULT), "--stop-time", "30", "--isolate", "--out", "out",
                                "--no-plots"], cwd=box.cwd, env=box.env(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180
        while not (csv.exists() and csv.stat().st_size > 50_000):  # rows are on disk: the loop is running
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err[-2000:]
    assert "quadcosim: interrupted at t = " in err and "Traceback" not in err
    rows = read_csv(str(csv))
    assert len(rows) > 10 and np.allclose(rows["time"], np.arange(len(rows)) * 1e-3)
    assert processes_naming(box.root) == [] and list(box.tmp.iterdir()) == []


def test_a_system_file_isolates_a_component_with_its_own_step_timeout(faulty_system, tmp_path):
    ssc = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
    tree = etree.parse(str(faulty_system))
    faulty = next(c for c in tree.getroot().iter(f"{SSD}Component") if c.get("name") == "Faulty")
    annotation = etree.SubElement(etree.SubElement(faulty, f"{SSD}Annotations"), f"{ssc}Annotation",
                                  type="org.quadcosim.isolation")
    etree.SubElement(annotation, "Isolation", stepTimeout="0.5")
    marked = tmp_path / "marked.ssd"
    tree.write(str(marked))
    assert orchestrator.validate(marked) == []
    box = Sandbox(tmp_path / "run")
    faulty_run(box, marked, 10).refused(5, "component Faulty (Faulty.fmu) timed out in fmi2DoStep at t = 0.05 s: "
                                           "no answer within 0.5 s")
    annotation[0].set("stepTimeout", "-1")
    tree.write(str(marked))
    faulty_run(Sandbox(tmp_path / "bad"), marked, 0).refused(2, "component 'Faulty': stepTimeout must be a number "
                                                                "of seconds >= 0 (0: no limit), got '-1'")


@pytest.mark.parametrize("options, message", [
    (("--isolate", "Fauty"), "--isolate Fauty: no component of that name (did you mean \"Faulty\"?)"),
    (("--step-timeout", "5"), "--step-timeout applies to isolated FMUs (a call in quadcosim's own process cannot "
                              "be stopped): add --isolate"),
    (("--isolate", "--step-timeout", "-1"), "--step-timeout must be a number of seconds >= 0"),
    (("--isolate", "--engine", "libcosim"), "--isolate and --step-timeout are our master's"),
])
def test_bad_isolation_options_are_refused_before_anything_runs(faulty_system, tmp_path, capsys, monkeypatch,
                                                                options, message):
    box = Sandbox(tmp_path)
    done = box.main("run", str(faulty_system), "--stop-time", "0.1", "--out", "out", *options, capsys=capsys,
                    monkeypatch=monkeypatch)
    done.refused(2, message)
    assert not box.out.exists()


# ---- sweeps ---------------------------------------------------------------------------------------------
FAULTS_SWEEP = """title = "faults"
system = "{system}"
stop_time = 0.1
metrics = ["rmse_phi_rad"]
{isolation}

[set]
"Faulty.fault_time" = 0.05

[grid]
"Faulty.fault" = {faults}
"""


def sweep_file(folder: Path, system: Path, faults: list[int], isolation: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    spec = folder / "faults.toml"
    spec.write_text(FAULTS_SWEEP.format(system=system, faults=faults, isolation=isolation))
    return spec


def statuses(result) -> dict[int, tuple[str, str]]:
    return {int(r["Faulty.fault"]): (r["status"], r["message"]) for r in result.text_rows}


SWEPT = {0: ("ok", ""), 7: ("crashed", "signal 11 (SIGSEGV)"), 8: ("crashed", "signal 6 (SIGABRT)"),
         9: ("crashed", "exited with status 3"), 10: ("timed out", "no answer within 2 s"),
         1: ("failed", "fmi2DoStep returned Error")}


def check_sweep(result) -> None:
    found = statuses(result)
    assert sorted(found) == sorted(SWEPT) and len(result.text_rows) == len(SWEPT)  # no case lost or repeated
    for fault, (status, cause) in SWEPT.items():
        assert found[fault][0] == status, (fault, found[fault])
        assert cause in found[fault][1], (fault, found[fault])
        if status in ("crashed", "timed out"):
            assert found[fault][1].startswith(f"component Faulty (Faulty.fmu) {status} in fmi2DoStep at t = 0.05 s")
    assert children() == []


@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_a_sweep_records_crashed_and_timed_out_cases_and_resumes(faulty_system, tmp_path, executor, monkeypatch):
    import tempfile

    work = tmp_path / "tmp"
    work.mkdir()
    monkeypatch.setenv("TMPDIR", str(work))
    monkeypatch.setattr(tempfile, "tempdir", str(work))
    spec = sweep_file(tmp_path, faulty_system, list(SWEPT), 'isolate = ["Faulty"]\nstep_timeout = 2.0')
    out = tmp_path / "out"
    result = orchestrator.run_sweep(spec, out, executor=executor, workers=2, report=False)
    check_sweep(result)
    again = orchestrator.run_sweep(spec, out, executor=executor, workers=2, resume=True, report=False)
    assert again.ran == 0 and statuses(again) == statuses(result)
    retried = orchestrator.run_sweep(spec, out, executor=executor, workers=2, resume=True, retry_failed=True,
                                     report=False)
    assert retried.ran == 5 and retried.skipped == 1  # the crashed, timed-out and failed ones, once each
    check_sweep(retried)
    assert list(work.iterdir()) == []


def test_a_sweep_on_an_external_dask_scheduler_records_crashes(faulty_system, tmp_path):
    """`dask scheduler` and `dask worker` started here, on localhost, as a user's cluster would be."""
    bin_dir = Path(sys.executable).parent
    scheduler_file = tmp_path / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    scheduler = subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(scheduler_file)], cwd=tmp_path, env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 120
        while not scheduler_file.exists():
            assert time.monotonic() < deadline and scheduler.poll() is None
            time.sleep(0.2)
        worker = subprocess.Popen([str(bin_dir / "dask"), "worker", "--scheduler-file", str(scheduler_file),
                                   "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--local-directory",
                                   str(tmp_path / "worker")], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        address = json.loads(scheduler_file.read_text())["address"]
        spec = sweep_file(tmp_path, faulty_system, list(SWEPT), "isolate = true\nstep_timeout = 2.0")
        result = orchestrator.run_sweep(spec, tmp_path / "out", scheduler=address, report=False)
        check_sweep(result)
        assert worker.poll() is None  # the cluster's worker is still there: only the FMUs' processes ended
        assert processes_naming(tmp_path / "worker") == [] or all(
            psutil.Process(p).name() != "proxy_child" for p in processes_naming(tmp_path / "worker"))
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()


def test_without_isolation_a_worker_that_dies_loses_only_the_case_it_ran(faulty_system, tmp_path):
    """The process pool: one case per worker at a time, so the case whose FMU crashed its worker is known."""
    spec = sweep_file(tmp_path, faulty_system, [0, 7, 9, 1], "")
    result = orchestrator.run_sweep(spec, tmp_path / "out", executor="processes", workers=2, report=False)
    found = statuses(result)
    assert sorted(found) == [0, 1, 7, 9]
    assert found[0] == ("ok", "") and found[1][0] == "failed"
    assert found[7] == ("crashed", "the worker process running this case was ended by signal 11 (SIGSEGV): an FMU "
                                   "in it crashed (isolate its FMUs, e.g. isolate = true in the sweep file, to name "
                                   "the component and keep the worker)")
    assert found[9][0] == "crashed" and "exited with status 3" in found[9][1]


def test_a_sweep_file_with_a_bad_isolation_value_is_refused(faulty_system, tmp_path):
    for isolation, message in (("isolate = 3", "isolate: must be true, false or a list of component names"),
                               ('isolate = ["Nope"]', "--isolate Nope: no component of that name"),
                               ("step_timeout = -2", "step_timeout: must be a number of seconds >= 0")):
        spec = sweep_file(tmp_path, faulty_system, [0], isolation)
        with pytest.raises(orchestrator.InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
            orchestrator.run_sweep(spec, tmp_path / "out", executor="serial", report=False)


def documented_crashes() -> list[tuple[list[str], str, int]]:
    """(arguments, message, exit code) of each command in the isolation example of docs/errors.md."""
    import re
    import shlex

    text = (REPO / "docs" / "errors.md").read_text(encoding="utf-8")
    block = re.search(r"## FMUs that crash or hang.*?```text\n(.*?)```", text, flags=re.S).group(1).splitlines()
    return [(shlex.split(line[len("$ quadcosim "):]), block[i + 1], int(block[i + 2].split()[-1]))
            for i, line in enumerate(block) if line.startswith("$ quadcosim ")]


@pytest.mark.parametrize("args, message, code", documented_crashes(),
                         ids=[a[5] for a, _, _ in documented_crashes()])
def test_the_documented_crash_messages_are_what_users_see(faulty_system, tmp_path, args, message, code):
    args = [str(faulty_system) if a == "ssp/faulty.ssd" else a for a in args]
    done = Sandbox(tmp_path).run(*args, "--quiet")  # its results go to the default folder, results/
    assert (done.code, done.err.strip()) == (code, message)
    assert done.leftovers == [] and processes_naming(tmp_path) == []


def test_the_components_of_fmus_quadcosim_did_not_build_are_known(faulty_system, reference_fmus, tmp_path):
    """What `evaluate` isolates by default: FMUs of other tools (the test FMU, the Reference FMUs)."""
    from orchestrator.project import third_party_components

    with load_system(faulty_system) as system:
        assert third_party_components(system) == ("Faulty",)
    ssd = system_of(tmp_path / "ref.ssd", {"V": reference_fmus["VanDerPol"], "D": reference_fmus["Dahlquist"]})
    with load_system(ssd) as system:
        assert third_party_components(system) == ("V", "D")
    with load_system(DEFAULT) as system:
        assert third_party_components(system) == ()
