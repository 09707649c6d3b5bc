"""Tracking and chattering metrics of a closed-loop run (model §12), from the recorded results.

Signals are found by variable name among the recorded `Component.variable` columns (e.g. the one
column ending in '.phi'), so a swapped block with the same interface names is measured the same way.
`loop_metrics` is what `quadcosim run` prints and writes to metrics.json; `metrics_row` adds the norms
over the axes and the steady-state errors that the studies (sweeps, compare) tabulate.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from .command import COMMAND_VARIABLES, OuterLoop, noise_free_command

ATTITUDE = ("phi", "theta", "psi")
TORQUES = ("u2", "u3", "u4")


def column(results: Mapping[str, np.ndarray], variable: str, prefer: tuple[str, ...] = ()) -> np.ndarray | None:
    """The recorded column of output `variable` (a component in `prefer` wins when several have it)."""
    matches = [name for name in results if name.endswith("." + variable)]
    if not matches:
        return None
    for comp in prefer:
        if f"{comp}.{variable}" in matches:
            return results[f"{comp}.{variable}"]
    return results[sorted(matches)[0]]


def realised(results: Mapping[str, np.ndarray], name: str) -> np.ndarray | None:
    """Input `name` (u1..u4) as the rotors realised it, else as commanded when no realised value is recorded."""
    u = column(results, f"{name}_realised", ("Plant",))
    return u if u is not None else column(results, name)


def wrap(angle: np.ndarray) -> np.ndarray:
    return np.remainder(angle + np.pi, 2 * np.pi) - np.pi


# ---- chattering (model §12) -------------------------------------------------------------------------
@dataclass(frozen=True)
class Chattering:
    tv_rate: float  # N m / s: sum |du| / T
    power_above_10hz: float  # share of the detrended signal's power above 10 Hz
    power_above_quarter_fs: float  # share above fs/4
    rms_above_10hz: float  # N m, RMS of the part above 10 Hz
    sign_changes_per_s: float  # of du, counting steps with |du| > 1e-10


def total_variation_rate(u: np.ndarray, duration: float) -> float:
    return float(np.sum(np.abs(np.diff(u))) / duration) if duration > 0 else 0.0


#: a detrended signal below this fraction of the signal's peak is taken as zero (rounding of the fit)
_ROUNDING = 1e-12


def power_spectrum(u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], one-sided power per rfft bin) of u sampled every dt [s] minus its least-squares
    line, scaled so that the powers sum to the detrended signal's mean square."""
    n = len(u)
    t = np.arange(n)
    A = np.vstack([t, np.ones(n)]).T
    coef, *_ = np.linalg.lstsq(A, u, rcond=None)
    x = u - A @ coef
    if n == 0 or np.max(np.abs(x)) <= _ROUNDING * np.max(np.abs(u)):
        # a line (or a constant): what is left is rounding noise, whose shares would be arbitrary
        return np.fft.rfftfreq(n, dt), np.zeros(n // 2 + 1)
    X = np.fft.rfft(x)
    p = np.abs(X) ** 2 / n**2
    p[1:] *= 2.0
    if n % 2 == 0:
        p[-1] /= 2.0  # the Nyquist bin is not mirrored
    return np.fft.rfftfreq(n, dt), p


def power_share_above(u: np.ndarray, dt: float, f0: float) -> float:
    f, p = power_spectrum(u, dt)
    total = p.sum()
    return float(p[f > f0].sum() / total) if total > 0 else 0.0


def rms_above(u: np.ndarray, dt: float, f0: float) -> float:
    f, p = power_spectrum(u, dt)
    return float(math.sqrt(p[f > f0].sum()))


def sign_changes_per_second(u: np.ndarray, duration: float, threshold: float = 1e-10) -> float:
    du = np.diff(u)
    du = du[np.abs(du) > threshold]
    if len(du) < 2 or duration <= 0:
        return 0.0
    return float(np.count_nonzero(np.signbit(du[1:]) != np.signbit(du[:-1])) / duration)


def chattering(u: np.ndarray, dt: float) -> Chattering:
    duration = dt * (len(u) - 1)
    return Chattering(
        tv_rate=total_variation_rate(u, duration),
        power_above_10hz=power_share_above(u, dt, 10.0),
        power_above_quarter_fs=power_share_above(u, dt, 0.25 / dt),
        rms_above_10hz=rms_above(u, dt, 10.0),
        sign_changes_per_s=sign_changes_per_second(u, duration),
    )


# ---- chattering in physical units (model §19) --------------------------------------------------------
RIPPLE_CUTOFF_HZ = 10.0
#: alpha below 1 - this counts as saturated (alpha = 1 exactly when the allocator does not scale)
SATURATION_TOLERANCE = 1e-9


def ripple_amplitude(x: np.ndarray, dt: float, cutoff_hz: float = RIPPLE_CUTOFF_HZ) -> float:
    """Amplitude of the sinusoid that has the RMS of x above `cutoff_hz`: sqrt(2) x RMS (a sine of amplitude
    A above the cutoff gives A) [unit of x]."""
    return math.sqrt(2.0) * rms_above(np.asarray(x, dtype=float), dt, cutoff_hz)


def dominant_frequency(x: np.ndarray, dt: float, above_hz: float = 0.0) -> float:
    """Frequency [Hz] of the largest bin of the detrended power spectrum above `above_hz` (resolution
    1 / (len(x) dt)); nan when there is no power there."""
    f, p = power_spectrum(np.asarray(x, dtype=float), dt)
    keep = f > above_hz
    if not np.any(keep) or not np.any(p[keep] > 0.0):
        return math.nan
    return float(f[keep][np.argmax(p[keep])])


def saturation_share(alpha: np.ndarray, tolerance: float = SATURATION_TOLERANCE) -> float:
    """Share of samples in which the allocator scales the torques (alpha < 1 - tolerance)."""
    a = np.asarray(alpha, dtype=float)
    return float(np.count_nonzero(a < 1.0 - tolerance) / len(a)) if len(a) else math.nan


@dataclass(frozen=True)
class PhysicalChattering:
    """model §19's chattering measures; the rotor figures are those of the worst rotor (nan when absent)."""

    torque_ripple_rms_Nm: float  # RMS of the torque above the cutoff
    rotor_ripple_amplitude_rad_s: float  # the largest rotor's ripple_amplitude
    rotor_ripple_frequency_hz: float  # dominant frequency above the cutoff of that rotor's speed
    rotor_tv_rate_rad_s2: float  # the largest sum |dOmega| / T
    saturation_share: float  # share of samples with alpha < 1


def physical_chattering(dt: float, torque: np.ndarray | None = None,
                        rotor_speeds: Sequence[np.ndarray] = (), alpha: np.ndarray | None = None,
                        cutoff_hz: float = RIPPLE_CUTOFF_HZ) -> PhysicalChattering:
    """The measures of one run from its signals, sampled every dt [s] (one sample per control step).

    Args:
        dt: sample period [s].
        torque: a realised torque [N m] (e.g. u2).
        rotor_speeds: Omega1..Omega4 [rad/s] after the motor model.
        alpha: the allocator's torque scaling (1 = unsaturated).
        cutoff_hz: the ripple is what lies above this frequency (10 Hz, model §12).
    """
    nan = math.nan
    torque_rms = rms_above(np.asarray(torque, dtype=float), dt, cutoff_hz) if torque is not None else nan
    amp = freq = tv = nan
    if len(rotor_speeds):
        amps = [ripple_amplitude(w, dt, cutoff_hz) for w in rotor_speeds]
        worst = int(np.argmax(amps))
        amp = amps[worst]
        freq = dominant_frequency(rotor_speeds[worst], dt, cutoff_hz) if amp > 0.0 else nan
        tv = max(total_variation_rate(np.asarray(w, dtype=float), dt * (len(w) - 1)) for w in rotor_speeds)
    share = saturation_share(alpha) if alpha is not None else nan
    return PhysicalChattering(torque_rms, amp, freq, tv, share)


def physical_chattering_of(results: Mapping[str, np.ndarray], torque: str = "u2",
                           cutoff_hz: float = RIPPLE_CUTOFF_HZ) -> PhysicalChattering:
    """physical_chattering of recorded results ({'time': ..., 'Component.variable': ...}): the realised
    `torque`, the rotor speeds `Omega1`..`Omega4` (of a `Motors` component when there is one, else of the
    plant) and the allocator's `alpha`, each where recorded."""
    t = np.asarray(results["time"], dtype=float)
    if len(t) < 3:
        raise ValueError(f"too few samples for spectra ({len(t)} rows)")
    dt = float(np.median(np.diff(t)))
    speeds = [column(results, f"Omega{i}", ("Motors", "Plant")) for i in range(1, 5)]
    return physical_chattering(dt, realised(results, torque), [w for w in speeds if w is not None],
                               column(results, "alpha", ("Allocator",)), cutoff_hz)


# ---- tracking --------------------------------------------------------------------------------------
@dataclass
class LoopMetrics:
    duration_s: float
    rmse_x_m: float
    rmse_y_m: float
    rmse_z_m: float
    max_position_error_m: float
    rmse_phi_rad: float
    rmse_theta_rad: float
    rmse_psi_rad: float
    max_attitude_error_rad: float
    chattering: dict[str, Chattering]

    def as_row(self) -> dict[str, float]:
        row = {k: v for k, v in asdict(self).items() if k != "chattering"}
        for name, c in self.chattering.items():
            for field_name, value in asdict(c).items():
                row[f"{name}_{field_name}"] = value
        return row


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e))) if len(e) else float("nan")


