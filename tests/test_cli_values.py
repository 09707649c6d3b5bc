"""Bad values on the command line: a clear message before anything runs, "did you mean" for names, exit 2."""

from __future__ import annotations

import pytest

from .conftest import REPO
from .helpers import Sandbox

DEFAULT = str(REPO / "ssp" / "SystemStructure.ssd")

CASES = {
    "zero step": (["--step", "0"], "the communication step must be > 0 s (got 0 s)"),
    "negative step": (["--step", "-0.001"], "the communication step must be > 0 s (got -0.001 s)"),
    "stop time at the start": (["--stop-time", "0"], "the stop time (0 s) must be after the start time (0 s)"),
    "stop time before the start": (["--stop-time", "-1"], "the stop time (-1 s) must be after the start time (0 s)"),
    "infinite stop time": (["--stop-time", "inf"], "the stop time must be a finite number (got inf)"),
    "step that skips samples": (["--step", "0.0015"],
                                "the communication step 0.0015 s (--step) does not fit PositionController.Tc = "
                                "0.001 s, the sample period of PositionController: use a step of Tc/n"),
    "step longer than the sample period": (["--step", "0.002"],
                                           "the communication step 0.002 s (--step) does not fit "
                                           "PositionController.Tc = 0.001 s"),
    "sample period the file's step does not fit": (
        ["--set", "AttitudeController.Tc=0.0025"],
        "the communication step 0.001 s (baseStepSize of", "does not fit AttitudeController.Tc = 0.0025 s"),
    "unknown variable": (["--set", "Plant.Omega_mx=300"],
                         "--set: component 'Plant' (QuadrotorPlant.fmu) has no variable 'Omega_mx' "
                         '(did you mean "Omega_max"'),
    "renamed variable": (["--set", "Plant.model=1"],
                         "--set: component 'Plant' (QuadrotorPlant.fmu) has no variable 'model' (renamed: it is now "
                         "'dynamics')"),
    "unknown component": (["--set", "Plnt.m=1"], "--set: no component 'Plnt' (did you mean \"Plant\"?)"),
    "not a name": (["--set", "mass=1"], "--set: 'mass' must be 'Component.variable'"),
    "no value": (["--set", "Plant.m"], "--set 'Plant.m': expected NAME=VALUE"),
    "not a number": (["--set", "Plant.m=heavy"], "--set Plant.m: 'heavy' is not a number (m is Real)"),
    "not finite": (["--set", "Plant.m=nan"], "--set Plant.m: 'nan' is not a finite number"),
    "not an integer": (["--set", "AttitudeController.derivative_mode=1.5"],
                       "--set AttitudeController.derivative_mode: '1.5' is not an integer (derivative_mode is Integer)"),
    "not an item": (["--set", "AttitudeController.switching=1.5"],
                    "--set AttitudeController.switching: '1.5' is not an item of SwitchingFunction (sign = 0, sat = 1, "
                    "quasi = 2, tanh = 3, erf = 4)"),
    "not a Boolean": (["--set", "AttitudeController.yaw_ff=maybe"],
                      "--set AttitudeController.yaw_ff: 'maybe' is not a Boolean (use true or false)"),
    "an output": (["--set", "Plant.x=1"], "--set: Plant.x is an output; only parameters and inputs take values"),
    "unknown switching function": (["--switching", "sine"], "--switching: 'sine' is not an item of SwitchingFunction "
                                   "(sign = 0, sat = 1, quasi = 2, tanh = 3, erf = 4) (did you mean \"sign\"?)"),
    "unknown limit": (["--limit", "Plant.xx=-1:1"], "--limit: no output matches 'Plant.xx' (did you mean \"Plant.x\""),
    "limit without numbers": (["--limit", "Plant.x=a:b"], "--limit 'Plant.x=a:b': expected NAME=MIN:MAX with numbers"),
    "limit upside down": (["--limit", "Plant.x=1:-1"], "--limit 'Plant.x=1:-1': MIN must not be above MAX"),
    "unknown record pattern": (["--record", "Plant.X*"], "--record: no output matches 'Plant.X*'"),
}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.replace(" ", "-"))
def test_bad_run_values_are_refused_before_anything_runs(built, tmp_path, capsys, monkeypatch, case):
    args, *fragments = CASES[case]
    box = Sandbox(tmp_path)
    done = box.main("run", DEFAULT, *args, "--out", "out", "--quiet", capsys=capsys, monkeypatch=monkeypatch)
    done.refused(2, "quadcosim: error: ", *fragments)
    assert done.err.count("\n") == 1 and done.out == ""
    assert not box.out.exists()  # refused before the output folder is made


def test_a_step_that_divides_the_sample_period_runs(built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    box.main("run", DEFAULT, "--step", "0.00025", "--stop-time", "0.01", "--out", "out", "--quiet", "--no-plots",
             capsys=capsys, monkeypatch=monkeypatch).refused(0, "41 rows")


def test_values_argparse_cannot_read_get_its_usage_message(built, tmp_path):
    done = Sandbox(tmp_path).run("run", DEFAULT, "--stop-time", "soon", "--out", "out")
    done.refused(2, "usage: quadcosim run", "argument --stop-time: invalid float value: 'soon'")


def test_an_output_folder_that_cannot_be_made(built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    (box.cwd / "taken").write_text("a file where the folder should go")
    done = box.main("run", DEFAULT, "--stop-time", "0.01", "--out", "taken/out", "--quiet", capsys=capsys,
                    monkeypatch=monkeypatch)
    done.refused(2, "quadcosim: error: --out taken/out: cannot create the folder")


def documented_refusals() -> list[tuple[list[str], str]]:
    """(arguments, message) of each command in the 'Command-line values' example of docs/errors.md."""
    import re
    import shlex

    text = (REPO / "docs" / "errors.md").read_text(encoding="utf-8")
    block = re.search(r"## Command-line values.*?```text\n(.*?)```", text, flags=re.S).group(1).splitlines()
    return [(shlex.split(line[len("$ quadcosim "):]), block[i + 1]) for i, line in enumerate(block)
            if line.startswith("$ quadcosim ")]


@pytest.mark.parametrize("args, message", documented_refusals(), ids=[" ".join(a) for a, _ in documented_refusals()])
def test_the_documented_messages_are_what_users_see(built, tmp_path, capsys, monkeypatch, args, message):
    done = Sandbox(tmp_path).main(*args, "--quiet", capsys=capsys, monkeypatch=monkeypatch)
    assert done.refused(2).err.strip() == message
