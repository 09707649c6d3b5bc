"""The built FMUs: valid, complete model descriptions, reproducible, and the expected numbers when run alone."""

from __future__ import annotations

import hashlib
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.blocks import BLOCKS, block_class
from fmus.core import mixer
from fmus.core.parameters import QuadrotorParameters
from fmus.core.reference import helix
from fmus.fmi import compiled_modules
from fmus.fmi.compiled_modules import SUFFIX
from fmus.fmi.build import (PYTHONFMU_LIBRARY, RUNTIME_RECORD, _compile_launcher, build_fmu, import_closure,
                             launcher_binary, libpython_path)

from orchestrator.engine.fmu import FmuInstance, FmuModel

from .conftest import FMU_NAMES, REPO
from .helpers import fmu_alone, initialize_alone

P = QuadrotorParameters()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_finds_no_problems(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_variable_has_a_description_and_every_real_an_si_unit(fmu_paths, name):
    md = read_model_description(fmu_paths[name])
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    assert md.defaultExperiment is not None and md.defaultExperiment.stopTime and md.defaultExperiment.stepSize
    steps = (float(md.defaultExperiment.stopTime) - float(md.defaultExperiment.startTime or 0)) / float(md.defaultExperiment.stepSize)
    assert steps <= 1000  # fmpy keeps the default step (it doubles it above 1000 steps)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_declared_output_dependencies_match_the_block(fmu_paths, name):
    md = read_model_description(fmu_paths[name])
    declared = {v.name: set(v.depends_on) for v in block_class(name).VARIABLES if v.causality == "output"}
    outputs = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert outputs == declared
    assert {u.variable.name for u in md.initialUnknowns} == set(declared)
    if name in ("QuadrotorPlant", "ReferenceTrajectory"):
        assert all(not deps for deps in outputs.values())  # no direct feedthrough


def test_builds_are_byte_reproducible(tmp_path, fmu_paths):
    _compile_launcher.cache_clear()  # compile the launcher again, not the bytes this process kept
    for name in FMU_NAMES:
        again = build_fmu(name, tmp_path)
        assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(fmu_paths[name].read_bytes()).digest()


def test_every_fmu_carries_the_launcher_and_the_runtime_it_loads(fmu_paths):
    import sysconfig

    with zipfile.ZipFile(fmu_paths["QuadrotorPlant"]) as zf:
        launcher = zf.read("binaries/linux64/QuadrotorPlant.so")
        pythonfmu_library = zf.read(f"binaries/linux64/{PYTHONFMU_LIBRARY}")
        record = zf.read(f"resources/{RUNTIME_RECORD}").decode()
    assert launcher == launcher_binary() and launcher != pythonfmu_library
    assert b"_Py_NoneStruct" not in launcher and b"_Py_NoneStruct" in pythonfmu_library  # no libpython link
    assert f"python_version={sysconfig.get_config_var('VERSION')}\n" in record
    assert f"libpython={libpython_path()}\n" in record and libpython_path().is_file()
    md = read_model_description(fmu_paths["QuadrotorPlant"])
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool


@pytest.mark.parametrize("how", ["no compiler on PATH", "CC names no program"])
def test_a_build_without_a_c_compiler_says_what_is_missing(tmp_path, how):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "CC"}
    if how == "no compiler on PATH":
        env["PATH"] = str(tmp_path / "empty")
        expected = "needs a C compiler: none found (no cc or gcc on PATH, no $CC)"
    else:
        env["CC"] = "/opt/none/cc"
        expected = "cannot run the C compiler '/opt/none/cc' to build the FMUs' launcher"
    done = subprocess.run([str(Path(sys.executable).with_name("quadcosim")), "build", "--out-dir", str(tmp_path / "b")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2 and expected in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not list((tmp_path / "b").rglob("*.fmu"))


def _installed_licence(distribution: str) -> bytes:
    """The licence file a distribution installed in its dist-info (License-File, in licenses/ or beside METADATA)."""
    from importlib.metadata import distribution as find

    dist = find(distribution)
    for name in dist.metadata.get_all("License-File") or []:
        for candidate in (f"licenses/{name}", name):
            text = dist.read_text(candidate)
            if text is not None:
                return text.encode()
    raise AssertionError(f"{distribution} installed no licence file")


@pytest.mark.parametrize("version", [2, 3])
def test_every_fmu_carries_our_licence_and_its_runtimes_and_a_binary_for_linux_only(built, version):
    """documentation/licenses/: license.txt (FMI's entry point) ends with LICENSE, and the runtime's MIT texts are
    the ones its installed distribution carries (pythonfmu3, a fork of pythonfmu, comes with pythonfmu's too)."""
    folder, platform, notices = (("fmus", "linux64", ("pythonfmu",)) if version == 2
                                 else ("fmus3", "x86_64-linux", ("pythonfmu3", "pythonfmu")))
    ours = (REPO / "LICENSE").read_bytes()
    assert b"Copyright (c) 2026 the quadcosim contributors" in ours
    assert (REPO / "fmus" / "fmi" / "licenses" / "quadcosim.txt").read_bytes() == ours
    for name in FMU_NAMES:
        with zipfile.ZipFile(built / folder / f"{name}.fmu") as zf:
            listed = sorted(n for n in zf.namelist() if n.startswith("documentation/licenses/"))
            assert listed == sorted(["documentation/licenses/license.txt",
                                     *(f"documentation/licenses/{n}.txt" for n in notices)]), name
            entry = zf.read("documentation/licenses/license.txt")
            assert entry.endswith(ours) and all(f"{n}.txt".encode() in entry for n in notices)
            for notice in notices:
                assert zf.read(f"documentation/licenses/{notice}.txt") == _installed_licence(notice)
            binaries = {n for n in zf.namelist() if n.startswith("binaries/")}
            assert binaries == {f"binaries/{platform}/{name}.so", f"binaries/{platform}/{PYTHONFMU_LIBRARY}"}


@pytest.mark.parametrize("machine", [("Darwin", "arm64"), ("Windows", "AMD64"), ("Linux", "aarch64")])
def test_a_build_elsewhere_than_linux_x86_64_says_so_in_one_sentence(monkeypatch, tmp_path, capsys, machine):
    import platform

    from orchestrator.cli import main

    monkeypatch.setattr(platform, "system", lambda: machine[0])
    monkeypatch.setattr(platform, "machine", lambda: machine[1])
    assert main(["build", "--out-dir", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err == ("quadcosim: error: quadcosim build makes FMUs on Linux x86_64 only (their binaries are pythonfmu's "
                   "Linux x86_64 library and the launcher compiled on the machine), and this is "
                   f"{machine[0]} {machine[1]}\n"), err
    assert not (tmp_path / "b").exists() or not list((tmp_path / "b").rglob("*.fmu"))


@pytest.mark.parametrize("version", [2, 3])
def test_a_warning_in_a_launcher_fails_the_build(version):
    """The launchers compile with -Wall -Wextra -Werror: they are clean, and a new warning stops the build."""
    from fmus.fmi.build import BuildError, c_compiler, launcher_sources

    sources = list(launcher_sources(version))
    name, text = sources[0]
    assert name == ("launcher.c" if version == 2 else "launcher3.c")
    sources[0] = (name, text + b"\nint quadcosim_warning_probe(int unused_argument) { return 0; }\n")
    with pytest.raises(BuildError, match=r"unused parameter .unused_argument. \[-Werror=unused-parameter\]"):
        _compile_launcher(tuple(c_compiler()), tuple(sources))


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("missing", ["value references", "values"])
def test_null_arrays_are_a_logged_error_not_a_crash(fmu_paths, fmu3_paths, tmp_path, version, missing, monkeypatch):
    """fmi2GetReal/SetReal/GetInteger/... (fmi3GetFloat64/...) with n > 0 and a NULL array: Error and a message,
    on the lean path and on pythonfmu's; the instance goes on (pythonfmu would read through the pointer)."""
    import ctypes

    for lean in ("1", "0"):
        monkeypatch.setenv("QUADCOSIM_LEAN_CALLS", lean)
        path = (fmu_paths if version == 2 else fmu3_paths)["IsmcAttitudeController"]
        model = FmuModel.load(path, tmp_path / f"v{version}-{missing[:5]}-{lean}")
        inst = FmuInstance(model, "nulls")
        try:
            initialize_alone(inst)
            vr = (ctypes.c_uint * 1)(model.variables["u2"].vr)
            buffer = (ctypes.c_double * 1)()  # large enough for every type
            names = {2: ("Real", "Integer", "Boolean", "String"), 3: ("Float64", "Int32", "Int64", "Boolean", "String")}
            for call in (f"fmi{version}{kind}{name}" for kind in ("Get", "Set") for name in names[version]):
                vp = ctypes.c_void_p
                shape = (vp, vp, ctypes.c_size_t, vp) + ((ctypes.c_size_t,) if version == 3 else ())
                fn = ctypes.PYFUNCTYPE(ctypes.c_int, *shape)(inst.function_address(call))
                args = [inst.c, None, 1, buffer] if missing == "value references" else [inst.c, vr, 1, None]
                assert fn(*args, *([1] if version == 3 else [])) == 3, call
                what = "the value-reference array" if missing == "value references" else "the value array"
                assert f"{call}: {what} is NULL for 1 value reference" in inst.messages[-1][1], inst.messages
                assert fn(inst.c, None, 0, None, *([0] if version == 3 else [])) == 0  # nothing to read or write
            assert inst.get_value(model.variables["k1_phi"]) == 5.0  # the instance goes on
        finally:
            inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_switching_is_an_enumeration_whose_values_the_law_computes_with(fmu_paths, fmu3_paths, tmp_path, version):
    """The ISMC's `switching` is an Enumeration of the five functions, values their codes (saved files and states
    keep their meaning), set through fmi2SetInteger (FMI 2.0) or fmi3SetInt64 (FMI 3.0); each item's torque is
    sign's plus -Ix lambda1 (sw(s) - sgn(s)) at the first sample, the only term of eq. (16) that sw enters."""
    from fmus.core.switching import FUNCTIONS, NAMES

    path = (fmu_paths if version == 2 else fmu3_paths)["IsmcAttitudeController"]
    (variable,) = [v for v in read_model_description(path).modelVariables if v.name == "switching"]
    assert variable.type == "Enumeration" and variable.declaredType.name == "SwitchingFunction"
    assert [(i.name, int(i.value)) for i in variable.declaredType.items] == [(n, c) for c, n in NAMES.items()]
    assert variable.start == "1" and variable.causality == "parameter"
    model = FmuModel.load(path, tmp_path / "x")
    switching, width = model.variables["switching"], model.variables["width"]
    assert switching.type == "Enumeration" and switching.items == tuple((n, c) for c, n in NAMES.items())
    torque, surface = {}, {}
    for code, name in NAMES.items():
        inst = FmuInstance(model, name)
        try:
            inst.set_value(switching, switching.enumeration_value(name))
            inst.set_value(width, 2.0)  # wide: the smooth functions differ from sign at s(0) = k1 e(0) = -0.5
            initialize_alone(inst)
            assert inst.get_value(switching) == code
            torque[code], surface[code] = (inst.get_value(model.variables[n]) for n in ("u2", "s_phi"))
        finally:
            inst.free()
    s = surface[0]
    assert s == pytest.approx(-0.5) and all(surface[c] == s for c in NAMES)
    Ix, lambda1 = P.Ix, 1.0  # the block's defaults (Table 2)
    for code in NAMES:
        expected = torque[0] - Ix * lambda1 * (FUNCTIONS[code](s, 2.0) - FUNCTIONS[0](s, 2.0))
        assert torque[code] == pytest.approx(expected, rel=1e-14, abs=1e-17), NAMES[code]
    assert len({round(t, 12) for t in torque.values()}) == 5  # five different laws


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_bundles_exactly_the_modules_it_imports(built, version):
    """The block's modules and its FMI version's binding (fmus/fmi/fmi2.py or fmi3.py), nothing else."""
    folder, prefix = ("fmus", "resources/qcfmu_") if version == 2 else ("fmus3", "resources/qcfmu3_")
    with zipfile.ZipFile(built / folder / "QuadrotorPlant.fmu") as zf:
        bundled = {n.split("/", 2)[2] for n in zf.namelist() if n.startswith(prefix) and not n.endswith("__init__.py")}
    sources = {"core/mixer.py", "core/parameters.py", "core/plant.py", "fmi/slave.py", "fmi/variables.py",
               "fmi/assign.py", "fmi/compiled_modules.py", "plant/quadrotor_plant.py", f"fmi/fmi{version}.py"}
    # and the compiled modules of those that have a .pxd beside them (fmus/fmi/law_compiler.py)
    compiled = {s[: -len(".py")] + SUFFIX for s in sources if (REPO / "fmus" / s).with_suffix(".pxd").is_file()}
    assert compiled == {"core/plant" + SUFFIX, "core/mixer" + SUFFIX, "fmi/assign" + SUFFIX}
    assert bundled == sources | (compiled if compiled_modules.enabled() else set())
    assert "fmus.core.ismc" not in import_closure(BLOCKS["QuadrotorPlant"])


def test_plant_alone_hovers_at_its_default_inputs(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"z0": 2.0})
    assert r["time"][-1] == pytest.approx(10.0)
    assert np.max(np.abs(r["z"] - 2.0)) < 1e-9
    assert np.allclose(r["Omega1"], P.hover_rotor_speed_rad_s)


def test_plant_alone_falls_freely_without_thrust(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"u1": 0.0}, stop_time=2.0, output_interval=0.01)
    assert np.allclose(r["z"], -P.g * r["time"] ** 2 / 2, rtol=1e-12, atol=1e-12)
    assert np.all(r["Omega1"][1:] == 0.0)


def test_plant_alone_turns_under_a_pure_torque(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"u2": 1e-3}, stop_time=0.5, output_interval=0.01)
    assert np.allclose(r["phi"], 0.5 * (1e-3 / P.Ix) * r["time"] ** 2, rtol=1e-9, atol=1e-14)


def test_rigid_model_option_runs(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"dynamics": 1, "u4": 1e-4}, stop_time=1.0,
                     output_interval=0.01)
    assert np.allclose(r["psi"], 0.5 * (1e-4 / P.Iz) * r["time"] ** 2, rtol=1e-9)


