"""FMUs that nobody here wrote: the Modelica Reference FMUs (FMI 2.0, built from source with CMake by the
test session) in our master, alone and connected, against fmpy.simulate_fmu of the same FMU with the
same steps, and on libcosim where it records the types."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

import orchestrator
from orchestrator import InputError, simulate
from orchestrator.engine.recorder import read_results

from .helpers import Sandbox, system_of

#: each co-simulation Reference FMU with its default experiment (stop time, step)
ALONE = {"BouncingBall": (3.0, 1e-2), "Dahlquist": (10.0, 0.1), "VanDerPol": (20.0, 1e-2), "Stair": (10.0, 0.2),
         "Resource": (1.0, 0.1), "Feedthrough": (2.0, 0.1)}
FEEDTHROUGH = {"Float64_continuous_input": 1.5, "Float64_discrete_input": -2.25, "Int32_input": 7,
               "Boolean_input": True, "String_input": 'a "quoted" text', "Enumeration_input": 2}
TYPED = ("Float64_continuous", "Float64_discrete", "Int32", "Boolean", "String", "Enumeration")


@pytest.mark.parametrize("name", ALONE)
def test_each_reference_fmu_alone_equals_fmpy(reference_fmus, tmp_path, name):
    stop, h = ALONE[name]
    ours = simulate(system_of(tmp_path / f"{name}.ssd", {name: reference_fmus[name]}, stop_time=stop, step=h),
                    limits={})
    theirs = simulate_fmu(str(reference_fmus[name]), stop_time=stop, step_size=h, output_interval=h,
                          fmi_type="CoSimulation")
    assert ours.status == "ok" and len(ours["time"]) == len(theirs) > 5
    assert np.array_equal(ours["time"], theirs["time"])
    for column in theirs.dtype.names[1:]:  # every output fmpy records, with fmpy's dtype, bit for bit
        assert ours[f"{name}.{column}"].dtype == theirs[column].dtype, column
        assert np.array_equal(ours[f"{name}.{column}"], theirs[column]), column
    if name == "Stair":  # it asks to end the simulation at 9 s (fmi2Terminated), as fmpy stops it too
        assert ours.settings["terminated_by"] == {"component": "Stair", "time": 9.0}
        assert ours["Stair.counter"][-1] == 10


def test_every_type_runs_through_a_chain_of_feedthroughs(reference_fmus, tmp_path):
    fmu = reference_fmus["Feedthrough"]
    chain = [(f"A.{t}_output", f"B.{t}_input") for t in TYPED] + [(f"B.{t}_output", f"C.{t}_input") for t in TYPED]
    ssd = system_of(tmp_path / "chain.ssd", {"A": fmu, "B": fmu, "C": fmu}, chain,
                    {f"A.{k}": v for k, v in FEEDTHROUGH.items()}, stop_time=0.5, step=0.1)
    assert orchestrator.validate(ssd) == []
    r = simulate(ssd, output=tmp_path / "results.csv", limits={})
    theirs = simulate_fmu(str(fmu), stop_time=0.5, step_size=0.1, output_interval=0.1, fmi_type="CoSimulation",
                          start_values=FEEDTHROUGH)
    for t in TYPED:  # what A puts out reaches C unchanged, in every row, as fmpy's run of A alone
        c = r[f"C.{t}_output"]
        if t == "String":
            assert c.dtype == object and list(c) == [FEEDTHROUGH["String_input"]] * 6
        else:
            assert np.array_equal(c, theirs[f"{t}_output"]) and c.dtype == theirs[f"{t}_output"].dtype, t
    assert r["C.Boolean_output"].dtype == np.bool_ and r["C.Int32_output"].dtype == np.int32
    back = read_results(tmp_path / "results.csv")  # a column each; strings quoted (with "" inside)
    assert list(back["C.String_output"]) == [FEEDTHROUGH["String_input"]] * 6
    assert np.array_equal(back["C.Int32_output"], [7.0] * 6) and np.array_equal(back["C.Boolean_output"], [1.0] * 6)
    assert '"a ""quoted"" text"' in (tmp_path / "results.csv").read_text()


def test_stair_counts_into_a_feedthrough_and_results_csv_is_fmpys(reference_fmus, tmp_path):
    ssd = system_of(tmp_path / "stair.ssd", {"Stair": reference_fmus["Stair"], "F": reference_fmus["Feedthrough"]},
                    [("Stair.counter", "F.Int32_input")], stop_time=5.0, step=0.2)
    r = simulate(ssd, output=tmp_path / "results.csv", record=["Stair.*", "F.Int32_output", "F.Boolean_output"])
    theirs = simulate_fmu(str(reference_fmus["Stair"]), stop_time=5.0, step_size=0.2, output_interval=0.2,
                          fmi_type="CoSimulation")
    assert np.array_equal(r["Stair.counter"], theirs["counter"])
    assert np.array_equal(r["F.Int32_output"], theirs["counter"])  # direct feedthrough: the same instant
    fmpys = read_csv(str(tmp_path / "results.csv"))  # fmpy's own reader takes a file without String columns
    assert np.array_equal(fmpys["F.Int32_output"], theirs["counter"].astype(float))
    assert list(fmpys.dtype.names) == ["time", "Stair.counter", "F.Int32_output", "F.Boolean_output"]


def test_libcosim_runs_integer_outputs_like_our_jacobi_run(reference_fmus, tmp_path):
    components = {"Stair": reference_fmus["Stair"], "F": reference_fmus["Feedthrough"]}
    with_enumerations = system_of(tmp_path / "enum.ssd", components, [("Stair.counter", "F.Int32_input")])
    with pytest.raises(InputError, match="libcosim cannot read ssc:Enumeration connectors"):
        simulate(with_enumerations, engine="libcosim")  # refused: libcosim's parser would abort the process
    ssd = system_of(tmp_path / "stair.ssd", components, [("Stair.counter", "F.Int32_input")], stop_time=5.0,
                    step=0.2, enumerations_as="Integer")
    record = ["Stair.counter", "F.Int32_output", "F.Float64_continuous_output"]
    ours = simulate(ssd, algorithm="jacobi", record=record)
    libcosim = simulate(ssd, engine="libcosim", record=record)
    for name in record:
        assert np.array_equal(ours[name], libcosim[name]), name
    with pytest.raises(InputError, match="libcosim's observer records Real and Integer values only; F.Boolean_output"):
        simulate(ssd, engine="libcosim", record=["F.Boolean_output"])


def test_type_rules_and_bad_values_are_refused_before_the_first_step(reference_fmus, tmp_path):
    fmu = reference_fmus["Feedthrough"]
    wrong = system_of(tmp_path / "wrong.ssd", {"A": fmu, "B": fmu}, [("A.String_output", "B.Float64_continuous_input")])
    problems = orchestrator.validate(wrong)
    assert any("connection A.String_output -> B.Float64_continuous_input: type mismatch, String to Real" in p
               for p in problems), problems
    done = Sandbox(tmp_path / "box").run("run", str(wrong), "--out", "out", "--quiet")
    done.refused(2, "type mismatch, String to Real")
    alone = system_of(tmp_path / "alone.ssd", {"F": fmu})
    with pytest.raises(InputError, match=r"F.Enumeration_input: 3 is not an item of Option \(Option 1 = 1, Option 2 = 2\)"):
        simulate(alone, parameters={"F.Enumeration_input": 3})
    r = simulate(alone, parameters={"F.Enumeration_input": "Option 2"}, stop_time=0.02)  # by item name too
    assert list(r["F.Enumeration_output"]) == [2, 2, 2]
    with pytest.raises(InputError, match="'1.5' is not an integer"):
        simulate(alone, parameters={"F.Int32_input": "1.5"})
    with pytest.raises(InputError, match="the output interval 0.015 s is not a whole number of 0.01 s"):
        simulate(alone, stop_time=0.2, output_interval=0.015)


def test_an_fmu_without_co_simulation_is_refused_with_that_message(reference_fmus, tmp_path):
    me_only = tmp_path / "DahlquistME.fmu"
    with zipfile.ZipFile(reference_fmus["Dahlquist"]) as src, zipfile.ZipFile(me_only, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                start, end = text.index("<CoSimulation"), text.index("</CoSimulation>") + len("</CoSimulation>")
                data = (text[:start] + text[end:]).encode()
            dst.writestr(info, data)
    ssd = system_of(tmp_path / "me.ssd", {"D": reference_fmus["Dahlquist"]})
    ssd.write_text(ssd.read_text().replace(str(reference_fmus["Dahlquist"].resolve()), str(me_only)))
    problems = orchestrator.validate(ssd)
    assert any("the FMU does not support co-simulation" in p and "DahlquistME.fmu" in p for p in problems), problems


def test_a_system_that_is_not_the_quadrotor_gets_a_summary_and_a_plot_of_its_outputs(reference_fmus, tmp_path):
    ssd = system_of(tmp_path / "mixed.ssd", {"Stair": reference_fmus["Stair"], "F": reference_fmus["Feedthrough"],
                                             "Ball": reference_fmus["BouncingBall"]},
                    [("Stair.counter", "F.Int32_input")], {"F.String_input": "hello"}, stop_time=3.0, step=0.01)
    done = Sandbox(tmp_path / "box").run("run", str(ssd), "--out", "out", "--quiet")
    assert done.code == 0, done.text[-3000:]
    assert "nan" not in done.out.lower() and "RMSE" not in done.out
    lines = {line.split()[0]: line.split()[1:] for line in done.out.splitlines() if line.startswith(("Stair.", "Ball.", "F."))}
    assert lines["Stair.counter"] == ["4", "1", "4"]  # final, min, max
    assert lines["F.String_output"] == ["'hello'"]
    assert float(lines["Ball.h"][2]) == 1.0  # it starts at 1 m
    png = tmp_path / "box" / "cwd" / "out" / "outputs.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    from matplotlib.image import imread

    pixels = imread(str(png))
    assert pixels.shape[0] > pixels.shape[1] and (pixels[..., :3] < 0.5).mean() > 0.01  # drawn lines, not blank


def test_parquet_results_carry_the_types_and_a_provenance_block(reference_fmus, tmp_path):
    import hashlib
    import json

    import pandas as pd
    import pyarrow.parquet as pq

    fmu = reference_fmus["Feedthrough"]
    ssd = system_of(tmp_path / "f.ssd", {"F": fmu}, [], {f"F.{k}": v for k, v in FEEDTHROUGH.items()},
                    stop_time=0.5, step=0.1)
    r = simulate(ssd, output=tmp_path / "results.parquet")
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.column_names == list(r.values.dtype.names)
    frame = pd.read_parquet(tmp_path / "results.parquet")
    for name in r.values.dtype.names:  # the same columns as the API's array, with their types
        assert list(frame[name]) == list(r[name]), name
    assert str(table.schema.field("F.Int32_output").type) == "int32"
    assert str(table.schema.field("F.Boolean_output").type) == "bool"
    assert str(table.schema.field("F.String_output").type) == "string"
    provenance = json.loads(table.schema.metadata[b"quadcosim"])
    assert provenance["fmus"]["F"]["sha256"] == hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert provenance["system"]["sha256"] == hashlib.sha256(ssd.read_bytes()).hexdigest()
    assert provenance["settings"]["stop_time"] == 0.5 and provenance["versions"]["fmpy"]


def test_the_output_interval_keeps_every_nth_row(built, reference_fmus, tmp_path):
    ssd = system_of(tmp_path / "ball.ssd", {"Ball": reference_fmus["BouncingBall"]}, stop_time=3.0, step=0.01)
    every = simulate(ssd, limits={})
    sparse = simulate(ssd, limits={}, output_interval=0.1, output=tmp_path / "r.csv")
    assert np.array_equal(sparse.values, every.values[::10]) and len(sparse["time"]) == 31
    assert len(read_results(tmp_path / "r.csv")["time"]) == 31
    lc = simulate(built / "quadrotor.ssp", engine="libcosim", stop_time=0.1, output_interval=0.01,
                  record=["Plant.x"])
    assert np.allclose(lc["time"], np.arange(11) * 0.01, rtol=0, atol=1e-12)


def test_the_fmus_messages_are_kept_in_the_output_folder_and_the_log_options(built, tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", "--stop-time", "0.1", "--set", "Plant.m=-1", "--out", "out", "--quiet",
                   "--log-file", "run.log", "--log-level", "debug")
    assert done.code == 1 and "m must be > 0" in done.err, done.text[-2000:]  # the failure names the FMU's words
    fmu_log = (box.out / "fmu.log").read_text()
    assert "ERROR Plant [" in fmu_log and "m must be > 0" in fmu_log
    assert "m must be > 0" in (box.cwd / "run.log").read_text()
    assert done.leftovers == []
