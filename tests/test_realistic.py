"""model Part II as FMUs and systems: each new block alone, ssp/Realistic.ssd and its variants, the limits of
Part I (the ideal limit of the realistic loop, the default results unchanged), the matched PID in the loop,
and libcosim on the realistic loop."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmus.core.estimator import blend
from fmus.core.parameters import HelixParameters, QuadrotorParameters
from fmus.core.reference import helix
from fmus.core.sensors import normal_samples
from fmus.core.sta import levant_gains
from orchestrator.engine.recorder import read_results

from .conftest import REPO, run_cli
from .helpers import simulate

P = QuadrotorParameters()
HOVER = P.hover_rotor_speed_rad_s
SSP = REPO / "ssp"
GROUPS = ("position", "velocity", "attitude", "gyro")

#: Realistic.ssd with every Part II effect at its ideal limit (model §20 -> Part I)
#: the realistic loop at Fig. 3's limit: instant motors, exact sensors sampled at every step, model §8's filter (the
#: realistic world's 30 rad/s answers the sensed position loop's staircase, which this limit does not have)
IDEAL = {"Motors.tau_m": 0.0, "Reference.smoothness": 2, "AttitudeController.omega_f": 100.0,
         **{f"Sensors.{kind}_{g}": 0.0 for g in GROUPS for kind in ("sigma", "bias_walk", "delay")},
         **{f"Sensors.sample_period_{g}": 1e-3 for g in GROUPS}}


# ---- each block alone (fmpy simulate with its default start values) ------------------------------------------
def test_motors_alone_step_from_hover_with_the_rms_of_the_exact_exponential(fmu_paths):
    r = simulate_fmu(fmu_paths["MotorDynamics"])
    tau, T = 0.02, 1e-3
    t = r["time"]
    assert t[-1] == pytest.approx(0.2) and np.allclose(r["Omega3"], HOVER) and np.allclose(r["Omega4"], HOVER)
    for name, command in (("Omega1", 300.0), ("Omega2", 150.0)):
        gap = HOVER - command  # Omega(t) = command + gap exp(-t/tau); the output at t_k is its RMS over [t_k, t_k + T]
        e1, e2 = np.exp(-t / tau) * -np.expm1(-T / tau), np.exp(-2 * t / tau) * -np.expm1(-2 * T / tau)
        rms = np.sqrt(command**2 + (2 * command * gap * tau * e1 + gap**2 * tau / 2 * e2) / T)
        assert np.allclose(r[name], rms, rtol=1e-12), name
        k = int(round(tau / T))  # 63.2 % of the step at t = tau, to within the half period the RMS looks ahead
        assert (r[name][k] - HOVER) / (command - HOVER) == pytest.approx(1 - math.exp(-(tau + T / 2) / tau), rel=1e-4)


def test_motors_hold_their_output_over_an_esc_period_longer_than_the_step(fmu_paths):
    r = simulate_fmu(fmu_paths["MotorDynamics"], start_values={"Tc": 2e-3}, stop_time=0.02,
                     step_size=1e-3, output_interval=1e-3)
    omega = r["Omega1"]
    assert np.all(omega[0:-1:2] == omega[1::2])  # latched every 2 ms, held in between
    assert np.all(np.diff(omega[::2]) > 0)


def test_allocator_alone_scales_a_roll_command_beyond_the_authority(fmu_paths):
    r = simulate_fmu(fmu_paths["ControlAllocator"])
    alpha = r["alpha"][-1]
    # hover thrust T = m g / 4b, roll part 1 N m / (2 l b): rotor 2 reaches 0 at alpha = T 2 l b / 1 N m
    assert alpha == pytest.approx(P.m * P.g / (4 * P.b) * 2 * P.l * P.b, rel=1e-12)
    assert r["Omega2_cmd"][-1] == 0.0 and r["u2_allocated"][-1] == pytest.approx(alpha, rel=1e-12)
    assert r["u1_allocated"][-1] == pytest.approx(P.m * P.g, rel=1e-12)


def test_sensors_alone_give_the_same_noise_whatever_the_communication_step(fmu_paths):
    coarse = simulate_fmu(fmu_paths["SensorModel"], step_size=1e-3, output_interval=1e-3)
    fine = simulate_fmu(fmu_paths["SensorModel"], step_size=5e-4, output_interval=1e-3)
    for name in coarse.dtype.names:
        assert np.array_equal(coarse[name], fine[name]), name
    assert np.allclose(coarse["phi"], 0.002 * np.array(normal_samples(1, "phi", "noise", len(coarse))), atol=1e-16)
    x = coarse["x"]
    assert np.all(x[:10] == x[0]) and x[10] != x[9]  # position at 100 Hz, held
    assert coarse["phi"].std() == pytest.approx(0.002, rel=0.15)
    other = simulate_fmu(fmu_paths["SensorModel"], start_values={"seed": 2}, step_size=1e-3, output_interval=1e-3)
    assert not np.array_equal(other["phi"], coarse["phi"])


def test_estimator_alone_settles_at_the_bias_error_tau_c_b(fmu_paths):
    r = simulate_fmu(fmu_paths["AttitudeEstimator"])
    alpha, k = blend(0.1, 1e-3), np.arange(len(r))
    assert np.allclose(r["phi"], 0.1 * 0.05 * (1 - alpha**k), rtol=1e-9, atol=1e-15)
    assert r["phi"][-1] == pytest.approx(0.005, rel=1e-4) and np.all(r["phi_dot"] == 0.05)


def test_super_twisting_alone_answers_its_default_roll_step(fmu_paths):
    r = simulate_fmu(fmu_paths["SuperTwistingAttitudeController"])
    t, Tc = r["time"], 1e-3
    alpha, beta = levant_gains(10.0)
    s = 5 * -0.1 + 2 * (-0.1 * t)  # e = -0.1 rad, I = -0.1 t
    z = beta * Tc * np.round(t / Tc)  # s < 0: z grows by beta Tc per sample
    assert np.allclose(r["s_phi"], s, atol=1e-10) and np.allclose(r["z_phi"], z, atol=1e-10)
    assert np.allclose(r["u2"], P.Ix * (0.2 + alpha * np.sqrt(-s) + z - 5.0 * s), atol=1e-12)
    assert np.allclose(r["u3"], 0.0) and np.allclose(r["u4"], 0.0)


def test_plant_driven_by_rotor_speeds_hovers_and_feels_its_cg_offset(fmu_paths):
    r = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"input_mode": 1, "z0": 1.0, "u1": 0.0})
    assert np.max(np.abs(r["z"] - 1.0)) < 1e-9  # u1 = 0 is ignored: the hover speeds hold it up
    assert np.allclose(r["Omega_d"], 0.0) and np.allclose(r["u1_realised"], P.m * P.g, rtol=1e-12)
    cg = simulate_fmu(fmu_paths["QuadrotorPlant"], start_values={"cg_y": 0.002}, stop_time=0.5, output_interval=0.01)
    accel = -0.002 * P.m * P.g / P.Ix  # the thrust's moment about the CG
    assert np.allclose(cg["phi"], 0.5 * accel * cg["time"] ** 2, rtol=1e-6, atol=1e-15)


def test_reference_alone_with_smoothness_4(fmu_paths):
    r = simulate_fmu(fmu_paths["ReferenceTrajectory"], start_values={"smoothness": 4})
    for k in range(0, len(r), 25):
        expected = helix(float(r["time"][k]), HelixParameters(smoothness=4))
        assert r["z_d"][k] == pytest.approx(expected.z, abs=1e-12)
        assert r["psi_d_ddot"][k] == pytest.approx(expected.psi_ddot, abs=1e-12)


# ---- the limits of Part I stay exact ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def fig3(built):
    return simulate(SSP / "SystemStructure.ssd", stop_time=30.0)


def _position_gap(a, b) -> float:
    return max(float(np.max(np.abs(a[f"Plant.{n}"] - b[f"Plant.{n}"]))) for n in "xyz")


def test_the_realistic_loop_at_its_ideal_limit_is_the_fig_3_run(fig3):
    """tau_m = 0, exact sensors at every sample, smoothness 2: allocation in the controller, motors and sensors
    between the blocks change nothing (the plant mixes rotor speeds with the true b, d, l = the nominal ones)."""
    ideal = simulate(SSP / "Realistic.ssd", stop_time=30.0, parameters=IDEAL)
    assert len(ideal["time"]) == len(fig3["time"]) == 30001
    assert _position_gap(ideal, fig3) <= 1e-9
    assert np.max(np.abs(ideal["AttitudeController.u2"] - fig3["AttitudeController.u2"])) <= 1e-12
    assert np.all(ideal["Allocator.alpha"] == 1.0)


def test_the_motor_lag_is_a_limit_that_converges_linearly(fig3):
    gaps = [_position_gap(simulate(SSP / "Realistic.ssd", stop_time=10.0, parameters={**IDEAL, "Motors.tau_m": tau}),
                          {k: v[:10001] for k, v in fig3.items()}) for tau in (1e-3, 1e-4)]
    # a lag tau delays the flight by about tau: the position error is about |v| tau (1 m/s peak)
    assert 1e-4 < gaps[0] < 2e-3 and 7.0 < gaps[0] / gaps[1] < 13.0


#: sha256 of every recorded column of ssp/SystemStructure.ssd (30 s), ssp/PidAttitude.ssd (5 s) and ssp/Wind.ssd
#: (5 s), computed on main at d8cc23e, before Part II (same machine image as CI: the numbers depend on libm)
MAIN_FINGERPRINTS = {
    ("SystemStructure.ssd", 30.0): "4ba87ddf36b408fe4641740648202091902bc68a3150283ffb8481c63eb89e08",
    ("PidAttitude.ssd", 5.0): "4b67e55a6d8b95d1b1dc59ec3ed94c94bf89ca8cfc28a1dc0c7835ab318fbbf5",
    ("Wind.ssd", 5.0): "bcc327427a21b09d2498b5a1de09160d119bed9b0ac48174cf0b1d63e7c588b5",
}


def _fingerprint(data: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for column in sorted(data):
        h.update(column.encode() + b"\0" + np.ascontiguousarray(data[column], dtype="<f8").tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("case", list(MAIN_FINGERPRINTS), ids=lambda c: c[0])
def test_the_part_i_systems_give_bit_identical_results(built, fig3, case):
    """Every new parameter defaults to Part I (input_mode 0, no CG offset, no ISM start, smoothness 2, drifts
    not cancelled by the PID, the PD guards inactive on the helix): not one bit of any column changes."""
    name, stop = case
    data = fig3 if name == "SystemStructure.ssd" else simulate(SSP / name, stop_time=stop)
    assert _fingerprint(data) == MAIN_FINGERPRINTS[case]


# ---- the bandwidth-matched PID ---------------------------------------------------------------------------
def test_matched_pid_flies_the_ismc_trajectory_while_s_stays_in_the_layer(fig3):
    assert max(np.max(np.abs(fig3[f"AttitudeController.s_{a}"])) for a in ("phi", "theta", "psi")) < 0.01
    pid = simulate(SSP / "PidMatched.ssd", stop_time=30.0)
    assert _position_gap(pid, fig3) <= 1e-12
    for u in ("u2", "u3", "u4"):
        assert np.max(np.abs(pid[f"AttitudeController.{u}"] - fig3[f"AttitudeController.{u}"])) <= 1e-12


def test_matched_pid_and_ismc_part_once_s_leaves_the_layer(built):
    """The control case: a 0.05 rad roll at the start puts |s| = k1 e = 0.25 >> w, where sat saturates."""
    start = {"Plant.phi0": 0.05}
    ismc = simulate(SSP / "SystemStructure.ssd", stop_time=2.0, parameters=start)
    pid = simulate(SSP / "PidMatched.ssd", stop_time=2.0, parameters=start)
    assert np.max(np.abs(ismc["AttitudeController.s_phi"])) > 10 * 0.01
    assert np.max(np.abs(pid["Plant.phi"] - ismc["Plant.phi"])) > 1e-3


# ---- the realistic systems --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def realistic(built):
    return simulate(SSP / "Realistic.ssd", stop_time=5.0)


def _rmse_mm(d) -> float:
    err = np.sqrt(sum((d[f"Plant.{a}"] - d[f"Reference.{a}_d"]) ** 2 for a in "xyz"))
    return 1e3 * float(np.sqrt(np.mean(err**2)))


def test_realistic_loop_has_its_components_and_measures_through_its_sensors(realistic):
    from orchestrator.ssp.reader import read_system

    system = read_system(SSP / "Realistic.ssd")
    assert list(system.components) == ["Reference", "PositionController", "AttitudeController", "Allocator", "Motors",
                                       "Plant", "Sensors"]
    assert 1.0 < _rmse_mm(realistic) < 50.0  # the noise and the lag cost centimetres at most
    # attitude at 1 kHz, no delay: measured - true is the noise, sigma 2 mrad
    assert np.std(realistic["Sensors.phi"] - realistic["Plant.phi"]) == pytest.approx(0.002, rel=0.1)
    # position at 100 Hz, 10 ms late: at each sample the measurement is the position 10 ms before, plus noise
    k = np.arange(1000, 5000, 10)
    assert np.std(realistic["Sensors.x"][k] - realistic["Plant.x"][k - 10]) == pytest.approx(0.002, rel=0.15)
    # the plant holds the motors' RMS speed; the motors low-pass the noisy command (tau_m = 20 ms against the
    # 1 ms samples): the speed varies ~20 times less from sample to sample than the command
    assert np.array_equal(realistic["Plant.Omega1"][1:], realistic["Motors.Omega1"][:-1])
    command_tv = np.sum(np.abs(np.diff(realistic["Allocator.Omega1_cmd"])))
    assert np.sum(np.abs(np.diff(realistic["Motors.Omega1"]))) < command_tv / 10
    assert np.all(realistic["Allocator.alpha"] == 1.0)


@pytest.mark.parametrize("variant", ["RealisticMotors", "RealisticSensors", "RealisticEstimator", "RealisticWind",
                                     "RealisticMismatch", "RealisticCgOffset", "RealisticSta", "RealisticPidMatched",
                                     "RealisticWindSta", "RealisticWindPidMatched"])
def test_every_variant_flies_and_shows_its_effect(built, realistic, variant):
    d = simulate(SSP / f"{variant}.ssd", stop_time=5.0)
    assert np.all(np.isfinite(d["Plant.x"])) and len(d["time"]) == 5001
    late = slice(3000, None)
    if variant == "RealisticMotors":
        assert "Sensors.phi" not in d and _rmse_mm(d) < 10.0
    elif variant == "RealisticSensors":
        assert "Motors.Omega1" not in d and np.std(d["Sensors.phi"] - d["Plant.phi"]) == pytest.approx(0.002, rel=0.1)
    elif variant == "RealisticEstimator":  # the filter beats the raw measurement it is given
        raw = np.std(d["Sensors.phi"][late] - d["Plant.phi"][late])
        assert np.std(d["Estimator.phi"][late] - d["Plant.phi"][late]) < raw / 3
    elif variant.startswith("RealisticWind"):  # with the ISMC, the super-twisting or the matched PID
        assert np.mean(d["Wind.Fx"]) == pytest.approx(0.5, abs=0.25) and _rmse_mm(d) > 2 * _rmse_mm(realistic)
    elif variant == "RealisticMismatch":  # the rotors give b / b_hat of the thrust the allocator counted on
        ratio = d["Plant.u1_realised"][late] / d["Allocator.u1_allocated"][late]
        assert np.mean(ratio) == pytest.approx(1 / 1.05, rel=5e-3)
    elif variant == "RealisticCgOffset":  # the roll torque cancels the thrust's moment -cg_y u1
        torque = np.mean(d["Plant.u2_realised"][late])
        assert torque == pytest.approx(0.003 * np.mean(d["Plant.u1_realised"][late]), rel=0.05)
    else:  # the other attitude controllers track as well as the ISMC
        assert _rmse_mm(d) < 2 * _rmse_mm(realistic)


def test_libcosim_runs_the_realistic_loop_as_our_jacobi_master(built, tmp_path):
    done = run_cli("run", str(SSP / "Realistic.ssd"), "--engine", "libcosim", "--stop-time", "2", "--out",
                   str(tmp_path / "libcosim"), "--no-plots", "--quiet")
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    theirs = read_results(tmp_path / "libcosim" / "results.csv")
    ours = simulate(SSP / "Realistic.ssd", stop_time=2.0, algorithm="jacobi")
    assert len(theirs["time"]) == len(ours["time"]) == 2001
    for name in ("Plant.x", "Plant.z", "Plant.phi", "Sensors.phi", "Motors.Omega1", "AttitudeController.u2"):
        assert np.max(np.abs(theirs[name] - ours[name])) <= 1e-9, name


def test_the_realistic_cosimulation_equals_the_fmi_free_loop_over_the_same_functions(realistic):
    """ssp/Realistic.ssd against fmus/core/realistic_loop.py: the same noise, lag and allocation, no master error."""
    from fmus.core.realistic_loop import RealisticConfig, run

    direct = list(run(RealisticConfig(), 5.0))
    assert len(direct) == len(realistic["time"]) == 5001
    states = np.array([s.state[:9] for s in direct])
    for i, name in enumerate(("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi")):
        assert np.max(np.abs(realistic[f"Plant.{name}"] - states[:, i])) <= 1e-12, name
    for column, values in (("Sensors.phi", [s.measured[6] for s in direct]),
                           ("Sensors.psi_dot", [s.measured[14] for s in direct]),
                           ("AttitudeController.u2", [s.inner.u2 for s in direct]),
                           ("Allocator.Omega3_cmd", [s.allocation.Omega3 for s in direct]),
                           ("Motors.Omega1", [s.rotor_speeds[0] for s in direct])):
        assert np.max(np.abs(realistic[column] - np.array(values))) <= 1e-9, column