def test_reference_alone_is_the_spec_helix(fmu_paths):
    r = simulate_fmu(fmu_paths["ReferenceTrajectory"])
    assert r["time"][-1] == pytest.approx(30.0)
    for k in range(0, len(r), 25):
        expected = helix(float(r["time"][k]))
        assert r["x_d"][k] == pytest.approx(expected.x, abs=1e-12)
        assert r["z_d"][k] == pytest.approx(expected.z, abs=1e-12)
        assert r["psi_d_ddot"][k] == pytest.approx(expected.psi_ddot, abs=1e-12)


def test_position_controller_alone_answers_its_default_1_m_step(fmu_paths):
    r = simulate_fmu(fmu_paths["PdPositionController"])
    assert r["time"][-1] == pytest.approx(1.0)
    # e_x = -1 m, so v_x = kP = 2 m/s^2: theta_d = atan2(2, g), u1 = m sqrt(4 + g^2)
    assert np.allclose(r["theta_d"], math.atan2(2.0, P.g), rtol=1e-14)
    assert np.allclose(r["u1"], P.m * math.sqrt(4.0 + P.g**2), rtol=1e-14)
    assert np.allclose(r["phi_d"], 0.0)


def test_attitude_controller_alone_answers_its_default_roll_step(fmu_paths):
    r = simulate_fmu(fmu_paths["IsmcAttitudeController"])
    t = r["time"]
    # e = -0.1 rad, I = -0.1 t: s = k1 e + k2 I; u2 = Ix (-k2 e - lambda1 sat(s/w) - lambda2 s)
    s = 5 * -0.1 + 2 * (-0.1 * t)
    assert np.allclose(r["s_phi"], s, atol=1e-10)
    assert np.allclose(r["u2"], P.Ix * (0.2 + 1.0 - 5.0 * s), atol=1e-12)
    assert np.allclose(r["u3"], 0.0) and np.allclose(r["u4"], 0.0)


