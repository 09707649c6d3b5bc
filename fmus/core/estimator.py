"""Attitude estimation of model §15: per axis a complementary filter of the gyro and the attitude measurement.

    a_hat[k+1] = alpha (a_hat[k] + Tc w[k]) + (1 - alpha) a_meas[k+1],   alpha = tau_c / (tau_c + Tc)

The gyro (integrated over the sample, forward Euler) is trusted above 1/tau_c, the attitude measurement below:
the transfer from the measurement is the low-pass (1 - alpha)/(1 - alpha z^-1) (time constant ~tau_c), from
the integrated rate its complement, so a constant rate is tracked without error and a gyro bias b leaves a
steady error of alpha Tc b / (1 - alpha) = tau_c b. The filter starts at the first measurement. The rates
pass through. The innovation a_meas - prediction is wrapped to (-pi, pi] (a yaw measurement may jump by 2 pi).
"""

from __future__ import annotations

from typing import NamedTuple

from .ismc import wrap_angle


def blend(tau_c: float, Tc: float) -> float:
    """alpha = tau_c / (tau_c + Tc); raises ValueError for tau_c < 0 or Tc <= 0."""
    if not tau_c >= 0.0:
        raise ValueError(f"tau_c must be >= 0 s (got {tau_c!r})")
    if not Tc > 0.0:
        raise ValueError(f"the sample period Tc must be > 0 s (got {Tc!r})")
    return tau_c / (tau_c + Tc)


class EstimatorState(NamedTuple):
    prediction: tuple[float, float, float] = (0.0, 0.0, 0.0)  # a_hat[k] + Tc w[k] per axis, rad
    started: bool = False


def estimator_step(x: EstimatorState, attitude: tuple[float, float, float], rates: tuple[float, float, float],
                   alpha: float, Tc: float) -> tuple[tuple[float, float, float], EstimatorState]:
    """(attitude estimate at this sample [rad], state for the next sample) from the measured attitude [rad] and
    Euler-angle rates [rad/s] of this sample."""
    if x.started:
        gain = 1.0 - alpha
        estimate = tuple(pred + gain * wrap_angle(meas - pred) for pred, meas in zip(x.prediction, attitude))
    else:
        estimate = tuple(attitude)
    prediction = tuple(a + Tc * w for a, w in zip(estimate, rates))
    return estimate, EstimatorState(prediction, True)