def loop_metrics(results: Mapping[str, np.ndarray]) -> LoopMetrics:
    """Position and attitude errors and the chattering of the realised torques."""
    t = results["time"]
    nan = float("nan")
    pos = [column(results, a, ("Plant",)) for a in ("x", "y", "z")]
    ref = [column(results, a + "_d", ("Reference",)) for a in ("x", "y", "z")]
    found = [v for v in pos + ref if v is not None]
    if len(found) == 6:  # every position and reference
        errors = [p - r for p, r in zip(found[:3], found[3:])]
        rmse_xyz = [_rmse(e) for e in errors]
        max_pos = float(np.max(np.sqrt(sum(e * e for e in errors)))) if len(t) else nan
    else:
        rmse_xyz, max_pos = [nan] * 3, nan
    att = []
    for a in ATTITUDE:
        actual = column(results, a, ("Plant",))
        desired = column(results, a + "_d", ("PositionController", "Reference"))
        att.append(wrap(actual - desired) if actual is not None and desired is not None else None)
    rmse_att = [_rmse(e) if e is not None else nan for e in att]
    present = [np.abs(e) for e in att if e is not None]
    max_att = float(np.max(np.max(present, axis=0))) if present and len(t) else nan
    chat = {}
    if len(t) > 2:
        dt = float(np.median(np.diff(t)))
        for name in TORQUES:
            u = realised(results, name)
            if u is not None:
                chat[name] = chattering(u, dt)
    (rmse_x, rmse_y, rmse_z), (rmse_phi, rmse_theta, rmse_psi) = rmse_xyz, rmse_att
    return LoopMetrics(float(t[-1] - t[0]) if len(t) else 0.0, rmse_x, rmse_y, rmse_z, max_pos, rmse_phi, rmse_theta,
                       rmse_psi, max_att, chat)


