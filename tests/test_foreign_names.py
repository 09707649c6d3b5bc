"""A block whose names are not ours (an FMU of another tool): the sample-period check on a parameter of another
name, and sweeps that record its outputs and refuse a metric they cannot compute, unless it is mapped.

The foreign block is our PID attitude controller under other names in its modelDescription.xml (its sample period
`Ts`, its torques `Mx`, `My`, `Mz`): the same numbers, so the mapped metrics must equal those of the original."""

from __future__ import annotations

import pytest

import orchestrator
from orchestrator import InputError, SimulationError
from orchestrator.api import run_sweep

from .conftest import REPO
from .helpers import Sandbox, edited_copy, renamed_fmu, swap_component

TORQUES = {"u2": "Mx", "u3": "My", "u4": "Mz"}


@pytest.fixture(scope="module")
def foreign_system(built, tmp_path_factory):
    folder = tmp_path_factory.mktemp("foreign")
    fmu = renamed_fmu(built / "fmus" / "PidAttitudeController.fmu", folder / "ForeignPd.fmu", {"Tc": "Ts", **TORQUES})
    return edited_copy(folder, lambda root: swap_component(root, "AttitudeController", fmu, TORQUES),
                       source="PidAttitude.ssd", name="foreign.ssd")


def test_a_step_that_skips_the_samples_of_a_parameter_of_another_name_is_refused_before_the_run(foreign_system,
                                                                                             tmp_path):
    slower = {"PositionController.Tc": 2e-3}  # our own block samples at the step
    with pytest.raises(SimulationError, match="t = 0 s AttitudeController: fmi2DoStep returned Discard .* skips the "
                                              "sample"):  # unnamed: only the FMU refuses, at t = 0
        orchestrator.simulate(foreign_system, stop_time=0.1, step=2e-3, parameters=slower)
    with pytest.raises(InputError, match=r"the communication step 0.002 s \(--step\) does not fit "
                                         r"AttitudeController.Ts = 0.001 s, the sample period of AttitudeController"):
        orchestrator.simulate(foreign_system, stop_time=0.1, step=2e-3, sample_periods={"AttitudeController": "Ts"},
                              parameters=slower)
    box = Sandbox(tmp_path)
    box.run("run", str(foreign_system), "--step", "0.002", "--set", "PositionController.Tc=0.002", "--sample-period",
            "AttitudeController.Ts", "--out", "out", "--quiet").refused(2, "does not fit AttitudeController.Ts = 0.001 s")
    assert not box.out.exists()
    with pytest.raises(InputError, match=r'AttitudeController.Tss is named as the sample period of AttitudeController, '
                                         r'but it is no such variable \(did you mean "Ts"'):
        orchestrator.simulate(foreign_system, stop_time=0.1, sample_periods={"AttitudeController": "Tss"})
    with pytest.raises(InputError, match="AttitudeController.kP_phi .* but it is a parameter Real in 1/s2"):
        orchestrator.simulate(foreign_system, stop_time=0.1, sample_periods={"AttitudeController": "kP_phi"})
    r = orchestrator.simulate(foreign_system, stop_time=0.1, step=5e-4, sample_periods={"AttitudeController": "Ts"},
                              parameters={"AttitudeController.Ts": 1e-3})  # Ts / 2: it fits
    assert r.ok and r["AttitudeController.Mx"][-1] != 0.0


def _sweep(tmp_path, system, extra: str = "") -> object:
    spec = tmp_path / "sweep.toml"
    spec.write_text(f'system = "{system}"\nstop_time = 0.5\nmetrics = ["rmse_attitude_rad", "u2_tv_rate", '
                    f'"u2_command_tv_rate", "max_abs_s_phi"]\n[set]\n"Plant.internal_step" = 1e-3\n'
                    f'[grid]\n"PositionController.kP_x" = [1.0, 2.0]\n{extra}')
    return spec


def test_a_sweep_refuses_a_metric_of_outputs_it_lacks_and_computes_it_when_mapped(foreign_system, tmp_path):
    with pytest.raises(InputError, match=r"u2_command_tv_rate needs an output named u2 \(the commanded roll torque "
                                         r"\[N m\]\), which no component of foreign.ssd has: map the output"):
        run_sweep(_sweep(tmp_path, foreign_system), tmp_path / "refused", executor="serial", report=False)
    assert not (tmp_path / "refused" / "results.csv").exists()
    mapped = run_sweep(_sweep(tmp_path, foreign_system, '[map]\n"AttitudeController.Mx" = "u2"\n'
                                                        '[sample_periods]\nAttitudeController = "Ts"\n'),
                       tmp_path / "mapped", executor="serial", report=False)
    ours = run_sweep(_sweep(tmp_path, REPO / "ssp" / "PidAttitude.ssd"), tmp_path / "ours", executor="serial",
                     report=False)
    assert mapped.failed == ours.failed == 0 and len(mapped.rows) == 2
    for a, b in zip(mapped.rows, ours.rows):  # the same block under other names: the same numbers
        for metric in ("rmse_attitude_rad", "u2_tv_rate", "u2_command_tv_rate"):
            assert a[metric] == b[metric] and a[metric] > 0, metric
        assert a["max_abs_s_phi"] != a["max_abs_s_phi"]  # NaN by definition: a PID has no sliding variable