def test_controller_outputs_feed_through_before_any_step(fmu_paths, tmp_path):
    model = FmuModel.load(fmu_paths["PdPositionController"], tmp_path / "pd")
    with fmu_alone(model, "pd") as inst:
        x_d = model.variables["x_d"]
        theta_d = model.variables["theta_d"]
        before = inst.get_value(theta_d)
        inst.set_value(x_d, -1.0)
        assert inst.get_value(theta_d) == pytest.approx(-before)  # same instant, no doStep: direct feedthrough
        assert inst.do_step_fn(inst.c, 0.0, 1e-3, 1) == 0
        assert inst.get_value(theta_d) == pytest.approx(-before)


def test_a_step_that_skips_a_sample_is_refused_with_a_message(fmu_paths, tmp_path):
    model = FmuModel.load(fmu_paths["IsmcAttitudeController"], tmp_path / "ismc")
    with fmu_alone(model, "ismc") as inst:
        assert inst.do_step_fn(inst.c, 0.0, 1e-4, 1) == 0  # a step shorter than Tc is fine (outputs held)
        status = inst.do_step_fn(inst.c, 1e-4, 2e-3, 1)
        assert status == 2  # discard
        assert "skips the sample" in inst.messages[-1][1] and "Tc = 0.001" in inst.messages[-1][1]