def summary_text(m: LoopMetrics) -> str:
    lines = [
        f"position RMSE  x {1e3 * m.rmse_x_m:8.3f} mm   y {1e3 * m.rmse_y_m:8.3f} mm   z {1e3 * m.rmse_z_m:8.3f} mm"
        f"   max |e_p| {1e3 * m.max_position_error_m:8.3f} mm",
        f"attitude RMSE  phi {math.degrees(m.rmse_phi_rad):7.4f} deg  theta {math.degrees(m.rmse_theta_rad):7.4f} deg"
        f"  psi {math.degrees(m.rmse_psi_rad):7.4f} deg   max |e_att| {math.degrees(m.max_attitude_error_rad):7.4f} deg",
    ]
    for name, c in m.chattering.items():
        lines.append(f"chattering {name}  TV rate {c.tv_rate:10.4g} N m/s   power > 10 Hz {100 * c.power_above_10hz:6.2f} %"
                     f"   RMS > 10 Hz {c.rms_above_10hz:9.3g} N m   {c.sign_changes_per_s:7.1f} du sign changes/s")
    return "\n".join(lines)


# ---- what the studies tabulate ---------------------------------------------------------------------
#: metrics the studies add to LoopMetrics: norms over the three axes, the error once transients are over,
#: and the peak of the roll sliding variable
STUDY_METRICS: dict[str, str] = {
    "rmse_position_m": "RMS over the run of the position error vector, sqrt(rmse_x^2 + rmse_y^2 + rmse_z^2)",
    "rmse_attitude_rad": "RMS over the run of the attitude error vector (phi, theta, psi)",
    "rmse_position_last_quarter_m": "RMS of the position error vector over the last quarter of the run (steady state)",
    "rmse_z_last_quarter_m": "RMS of the height error over the last quarter of the run (steady state)",
    "max_abs_s_phi": "peak of |s_phi|, the roll sliding variable [rad/s] (NaN without a sliding variable)",
    "s_phi_ripple_amplitude_rad_s": "sqrt(2) x RMS above 10 Hz of s_phi over the last quarter of the run: the amplitude "
                                    "of a limit cycle or oscillation of the roll sliding variable [rad/s]",
    "s_phi_ripple_frequency_hz": "dominant frequency above 10 Hz of s_phi over the last quarter of the run [Hz]",
    "u2_command_tv_rate": "TV rate of the roll torque the attitude controller commands, before allocation and "
                          "motors [N m/s]",
    "rotor_ripple_amplitude_rad_s": "model §19: sqrt(2) x RMS above 10 Hz of the rotor speed, the largest of the four "
                                    "(after the motor model) [rad/s]",
    "rotor_ripple_frequency_hz": "model §19: dominant frequency above 10 Hz of that rotor's speed [Hz]",
    "rotor_tv_rate_rad_s2": "model §19: the largest total-variation rate of a rotor speed [rad/s^2]",
    "saturation_share": "model §19: share of samples in which the allocator scales the torques (alpha < 1)",
    "rmse_attitude_clean_rad": "RMS of the attitude error vector against the noise-free command: the position loop's "
                               "law re-run after the flight on the true states as its sensors sample and delay them "
                               "(orchestrator.studies.command); rmse_attitude_rad is against the commanded angle",
    "rmse_phi_clean_rad": "RMS of the roll error against the noise-free command",
    "rmse_theta_clean_rad": "RMS of the pitch error against the noise-free command",
    "s_phi_rms_rad_s": "RMS of s_phi over the last quarter of the run: its spread [rad/s]",
    "s_phi_peak_rad_s": "half the peak-to-peak of s_phi over the last quarter of the run [rad/s]",
    "s_phi_fundamental_rad_s": "amplitude of s_phi's strongest line above 10 Hz over the last quarter (the power "
                               "within 3 bins of the peak) [rad/s]: what a describing function predicts",
    "rms_attitude_difference_rad": "RMS over the run of e(t) - e_baseline(t), the attitude error vector against the "
                                   "noise-free command minus the baseline case's on the same seed (NaN without one)",
    "rms_phi_difference_rad": "the same for roll",
    "rms_theta_difference_rad": "the same for pitch",
    "rms_psi_difference_rad": "the same for yaw",
}

