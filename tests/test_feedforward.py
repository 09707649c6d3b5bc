"""The desired-angle feed-forward under the realistic sensors (orchestrator/studies/feedforward.py, issue 24): the
linear model against flights of ssp/Realistic.ssd, the bandwidth it chooses, and the noise-free command that the
attitude is scored against (orchestrator/studies/command.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.core.realistic_loop import REALISTIC_OMEGA_F
from orchestrator.engine.system import load_system
from orchestrator.studies.command import outer_loop_of
from orchestrator.studies.feedforward import FeedforwardLoop, choose_bandwidth, noise_sources, predict
from orchestrator.studies.metrics import clean_attitude_errors, rms_above

from .conftest import REPO
from .helpers import simulate

REALISTIC = REPO / "ssp" / "Realistic.ssd"
EXACT = {"Sensors.sigma_position": 0.0, "Sensors.sigma_velocity": 0.0, "Sensors.sigma_attitude": 0.0,
         "Sensors.sigma_gyro": 0.0, "Sensors.bias_walk_gyro": 0.0}


def test_the_noise_sources_of_the_realistic_sensors():
    s = noise_sources()
    assert s.command_std_rad == pytest.approx(math.hypot(2.0 * 0.002, 1.0 * 0.01) / 9.81)
    assert (s.hold_samples, s.delay_samples, s.attitude_std_rad, s.gyro_std_rad_s) == (10, 10, 0.002, 0.005)
    off = s.without("command", "gyro")
    assert off.command_std_rad == 0.0 and off.gyro_std_rad_s == 0.0 and off.attitude_std_rad == 0.002
    with pytest.raises(ValueError, match="unknown noise source"):
        s.without("wind")


@pytest.mark.parametrize("omega_f", [100.0, REALISTIC_OMEGA_F])
def test_the_model_predicts_a_flight_with_exact_sensors(built, omega_f):
    """Every sensor exact (their sampling and delays kept): what is left is the noise-free command's 100 Hz
    staircase. The model's roll error against that command and its roll-torque ripple against a 10 s flight."""
    data = simulate(REALISTIC, stop_time=10.0, parameters={**EXACT, "AttitudeController.omega_f": omega_f,
                                                           "Plant.internal_step": 1e-3})
    with load_system(REALISTIC) as system:
        errors = clean_attitude_errors(data, outer_loop_of(system, EXACT))
    roll = float(np.sqrt(np.mean(errors[0] ** 2)))
    ripple = rms_above(data["Plant.u2_realised"], 1e-3, 10.0)
    p = predict(FeedforwardLoop(omega_f=omega_f), noise_sources().without("command", "attitude", "gyro"))
    assert p.error_rad == pytest.approx(roll, rel=0.1)
    assert p.torque_ripple_Nm == pytest.approx(ripple, rel=0.15)


def test_the_bandwidth_is_the_models_choice_and_cuts_the_ripple():
    """The realistic world flies the bandwidth of least predicted attitude error; there the ripple is under a third
    of model §8's 100 rad/s; the flat outputs' derivatives would be better still (the follow-up)."""
    choice = choose_bandwidth(noise_sources(), candidates=(20.0, REALISTIC_OMEGA_F, 50.0, 100.0))
    assert choice.omega_f == REALISTIC_OMEGA_F
    best, spec = choice.best, choice.at(100.0)
    assert best.error_rad < spec.error_rad and best.torque_ripple_Nm < spec.torque_ripple_Nm / 3
    assert choice.flat.error_rad < best.error_rad and choice.flat.torque_ripple_Nm < best.torque_ripple_Nm
    assert choice.zero.error_rad > 3 * best.error_rad  # no feed-forward: the helix's acceleration is missing
    # under the noise s spreads beyond the layer and the law's gain falls (statistical linearisation)
    assert spec.s_std_rad_s > 0.01 and spec.lambda_eff < 0.3 * 105.0
    with pytest.raises(ValueError, match="not among the candidates"):
        choice.at(7.0)


def test_the_noise_free_command_without_sensors_is_the_commanded_one(built):
    """The ideal world has no sensors: the replay of the position loop on the plant's states is the PD's own output."""
    path = REPO / "ssp" / "SystemStructure.ssd"
    data = simulate(path, stop_time=2.0)
    with load_system(path) as system:
        errors = clean_attitude_errors(data, outer_loop_of(system))
    commanded = data["Plant.phi"] - data["PositionController.phi_d"]
    assert np.max(np.abs(errors[0] - commanded)) < 1e-12
