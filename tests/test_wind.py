"""The wind/disturbance block: the Dryden gust's statistics, the profiles, reproducibility, and the FMU alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmus.core import wind
from fmus.core.wind import CHANNELS, ChannelSpec, Gust, WindParameters, disturbance, gust_samples, wind_gusts

from .helpers import fmu_alone


def test_gust_has_the_variance_and_the_correlation_of_the_first_order_dryden_filter():
    sigma, tau, Ts = 0.3, 0.05, 0.01
    x = np.array(gust_samples(7, "Fx", 200_000, sigma, tau, Ts))
    a = math.exp(-Ts / tau)
    # ~20 000 independent samples (correlation time tau/Ts = 5 samples): ~1 % standard error on each estimate
    assert np.std(x) == pytest.approx(sigma, rel=0.03)
    assert abs(np.mean(x)) < 0.03 * sigma
    xc = x - x.mean()
    for lag in (1, 5, 10):
        rho = np.dot(xc[:-lag], xc[lag:]) / np.dot(xc, xc)
        assert rho == pytest.approx(a**lag, abs=0.02), lag  # exp(-lag Ts/tau): the Dryden form's autocorrelation


def test_gust_is_reproducible_per_seed_and_channel_and_interpolates_between_samples():
    a = gust_samples(3, "Fx", 50, 1.0, 1.0, 0.05)
    assert a == gust_samples(3, "Fx", 50, 1.0, 1.0, 0.05)
    assert a != gust_samples(4, "Fx", 50, 1.0, 1.0, 0.05)
    assert a != gust_samples(3, "Fy", 50, 1.0, 1.0, 0.05)  # independent streams per channel
    g = Gust(3, "Fx", 1.0, 1.0, 0.05)
    assert [g.at(k * 0.05) for k in range(50)] == pytest.approx(a, abs=1e-12)
    assert g.at(0.125) == pytest.approx(0.5 * (a[2] + a[3]), abs=1e-12)  # linear between samples
    assert g.at(0.0) == a[0]  # going back in time restarts the stream: the same values


def test_gust_and_its_saved_state_are_those_of_the_standard_librarys_normalvariate(monkeypatch):
    """fmus/core/normal.py's draws change neither the gust nor its generator's state (FMU state)."""
    ours = Gust(3, "Fx", 0.3, 0.05, 0.01)
    values = [ours.at(k * 2.5e-3) for k in range(40_000)]
    samples = gust_samples(7, "Fy", 50_000, 0.3, 0.05, 0.01)
    monkeypatch.setattr(wind, "standard_normal", lambda rng: rng.normalvariate(0.0, 1.0))
    stdlib = Gust(3, "Fx", 0.3, 0.05, 0.01)
    assert np.array(values).tobytes() == np.array([stdlib.at(k * 2.5e-3) for k in range(40_000)]).tobytes()
    assert ours.state() == stdlib.state() and ours.state()["k"] == 9999
    assert np.array(samples).tobytes() == np.array(gust_samples(7, "Fy", 50_000, 0.3, 0.05, 0.01)).tobytes()


def test_profiles_constant_step_and_sinusoid():
    assert wind.profile_value(wind.CONSTANT, 3.0, 0.5, 1.0, 2.0, 0.0) == 0.5
    assert wind.profile_value(wind.STEP, 0.99, 0.5, 1.0, 2.0, 0.0) == 0.0
    assert wind.profile_value(wind.STEP, 1.0, 0.5, 1.0, 2.0, 0.0) == 0.5
    assert wind.profile_value(wind.SINUSOID, 0.125, 0.5, 0.0, 2.0, 0.0) == pytest.approx(0.5)  # quarter period
    with pytest.raises(ValueError, match="profile"):
        wind.profile_value(5, 0.0, 1.0, 0.0, 1.0, 0.0)
    p = WindParameters(wind.STEP, 2.0, 0.5, 0.0, tuple(ChannelSpec(float(i), 0.0) for i in range(6)), 1.0, 0.05, 1)
    assert disturbance(1.0, p, wind_gusts(p)) == (0.0,) * 6
    assert disturbance(2.0, p, wind_gusts(p)) == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)


def test_the_fmu_alone_gives_its_profile_plus_the_seeded_gust(fmu_paths):
    fmu = fmu_paths["WindDisturbance"]
    start = {"profile": 2, "frequency": 1.0, "Fx_level": 0.5, "Fx_gust": 0.2, "Fy_gust": 0.0, "tau_y_gust": 1e-3,
             "seed": 11}
    r = simulate_fmu(fmu, start_values=start, stop_time=2.0, step_size=1e-2, output_interval=1e-2)
    t = r["time"]
    gust_x = gust_samples(11, "Fx", len(t), 0.2, 1.0, 0.05)  # defaults: tau = 1 s, Ts = 0.05 s
    on_samples = np.isclose(np.remainder(t + 1e-9, 0.05), 0.0, atol=1e-6)
    expected = 0.5 * np.sin(2 * np.pi * t) + np.interp(t, 0.05 * np.arange(len(t)), gust_x)
    assert np.max(np.abs(r["Fx"] - expected)) < 1e-12
    assert np.max(np.abs(r["Fx"][on_samples] - (0.5 * np.sin(2 * np.pi * t[on_samples])
                                                 + np.array(gust_x)[np.round(t[on_samples] / 0.05).astype(int)]))) < 1e-12
    assert np.all(r["Fy"] == 0.0) and np.all(r["tau_x"] == 0.0)
    assert 0 < np.max(np.abs(r["tau_y"])) < 5e-3
    # the same seed and sample period give the same wind at a ten times finer communication step
    fine = simulate_fmu(fmu, start_values=start, stop_time=2.0, step_size=1e-3, output_interval=1e-3)
    assert np.max(np.abs(fine["Fx"][::10] - r["Fx"])) < 1e-12
    other = simulate_fmu(fmu, start_values=dict(start, seed=12), stop_time=2.0, step_size=1e-2, output_interval=1e-2)
    assert np.max(np.abs(other["Fx"] - r["Fx"])) > 1e-2


def test_the_fmu_refuses_a_bad_gust_time_constant_without_a_fatal_error(fmu_paths, tmp_path):
    """Invalid parameters are an error logged at initialization and a refused first doStep (fmi2Discard):
    never fmi2Fatal, after which pythonfmu leaves the host's interpreter corrupted."""
    from orchestrator.engine.fmu import FmuModel

    model = FmuModel.load(fmu_paths["WindDisturbance"], tmp_path / "wind")
    for _attempt in range(3):  # the same process goes on instantiating, failing and freeing
        with fmu_alone(model, "wind", {"gust_time_constant": 0.0}) as inst:
            assert inst.do_step_fn(inst.c, 0.0, 1e-2, 1) == 2  # discard
            assert "invalid parameters: the gust time constant must be > 0 s (got 0.0)" in inst.last_messages()
            assert inst.worst_status < 4 and not model.fatal


def test_channels_are_the_plants_disturbance_inputs():
    from fmus.blocks import block_class

    plant_inputs = [v.name for v in block_class("QuadrotorPlant").VARIABLES if v.causality == "input"]
    assert [c for c in plant_inputs if c in CHANNELS] == list(CHANNELS)
    outputs = [v for v in block_class("WindDisturbance").VARIABLES if v.causality == "output"]
    assert [v.name for v in outputs] == list(CHANNELS) and all(not v.depends_on for v in outputs)