#: the metrics that need a baseline run (the case's sweep names one)
DIFFERENCE_METRICS = ("rms_attitude_difference_rad", "rms_phi_difference_rad", "rms_theta_difference_rad",
                      "rms_psi_difference_rad")

#: output variables the metrics read (recording only these keeps the workers fast)
METRIC_VARIABLES = frozenset({"x", "y", "z", "x_d", "y_d", "z_d", "phi", "theta", "psi", "phi_d", "theta_d",
                              "psi_d", "u2", "u3", "u4", "u2_realised", "u3_realised", "u4_realised", "s_phi",
                              "Omega1", "Omega2", "Omega3", "Omega4", "alpha", *COMMAND_VARIABLES})


#: the outputs each metric reads, by variable name (any component's, as `column` finds them): groups of
#: alternatives, every group needed ((("u2_realised", "u2"),) = either). A system without them cannot give the
#: metric: `missing_outputs` says which are missing, before anything runs.
_POSITION = (("x",), ("y",), ("z",), ("x_d",), ("y_d",), ("z_d",))
_ATTITUDE = (("phi",), ("theta",), ("psi",), ("phi_d",), ("theta_d",), ("psi_d",))
_ROTORS = tuple((f"Omega{i}",) for i in range(1, 5))


def _inputs_of_metrics() -> dict[str, tuple[tuple[str, ...], ...]]:
    needs: dict[str, tuple[tuple[str, ...], ...]] = {"duration_s": ()}
    for i, axis in enumerate(("x", "y", "z")):
        needs[f"rmse_{axis}_m"] = (_POSITION[i], _POSITION[i + 3])
    for i, axis in enumerate(ATTITUDE):
        needs[f"rmse_{axis}_rad"] = (_ATTITUDE[i], _ATTITUDE[i + 3])
    for name in ("max_position_error_m", "rmse_position_m", "rmse_position_last_quarter_m", "rmse_z_last_quarter_m"):
        needs[name] = _POSITION
    for name in ("max_attitude_error_rad", "rmse_attitude_rad"):
        needs[name] = _ATTITUDE
    for u in TORQUES:
        for f in dataclasses.fields(Chattering):
            needs[f"{u}_{f.name}"] = ((f"{u}_realised", u),)
    needs["u2_command_tv_rate"] = (("u2",),)
    for name in ("rotor_ripple_amplitude_rad_s", "rotor_ripple_frequency_hz", "rotor_tv_rate_rad_s2"):
        needs[name] = _ROTORS
    for name in ("max_abs_s_phi", "s_phi_ripple_amplitude_rad_s", "s_phi_ripple_frequency_hz"):
        needs[name] = (("s_phi",),)
    needs["saturation_share"] = (("alpha",),)
    for name in ("s_phi_rms_rad_s", "s_phi_peak_rad_s", "s_phi_fundamental_rad_s"):
        needs[name] = (("s_phi",),)
    replay = tuple((v,) for v in sorted(COMMAND_VARIABLES)) + _ATTITUDE[:3]  # the noise-free command's replay
    for name in ("rmse_attitude_clean_rad", "rmse_phi_clean_rad", "rmse_theta_clean_rad", *DIFFERENCE_METRICS):
        needs[name] = replay
    return needs