def test_rotor_outputs_report_the_realised_command(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"u1": 30.0}, stop_time=0.1, output_interval=0.01)
    assert r["u1_realised"][-1] == pytest.approx(4 * P.b * P.Omega_max**2)  # clamped at Omega_max
    expected = mixer.realise(30.0, 0, 0, 0, P.b, P.d, P.l, P.Omega_max)
    assert r["Omega3"][-1] == pytest.approx(expected.Omega3)


def test_invalid_parameters_are_an_error_and_a_refused_step_never_fmi2_fatal(fmu_paths, tmp_path):
    """pythonfmu turns an exception leaving a block into fmi2Fatal and leaves the interpreter's state
    inconsistent: a host that goes on (a sweep worker) later crashed in the garbage collector. The blocks log
    the error and refuse the first doStep instead, so the instance can be reset or freed and the process
    goes on: here it fails and recovers 20 times."""
    model = FmuModel.load(fmu_paths["QuadrotorPlant"], tmp_path / "plant")
    for attempt in range(20):
        bad = attempt % 2 == 0
        with fmu_alone(model, "plant", {"m": -1.0 if bad else 0.7}) as inst:
            status = inst.do_step_fn(inst.c, 0.0, 1e-3, 1)
            if bad:
                assert status == 2 and "invalid parameters: m must be > 0 (got -1.0)" in inst.last_messages()
                inst.reset()  # fmi2Reset after the refusal gives a working instance again
                inst.set_value(model.variables["m"], 0.7)
                initialize_alone(inst)
                status = inst.do_step_fn(inst.c, 0.0, 1e-3, 1)
            assert status == 0 and inst.worst_status < 4 and not model.fatal
            assert inst.get_value(model.variables["z"]) < 0  # 0.7 kg on the hover thrust of 0.65 kg sinks


