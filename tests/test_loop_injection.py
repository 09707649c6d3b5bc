"""The LoopInjection block and the black-box margins measured through the co-simulation (model §18).

The block is checked alone (what it adds, where, from when, FMI 2.0 and 3.0 alike); then the loop gain of our
ISMC measured by co-simulated injection in ssp/RealisticInjection.ssd is held to the FMI-free injection of
`orchestrator/studies/injection.py` (the same loop of the same laws: they agree to 1e-6; measured 3e-9), and the
margins found from co-simulated injections alone to the linear analysis (crossovers within 0.1 % and 0.2 %, the
phase margin within 0.05 deg, the gain margin within 0.05 dB; measured 0.0002 %, 0.04 %, 0.002 deg, 0.006 dB:
the linearisation of the rotors about hover is what the linear model approximates)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmus.core.loop_injection import injected, injection_parameters
from orchestrator.engine.system import load_system
from orchestrator.studies.analysis import loop_setting
from orchestrator.studies.injection import default_amplitude, measure_loop_gain
from orchestrator.studies.linear import axis_loop, loop_margins
from orchestrator.studies.margins import cosim_loop_gain, cosim_margins

from .conftest import REPO

SYSTEM = REPO / "ssp" / "RealisticInjection.ssd"


def test_the_law_adds_the_sinusoid_to_one_axis_from_its_start():
    p = injection_parameters(axis=2, amplitude_Nm=0.01, omega_rad_s=20.0, start_s=0.5)
    assert injected(0.1, 0.2, 0.3, 0.4, p) == (0.1, 0.2, 0.3, 0.0)  # before the start
    u2, u3, u4, d = injected(0.1, 0.2, 0.3, 0.6, p)
    assert (u2, u4) == (0.1, 0.3) and d == 0.01 * math.sin(12.0) and u3 == 0.2 + d
    assert injected(0.1, 0.2, 0.3, 0.6, injection_parameters(0, 1.0)) == (0.1, 0.2, 0.3, 0.0)  # pass-through
    with pytest.raises(ValueError, match="axis must be one of"):
        injection_parameters(axis=4)


@pytest.mark.parametrize("folder", ["fmus", "fmus3"])
def test_the_fmu_alone_injects_its_sinusoid_sampled_and_held(built, folder):
    r = simulate_fmu(str(built / folder / "LoopInjection.fmu"), stop_time=0.1, output_interval=1e-3,
                     start_values={"axis": 1, "amplitude": 0.02, "omega": 30.0, "Tc": 2e-3, "u2_c": 0.5})
    t = r["time"]
    held = np.floor(t / 2e-3 + 1e-9) * 2e-3  # the sample instant each row belongs to
    assert np.allclose(r["u2"], 0.5 + 0.02 * np.sin(30.0 * held), atol=1e-15, rtol=0)
    assert np.allclose(r["d"], r["u2"] - 0.5, atol=1e-15, rtol=0) and np.all(r["u3"] == 0.0)


@pytest.fixture(scope="module")
def ismc_loop(built):
    with load_system(SYSTEM) as system:
        setting = loop_setting(system)
    return axis_loop("roll", setting.switching, setting.width, setting.period_s, setting.tau_m,
                     parameters=setting.nominal, plant=setting.plant, gains=setting.gains["roll"],
                     delay_samples=setting.delay_samples)


def test_the_cosimulated_loop_gain_is_the_fmi_free_ones(ismc_loop):
    omega = 60.0
    d = default_amplitude(ismc_loop, omega)
    free = measure_loop_gain(ismc_loop, omega, d)
    with load_system(SYSTEM) as system:
        cosim = cosim_loop_gain(system, omega, d, settle_s=free.settle_s)
    assert free.inside_layer
    assert abs(cosim.measured / free.measured - 1.0) < 1e-6, (cosim.measured, free.measured)


def test_the_cosimulated_margins_of_our_ismc_are_the_linear_analysis(ismc_loop):
    predicted = loop_margins(ismc_loop)  # w = 0.01, tau_m = 20 ms: 66.3 rad/s, 31.0 deg; 299 rad/s, 24.4 dB
    found = cosim_margins(SYSTEM, lambda w: default_amplitude(ismc_loop, w))
    assert found.crossover_rad_s == pytest.approx(predicted.crossover_rad_s, rel=1e-3)
    assert found.phase_margin_deg == pytest.approx(predicted.phase_margin_deg, abs=0.05)
    assert found.phase_crossover_rad_s == pytest.approx(predicted.gain_margin_rad_s, rel=2e-3)
    assert found.gain_margin_db == pytest.approx(predicted.gain_margin_db, abs=0.05)