METRIC_INPUTS = _inputs_of_metrics()
#: metrics that are NaN by definition where the block they describe is absent (STUDY_METRICS says so): the
#: sliding variable of a controller that has none, the saturation of an allocator where there is none
OPTIONAL_METRICS = frozenset({"max_abs_s_phi", "s_phi_ripple_amplitude_rad_s", "s_phi_ripple_frequency_hz",
                              "s_phi_rms_rad_s", "s_phi_peak_rad_s", "s_phi_fundamental_rad_s", "saturation_share"})
#: what each variable is, for the message that names a missing one
VARIABLE_MEANING = {"u2": "the commanded roll torque [N m]", "u3": "the commanded pitch torque [N m]",
                    "u4": "the commanded yaw torque [N m]", "s_phi": "the roll sliding variable [rad/s]",
                    "alpha": "the allocator's torque scaling", "phi_d": "the desired roll angle [rad]",
                    "theta_d": "the desired pitch angle [rad]", "psi_d": "the desired yaw angle [rad]"}


def missing_outputs(metric: str, variables: Iterable[str]) -> list[str]:
    """The variables `metric` reads that are not among `variables` (output variable names, e.g. 'u2'), one per
    unmet group (its first alternative); [] when the metric can be computed.

    Raises:
        KeyError: for an unknown metric.
    """
    present = set(variables)
    return [group[0] for group in METRIC_INPUTS[metric] if not any(v in present for v in group)]