def test_repeated_instantiation_keeps_the_entry_modules_refcount_balanced(fmu_paths, tmp_path):
    """pythonfmu 0.7 drops one reference to the entry module's dict per instantiation; the entry module
    gives it back. Unbalanced (as with the earlier work-around, which pinned the dict in a list: counted
    and held alike), the count fell below the references held and the interpreter freed the dict twice at
    exit ('corrupted double-linked list' after a complete run)."""
    import gc
    import sys

    model = FmuModel.load(fmu_paths["PidAttitudeController"], tmp_path / "pid")
    counts = []
    for k in range(6):
        FmuInstance(model, f"pid{k}").free()
        entry = next(m for n, m in sys.modules.items() if n.startswith("quadcosim_PidAttitudeController_"))
        counts.append(sys.getrefcount(entry.__dict__) - 1)
    assert len(set(counts)) == 1, counts  # no reference lost (or leaked) per instantiation
    namespace = entry.__dict__
    held = 0  # the references its owners really hold (a list may hold it several times)
    for owner in gc.get_referrers(namespace):
        if isinstance(owner, list):
            held += sum(1 for item in owner if item is namespace)
        elif isinstance(owner, dict):
            held += sum(1 for value in owner.values() if value is namespace)
        else:
            held += 1
    assert sys.getrefcount(namespace) - 1 >= held  # never fewer counted references than held ones