def check_metrics(metrics: Iterable[str], outputs: Iterable[str], where: str = "the system", *,
                  file: object | None = None) -> None:
    """Refuse metrics that the outputs ('Component.variable', after any mapping) cannot give, naming the first
    missing variable of each; the OPTIONAL_METRICS are NaN without their block and pass.

    Raises:
        InputError: listing each metric that cannot be computed and what it misses.
    """
    variables = {name.rpartition(".")[2] for name in outputs}
    problems = []
    for metric in metrics:
        if metric in OPTIONAL_METRICS:
            continue
        missing = missing_outputs(metric, variables)
        if missing:
            what = ", ".join(f"{v} ({VARIABLE_MEANING[v]})" if v in VARIABLE_MEANING else v for v in missing)
            problems.append(f"{metric} needs an output named {what}")
    if problems:
        raise InputError(f"{'; '.join(problems)}, which no component of {where} has: map the output that is it "
                         "(a [map] entry \"Component.output\" = \"variable\" in a sweep file; `quadcosim evaluate "
                         "--map`), or leave the metric out", file=file)


def interface_name(output: str, variable: str) -> str:
    """'Component.variable' of a mapped output: the output's component with the interface's variable name."""
    return f"{output.partition('.')[0]}.{variable}"


def with_interface_names(results: Mapping[str, np.ndarray], mapping: Mapping[str, str]) -> dict[str, np.ndarray]:
    """`results` ({column: array}) with each mapped output also under the interface's name: {'AttitudeController.Mx':
    'u2'} adds 'AttitudeController.u2' (the same array), so that the metrics find a block of other names."""
    out = dict(results)
    for output, variable in mapping.items():
        if output in results:
            out[interface_name(output, variable)] = results[output]
    return out


def metric_names() -> list[str]:
    """Every metric a study can collect: the columns of LoopMetrics.as_row() plus the STUDY_METRICS."""
    names = [f.name for f in dataclasses.fields(LoopMetrics) if f.name != "chattering"]
    names += [f"{u}_{f.name}" for u in TORQUES for f in dataclasses.fields(Chattering)]
    return names + list(STUDY_METRICS)


def norm3(a: float, b: float, c: float) -> float:
    """The RMS of an error vector from the RMS of its three components."""
    return math.sqrt(a * a + b * b + c * c)


def clean_attitude_errors(results: Mapping[str, np.ndarray], outer: OuterLoop | None) -> np.ndarray | None:
    """(3, rows): roll, pitch and yaw of the plant minus the noise-free command (yaw: the reference's psi_d,
    wrapped) [rad]; None without the outer loop or a column it needs."""
    if outer is None:
        return None
    command = noise_free_command(results, outer)
    actual = [column(results, a, ("Plant",)) for a in ATTITUDE]
    psi_d = column(results, "psi_d", ("Reference",))
    if command is None or any(a is None for a in actual) or psi_d is None:
        return None
    return np.vstack([actual[0] - command[0], actual[1] - command[1], wrap(actual[2] - psi_d)])


def difference_metrics(errors: np.ndarray | None, baseline: np.ndarray | None) -> dict[str, float]:
    """The DIFFERENCE_METRICS of a run's clean attitude errors against its baseline's (NaN when either is missing
    or their lengths differ)."""
    nan = float("nan")
    if errors is None or baseline is None or errors.shape != baseline.shape or not errors.shape[1]:
        return dict.fromkeys(DIFFERENCE_METRICS, nan)
    d = errors - baseline
    per_axis = [float(np.sqrt(np.mean(x * x))) for x in d]
    return dict(zip(DIFFERENCE_METRICS, [norm3(*per_axis), *per_axis]))


def _fundamental(x: np.ndarray, dt: float, above_hz: float, bins: int = 3) -> float:
    """Amplitude of the strongest line of x above `above_hz`: sqrt(2 x the power within `bins` of its bin)."""
    f, p = power_spectrum(np.asarray(x, dtype=float), dt)
    keep = np.nonzero(f > above_hz)[0]
    if not len(keep) or not np.any(p[keep] > 0.0):
        return math.nan
    peak = keep[int(np.argmax(p[keep]))]
    return math.sqrt(2.0 * float(p[max(keep[0], peak - bins):peak + bins + 1].sum()))


def metrics_row(results: Mapping[str, np.ndarray], outer: OuterLoop | None = None,
                baseline: np.ndarray | None = None) -> dict[str, float]:
    """LoopMetrics.as_row() and the STUDY_METRICS of one run's results ({column: array} with 'time').

    Parameters: `outer` the run's position loop, for the errors against the noise-free command (NaN without it);
    `baseline` the clean attitude errors of the baseline run (`clean_attitude_errors`), for the differences
    (NaN without it)."""
    row: dict[str, Any] = loop_metrics(results).as_row()
    row["rmse_position_m"] = norm3(row["rmse_x_m"], row["rmse_y_m"], row["rmse_z_m"])
    row["rmse_attitude_rad"] = norm3(row["rmse_phi_rad"], row["rmse_theta_rad"], row["rmse_psi_rad"])
    t = results["time"]
    late = t >= t[0] + 0.75 * (t[-1] - t[0]) if len(t) else np.zeros(0, bool)
    errors = []
    for axis in ("x", "y", "z"):
        actual, desired = column(results, axis, ("Plant",)), column(results, axis + "_d", ("Reference",))
        errors.append(None if actual is None or desired is None else (actual - desired)[late])
    present = [e for e in errors if e is not None]
    known = len(present) == 3 and late.any()
    row["rmse_position_last_quarter_m"] = (float(np.sqrt(np.mean(sum(e * e for e in present)))) if known
                                           else float("nan"))
    row["rmse_z_last_quarter_m"] = float(np.sqrt(np.mean(present[2] ** 2))) if known else float("nan")
    s_phi = column(results, "s_phi")
    row["max_abs_s_phi"] = float(np.max(np.abs(s_phi))) if s_phi is not None and len(s_phi) else float("nan")
    nan = float("nan")
    dt = float(np.median(np.diff(t))) if len(t) > 2 else nan
    tail = s_phi[late] if s_phi is not None and late.any() else None
    if tail is not None and len(tail) > 2:
        row["s_phi_ripple_amplitude_rad_s"] = ripple_amplitude(tail, dt)
        row["s_phi_ripple_frequency_hz"] = dominant_frequency(tail, dt, RIPPLE_CUTOFF_HZ)
        centred = tail - np.mean(tail)
        row["s_phi_rms_rad_s"] = float(np.sqrt(np.mean(centred * centred)))
        row["s_phi_peak_rad_s"] = 0.5 * float(np.max(tail) - np.min(tail))
        row["s_phi_fundamental_rad_s"] = _fundamental(tail, dt, RIPPLE_CUTOFF_HZ)
    else:
        row["s_phi_ripple_amplitude_rad_s"] = row["s_phi_ripple_frequency_hz"] = nan
        row["s_phi_rms_rad_s"] = row["s_phi_peak_rad_s"] = row["s_phi_fundamental_rad_s"] = nan
    clean = clean_attitude_errors(results, outer)
    if clean is not None:
        per_axis = [float(np.sqrt(np.mean(e * e))) for e in clean]
        row["rmse_phi_clean_rad"], row["rmse_theta_clean_rad"] = per_axis[:2]
        row["rmse_attitude_clean_rad"] = norm3(*per_axis)
    else:
        row["rmse_phi_clean_rad"] = row["rmse_theta_clean_rad"] = row["rmse_attitude_clean_rad"] = nan
    row.update(difference_metrics(clean, baseline))
    command = column(results, "u2", ("AttitudeController",))
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    row["u2_command_tv_rate"] = total_variation_rate(command, duration) if command is not None else nan
    physical = physical_chattering_of(results) if len(t) >= 3 else None
    row["rotor_ripple_amplitude_rad_s"] = physical.rotor_ripple_amplitude_rad_s if physical else nan
    row["rotor_ripple_frequency_hz"] = physical.rotor_ripple_frequency_hz if physical else nan
    row["rotor_tv_rate_rad_s2"] = physical.rotor_tv_rate_rad_s2 if physical else nan
    row["saturation_share"] = physical.saturation_share if physical else nan
    return row


#: what the run figures read besides the metrics' variables (orchestrator.outputs.figures)
FIGURE_VARIABLES = frozenset({"s_theta", "s_psi", "u1", "u1_realised", *(f"Omega{i}" for i in range(1, 5)),
                              *(f"Omega{i}_cmd" for i in range(1, 5))})

#: the outputs that make a run a quadrotor flight (the tracking metrics need them)
FLIGHT_VARIABLES = ("x", "y", "z", "x_d", "y_d", "z_d", "phi", "theta", "psi")


def is_flight(results: Mapping[str, np.ndarray]) -> bool:
    """The run recorded the quadrotor's position, its reference and its attitude."""
    return all(column(results, v) is not None for v in FLIGHT_VARIABLES)


@dataclass
class OutputSummary:
    """Any system's run: its rows, simulated and wall time, and each recorded output's final value and range."""

    rows: int
    start_s: float
    stop_s: float
    wall_s: float
    outputs: dict[str, tuple[Any, Any, Any]]  # name -> (final, min, max); strings: (final, None, None)

    def as_row(self) -> dict[str, Any]:
        row: dict[str, Any] = {"rows": self.rows, "start_s": self.start_s, "stop_s": self.stop_s, "wall_s": self.wall_s}
        for name, (final, lo, hi) in self.outputs.items():
            row[f"{name}.final"] = final
            if lo is not None:
                row[f"{name}.min"], row[f"{name}.max"] = lo, hi
        return row


def output_summary(results: Mapping[str, np.ndarray], wall_s: float = math.nan) -> OutputSummary:
    """The generic summary of a run's results ({column: array} with 'time')."""
    t = results["time"]
    outputs: dict[str, tuple[Any, Any, Any]] = {}
    for name, values in results.items():
        if name == "time" or not len(values):
            continue
        final = values[-1].item() if hasattr(values[-1], "item") else values[-1]
        if values.dtype == object:
            outputs[name] = (final, None, None)
        else:
            outputs[name] = (final, values.min().item(), values.max().item())
    return OutputSummary(len(t), float(t[0]) if len(t) else math.nan, float(t[-1]) if len(t) else math.nan,
                         wall_s, outputs)


def output_summary_text(m: OutputSummary) -> str:
    def show(v: Any) -> str:
        return f"{v:.6g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)

    width = max((len(n) for n in m.outputs), default=4)
    lines = [f"{'output':<{width}}  {'final':>12}  {'min':>12}  {'max':>12}"]
    for name, (final, lo, hi) in m.outputs.items():
        lines.append(f"{name:<{width}}  {show(final):>12}  {'' if lo is None else show(lo):>12}  "
                     f"{'' if hi is None else show(hi):>12}")
    return "\n".join(lines)


def metrics_of(data: Mapping[str, np.ndarray], wall_s: float = math.nan) -> LoopMetrics | OutputSummary:
    """The tracking and chattering metrics of a quadrotor flight's results, else the generic OutputSummary."""
    return loop_metrics(data) if is_flight(data) else output_summary(data, wall_s)


def result_metrics(result: Any) -> LoopMetrics | OutputSummary:
    """The metrics of a SimulationResult (its kept rows): what `SimulationResult.metrics()` returns here."""
    return metrics_of(result.data, result.wall_seconds)


def flight_columns(columns: Sequence[str]) -> list[str] | None:
    """The columns a flight's metrics and figures read (None: all of them, for a system that is not a flight)."""
    variables = {c.rpartition(".")[2] for c in columns}
    if not all(v in variables for v in FLIGHT_VARIABLES):
        return None
    used = METRIC_VARIABLES | FIGURE_VARIABLES
    return [c for c in columns if c.rpartition(".")[2] in used]


def metrics_text(m: LoopMetrics | OutputSummary) -> str:
    """What `quadcosim run` prints of the metrics."""
    return summary_text(m) if isinstance(m, LoopMetrics) else output_summary_text(m)
