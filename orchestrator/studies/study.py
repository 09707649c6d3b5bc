"""The study: the paper's claims examined as a control engineer would (model §18-§20).

A study is a list of *parts*, each a sweep (orchestrator.studies.spec) over one system, generated here and
written as `<out>/<part>/sweep.toml` beside its `results.csv`: every part runs through the sweep machinery
(the executors: serial, processes, or Dask with a scheduler; resumable case by case), and
`quadcosim sweep <out>/<part>/sweep.toml` repeats one part alone. The parts:

* the ideal world (Fig. 3): the comparison in the paper-literal setting (our reproduction) and in the
  default one (our extension), each also gain-matched; the Pareto fronts of tracking against chattering
  over the width and lambda1 per function; one mismatch at a time with and without k2 (difference signals
  against the nominal flight);
* the linear analysis' judge: the loop with the motor block (RealisticMotors) at widths around the
  critical one and at four motor time constants, and sign's limit cycle;
* the realistic world (model §20): the five switching functions, the k2 = 0 ablation, the super-twisting
  and the matched PID on the same seeds (sensor noise, gusts) in conditions: nominal, a centre-of-gravity
  offset, one mismatch at a time (the inertias alone, the mass, b-hat, d-hat, l-hat), gusty wind; the noise
  paths (one sensor group off at a time, before and after the filter fix); lambda1 at a fixed width and at a
  fixed lambda, under torque gusts with and without noise and under the CG offset; the width under noise (a
  Pareto front); the control period; a large initial error and a climb that saturates the allocator.

Seeds are a grid axis (`seed`), the same levels for every controller and condition, so that every
comparison is paired (model §19); they vary the sensor noise and the gusts, never the trajectory. The findings
are computed in orchestrator.studies.findings and written by orchestrator.outputs.study_report.
"""

from __future__ import annotations

import json
import logging
import math
import os
import resource
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .. import project
from ..errors import InputError
from .sweep import SweepResult, run_sweep

log = logging.getLogger(__name__)

#: the attitude controller's boundary-layer width everywhere but where the width is the variable [rad/s]
WIDTH = 0.01
#: the paper-literal setting's shortcuts (model §13), as the components of ssp/SystemStructure.ssd take them
PAPER_LITERAL = {"AttitudeController.derivative_mode": 0, "AttitudeController.yaw_ff": False,
                 "PositionController.c_ff": 0.0}
#: model §13: h = 1e-3 gives the same trajectories as 1e-4 to 1e-13, and runs faster
FIXED = {"Plant.internal_step": 1e-3}
ERF_MATCHED = WIDTH * 2.0 / math.sqrt(math.pi)  # erf's width with sat's lambda at WIDTH

#: what the realistic parts collect (model §12 and §19; the attitude against the noise-free command, the spread and the
#: cycle of s, and the difference signals against a baseline run)
REALISTIC_METRICS = (
    "rmse_attitude_rad", "rmse_phi_rad", "rmse_theta_rad", "rmse_psi_rad", "max_attitude_error_rad",
    "rmse_position_m", "rmse_x_m", "rmse_y_m", "rmse_z_m", "max_position_error_m", "rmse_z_last_quarter_m",
    "u2_tv_rate", "u2_rms_above_10hz", "u2_power_above_10hz", "u2_command_tv_rate", "u4_rms_above_10hz",
    "rotor_ripple_amplitude_rad_s", "rotor_ripple_frequency_hz", "rotor_tv_rate_rad_s2", "saturation_share",
    "max_abs_s_phi", "s_phi_ripple_amplitude_rad_s", "s_phi_ripple_frequency_hz",
    "rmse_attitude_clean_rad", "rmse_phi_clean_rad", "rmse_theta_clean_rad", "s_phi_rms_rad_s", "s_phi_peak_rad_s",
    "s_phi_fundamental_rad_s", "rms_attitude_difference_rad", "rms_phi_difference_rad", "rms_theta_difference_rad",
    "rms_psi_difference_rad",
)
IDEAL_METRICS = REALISTIC_METRICS + (
    "u2_sign_changes_per_s", "u3_tv_rate", "u4_tv_rate", "u3_sign_changes_per_s", "u4_sign_changes_per_s",
    "u2_power_above_quarter_fs",
)

# ---- the controllers -------------------------------------------------------------------------------------
SMOOTH = ("sat", "quasi", "tanh", "erf")
ISMC = ("sign", *SMOOTH)
ABLATION = "sat k2=0"
STA = "STA"
PID = "PID matched"
#: the attitude controllers of the realistic comparison, in the report's order
CONTROLLERS = (*ISMC, ABLATION, STA, PID)


def ismc_level(function: str, width: float | None = WIDTH, **extra: object) -> dict[str, object]:
    """The ISMC's values for one switching function (sign takes no width)."""
    values: dict[str, object] = {"AttitudeController.switching": function}
    if function != "sign" and width is not None:
        values["AttitudeController.width"] = width
    values.update(extra)
    return values


ISMC_LEVELS: dict[str, dict[str, object]] = {f: ismc_level(f) for f in ISMC}
ISMC_LEVELS[ABLATION] = ismc_level("sat", **{"AttitudeController.k2_*": 0.0})

# ---- the conditions ----------------------------------------------------------------------------------------
NOMINAL = "nominal"
CG = "CG 3 mm"
WIND = "wind"
TABLE1 = {"m": 0.65, "Ix": 7.5e-3, "Iy": 7.5e-3, "Iz": 1.3e-2}
ALLOCATOR_NOMINAL = {"b": 3.13e-5, "d": 7.5e-7, "l": 0.23}
#: one factor at a time: the true plant's inertias (all three, the mass unchanged, so m-hat = m and the altitude
#: loop is untouched) or its mass, 20 % off the controllers' nominal values; the allocator's b-hat, d-hat, l-hat
#: against the plant's by 5 %, 10 % and 2 %
INERTIA_SHARE, MASS_SHARE = 0.2, 0.2
ALLOCATOR_SHARES = {"b": 0.05, "d": 0.10, "l": 0.02}
CG_OFFSET_M = 0.003
#: the wind of the comparison: the model's moderate gusts, with roll and pitch torque gusts of a third of I lambda1
WIND_LEVEL = {"Wind.Fx_level": 0.5, "Wind.Fx_gust": 0.25, "Wind.Fy_gust": 0.25, "Wind.tau_x_gust": 2.5e-3,
              "Wind.tau_y_gust": 2.5e-3}
CALM = {"Wind.Fx_level": 0.0, "Wind.Fx_gust": 0.0, "Wind.Fy_gust": 0.0, "Wind.tau_x_gust": 0.0, "Wind.tau_y_gust": 0.0}
#: the lambda1 sweep's disturbance: roll and pitch torque gusts of 1e-2 N m RMS, above I lambda1 = 7.5e-3 N m
STRONG_TORQUE_GUST_NM = 1e-2
LAMBDA1_GUSTS = {**WIND_LEVEL, "Wind.tau_x_gust": STRONG_TORQUE_GUST_NM, "Wind.tau_y_gust": STRONG_TORQUE_GUST_NM}
#: every sensor exact: no noise and no bias walk (the sampling and the delays stay)
NO_NOISE = {"Sensors.sigma_position": 0.0, "Sensors.sigma_velocity": 0.0, "Sensors.sigma_attitude": 0.0,
            "Sensors.sigma_gyro": 0.0, "Sensors.bias_walk_gyro": 0.0}
#: model §8's filter bandwidth, which the realistic world replaces (REALISTIC_OMEGA_F, model §8)
SPEC_OMEGA_F = 100.0
#: the large-error and saturation cases (motors on): a 0.5 rad roll at the start, and a climb of 4 m in 1 s
LARGE_ROLL_RAD = 0.5
CLIMB = {"Reference.H": 4.0, "Reference.Tz": 1.0}


def mismatch_conditions(quick: bool) -> dict[str, dict[str, object]]:
    """One factor at a time, by label: the inertias, the mass, b-hat, d-hat, l-hat (quick: a third of them)."""
    out: dict[str, dict[str, object]] = {}
    for sign in ("+", "-"):
        k = INERTIA_SHARE if sign == "+" else -INERTIA_SHARE
        out[f"inertia {sign}{100 * INERTIA_SHARE:g} %"] = {f"Plant.{n}": TABLE1[n] * (1.0 + k) for n in ("Ix", "Iy", "Iz")}
    for sign in ("+", "-"):
        k = MASS_SHARE if sign == "+" else -MASS_SHARE
        out[f"mass {sign}{100 * MASS_SHARE:g} %"] = {"Plant.m": TABLE1["m"] * (1.0 + k)}
    for n, share in ALLOCATOR_SHARES.items():
        for sign in ("+", "-"):
            k = share if sign == "+" else -share
            out[f"{n}-hat {sign}{100 * share:g} %"] = {f"Allocator.{n}": ALLOCATOR_NOMINAL[n] * (1.0 + k)}
    if quick:
        out = {k: v for k, v in out.items() if k in ("inertia +20 %", "mass +20 %", "b-hat +5 %")}
    return out


def conditions(quick: bool) -> dict[str, dict[str, object]]:
    """The realistic conditions of the comparison (Realistic.ssd's components), by label."""
    return {NOMINAL: {}, CG: {"Plant.cg_y": CG_OFFSET_M}, **mismatch_conditions(quick)}


#: the sensor groups switched off one at a time (noise, bias walk and delay apart), by label, for the noise paths
SENSOR_CASES: dict[str, dict[str, object]] = {
    "all sensors": {},
    "no position noise": {"Sensors.sigma_position": 0.0},
    "no velocity noise": {"Sensors.sigma_velocity": 0.0},
    "no position or velocity noise": {"Sensors.sigma_position": 0.0, "Sensors.sigma_velocity": 0.0},
    "no position or velocity delay": {"Sensors.delay_position": 0.0, "Sensors.delay_velocity": 0.0},
    "no attitude noise": {"Sensors.sigma_attitude": 0.0},
    "no gyro noise": {"Sensors.sigma_gyro": 0.0},
    "no gyro bias walk": {"Sensors.bias_walk_gyro": 0.0},
    "exact sensors": dict(NO_NOISE),
}
QUICK_SENSOR_CASES = ("all sensors", "no position or velocity noise", "no attitude noise", "exact sensors")
#: the cases also flown with model §8's omega_f = 100 rad/s (the feed-forward before the fix)
BEFORE_CASES = ("all sensors", "no position or velocity noise", "no attitude noise", "no gyro noise", "exact sensors")
#: the sample periods of the realistic world's sweep [s]: every block's period, the attitude and gyro sampled at it
SAMPLE_PERIODS = (1e-3, 2e-3, 5e-3, 1e-2)


def sample_period_level(period: float) -> dict[str, object]:
    return {**{f"{c}.Tc": period for c in ("AttitudeController", "PositionController", "Motors", "Sensors")},
            "Sensors.sample_period_attitude": period, "Sensors.sample_period_gyro": period,
            "Sensors.sample_period_rotor": period}  # the rotor speeds (off here) must be on the sensor clock too


# ---- the parts -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Part:
    """One sweep of the study: a system, its run settings, and named axes of labelled levels."""

    name: str  # its folder under the study's output, and its key in the findings
    title: str
    system: str  # a shipped system's name
    stop_time: float
    axes: tuple[tuple[str, Mapping[str, Mapping[str, object]]], ...]  # (axis, {level: {variable: value}})
    fixed: Mapping[str, object] = field(default_factory=dict)
    metrics: tuple[str, ...] = REALISTIC_METRICS
    description: str = ""
    meaning: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)  # level label -> what it stands for
    baseline: tuple[str, str] | None = None  # (axis, level): each case's difference metrics against that case
    #: a block of other names (quadcosim evaluate): 'Component.output' -> our variable, and its sample period
    output_map: Mapping[str, str] = field(default_factory=dict)
    sample_periods: Mapping[str, str] = field(default_factory=dict)
    verb: str = "study"  # what generates its sweep file (its first line says)

    @property
    def cases(self) -> int:
        n = 1
        for _, levels in self.axes:
            n *= len(levels)
        return n

    def toml(self, system_file: Path, folder: Path, isolate: bool | list[str] | None = None,
             step_timeout: float | None = None) -> str:
        """The sweep file of this part, with the system as a path relative to `folder` (where it is written), and
        `isolate`, `step_timeout` (FMUs each in a process of its own) when given."""
        lines = [f"# generated by `quadcosim {self.verb}`: one part of the {self.verb} ({self.name})",
                 f"title = {_toml(self.title)}"]
        if self.description:
            lines.append(f'description = """\n{self.description.strip()}\n"""')
        lines += [f"system = {_toml(os.path.relpath(system_file, folder))}", f"stop_time = {_toml(self.stop_time)}",
                  "step = 1e-3", f"metrics = [{', '.join(_toml(m) for m in self.metrics)}]",
                  f"table_metrics = [{', '.join(_toml(m) for m in self.metrics[:6])}]"]
        if isolate:
            lines.append("isolate = " + ("true" if isolate is True else f"[{', '.join(_toml(n) for n in isolate)}]"))
        if step_timeout is not None:
            lines.append(f"step_timeout = {_toml(float(step_timeout))}")
        lines += ["", "[set]"]
        lines += [f"{_toml(k)} = {_toml(v)}" for k, v in {**FIXED, **self.fixed}.items()]
        for axis, levels in self.axes:
            lines += ["", f"[grid.{_toml(axis)}]"]
            lines += [f"{_toml(label)} = {{ {', '.join(f'{_toml(k)} = {_toml(v)}' for k, v in values.items())} }}"
                      if values else f"{_toml(label)} = {{}}" for label, values in levels.items()]
        if self.baseline is not None:
            lines += ["", "[baseline]", f"axis = {_toml(self.baseline[0])}", f"level = {_toml(self.baseline[1])}"]
        for table, entries in (("map", self.output_map), ("sample_periods", self.sample_periods)):
            if entries:
                lines += ["", f"[{table}]", *(f"{_toml(k)} = {_toml(v)}" for k, v in entries.items())]
        return "\n".join(lines) + "\n"


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value!r} has no TOML literal in a sweep file")
        return repr(value)
    return json.dumps(str(value))


def seeds_axis(n: int, wind: bool = False) -> tuple[str, dict[str, dict[str, object]]]:
    """Seeds 1..n of the sensor noise (and of the gusts): the same levels in every part, so the runs pair."""
    return ("seed", {str(k): {"Sensors.seed": k, **({"Wind.seed": k} if wind else {})} for k in range(1, n + 1)})


@dataclass(frozen=True)
class StudyPlan:
    quick: bool
    seeds: int
    parts: tuple[Part, ...]

    @property
    def cases(self) -> int:
        return sum(p.cases for p in self.parts)

    def part(self, name: str) -> Part:
        return next(p for p in self.parts if p.name == name)


#: ideal widths of the Pareto fronts [rad/s] and lambda1 levels
PARETO_WIDTHS = (5e-4, 7e-4, 1e-3, 2e-3, 5e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)
PARETO_LAMBDA1 = (0.5, 1.0, 2.0)
#: the widths of the realistic front [rad/s]
REALISTIC_WIDTHS = (1e-3, 3e-3, 1e-2, 0.03, 0.1, 0.3, 1.0)
#: the linear analysis' judge: widths around the critical one (5.0e-4 to 6.7e-4) and motor time constants
CHECK_WIDTHS = (3e-4, 5e-4, 7e-4, 1e-3, 2e-3, 1e-2)
CHECK_TAUS = (0.0, 0.01, 0.02, 0.05)
LAMBDA1_LEVELS = (1.0, 2.0, 4.0)


def _label_width(function: str, width: float) -> str:
    return f"{function} w={width:g}"


def study_plan(quick: bool = False) -> StudyPlan:
    """The parts of the study; `quick` the same parts with fewer levels, 3 seeds and short flights (for CI)."""
    seeds = 3 if quick else 20
    ideal_s, pareto_s, check_s, real_s = (4.0, 3.0, 2.0, 3.0) if quick else (30.0, 10.0, 4.0, 10.0)
    parts: list[Part] = []

    # the ideal world: the comparison of the paper, as printed and gain-matched, in both settings
    functions = {f: ismc_level(f) for f in ISMC}
    functions.update({"tanh w=1": ismc_level("tanh", 1.0), "erf w=1": ismc_level("erf", 1.0),
                      "erf gain-matched": ismc_level("erf", ERF_MATCHED)})
    parts.append(Part(
        "ideal_comparison", "The switching functions in the ideal world (Fig. 3), paper-literal and default",
        "SystemStructure", ideal_s, (("setting", {"paper-literal": PAPER_LITERAL, "default": {}}),
                                     ("controller", functions)), metrics=IDEAL_METRICS,
        description="Fig. 3 with each switching function; tanh and erf also at the printed w = 1 and erf at sat's "
                    "effective gain (w = 1.128 x 0.01)."))

    # the ideal world: what the integral k2 does to one mismatch at a time (the inertias alone, the mass alone)
    single = {k: v for k, v in mismatch_conditions(quick).items() if k.startswith(("inertia", "mass"))}
    parts.append(Part(
        "ideal_mismatch", "One mismatch at a time in the ideal world, with and without the integral k2",
        "SystemStructure", 20.0 if not quick else ideal_s,
        (("condition", {NOMINAL: {}, **single}),
         ("controller", {"sat": ismc_level("sat"), ABLATION: ISMC_LEVELS[ABLATION]})), metrics=IDEAL_METRICS,
        baseline=("condition", NOMINAL)))

    # the ideal world: Pareto fronts over the width and lambda1 (the smoothness-4 reference: no jerk steps)
    widths = (1e-3, 1e-2, 0.1) if quick else PARETO_WIDTHS
    lambdas = (1.0,) if quick else PARETO_LAMBDA1
    smooth = ("sat", "tanh") if quick else SMOOTH
    front = {_label_width(f, w): ismc_level(f, w) for f in smooth for w in widths}
    front["sign"] = ismc_level("sign")
    parts.append(Part(
        "pareto_ideal", "Tracking against chattering over the width and lambda1, ideal world", "SystemStructure",
        pareto_s, (("lambda1", {f"{v:g}": {"AttitudeController.lambda1_*": v} for v in lambdas}), ("controller", front)),
        fixed={"Reference.smoothness": 4}, metrics=IDEAL_METRICS,
        meaning={_label_width(f, w): {"function": f, "width": w} for f in smooth for w in widths}))

    # the linear analysis' judge: the motor block, an initial roll error that excites every mode
    taus = (0.02,) if quick else CHECK_TAUS
    check_widths = (3.5e-4, 1e-2) if quick else CHECK_WIDTHS
    check = {_label_width("sat", w): ismc_level("sat", w) for w in check_widths}
    check["sign"] = ismc_level("sign")
    parts.append(Part(
        "motor_check", "The linear analysis against flights with the motor block", "RealisticMotors", check_s,
        (("tau_m", {f"{t:g}": {"Motors.tau_m": t} for t in taus}), ("controller", check)),
        fixed={"Plant.phi0": 0.02}, metrics=IDEAL_METRICS,
        meaning={_label_width("sat", w): {"function": "sat", "width": w} for w in check_widths}))

    # the realistic world: every controller on the same seeds
    conds = conditions(quick)
    ismc_controllers = {k: ISMC_LEVELS[k] for k in (*ISMC, ABLATION)}
    parts.append(Part(
        "realistic", "The ISMC's switching functions under realistic conditions", "Realistic", real_s,
        (("condition", {k: conds[k] for k in (NOMINAL, CG)}), ("controller", ismc_controllers), seeds_axis(seeds))))

    # where the noise enters: one sensor group off at a time, after the fix and (some) before it
    cases = {k: v for k, v in SENSOR_CASES.items() if not quick or k in QUICK_SENSOR_CASES}
    paths = {k: v for k, v in cases.items()}
    paths.update({f"{k}, omega_f {SPEC_OMEGA_F:g}": {**v, "AttitudeController.omega_f": SPEC_OMEGA_F}
                  for k, v in cases.items() if k in BEFORE_CASES})
    parts.append(Part(
        "noise_paths", "Where the sensors' noise enters the loop: one sensor group off at a time", "Realistic", real_s,
        (("sensors", paths), ("controller", {"sat": ISMC_LEVELS["sat"]}), seeds_axis(seeds)),
        meaning={k: {"sensors": k.split(", omega_f")[0], "omega_f": SPEC_OMEGA_F if ", omega_f" in k else None}
                 for k in paths}))

    # one mismatch at a time, with and without k2, each against its own seed's nominal flight
    mismatch = mismatch_conditions(quick)
    parts.append(Part(
        "mismatch", "One mismatch at a time under realistic conditions, with and without the integral k2", "Realistic",
        real_s, (("condition", {NOMINAL: {}, **mismatch}),
                 ("controller", {"sat": ISMC_LEVELS["sat"], ABLATION: ISMC_LEVELS[ABLATION]}), seeds_axis(seeds)),
        baseline=("condition", NOMINAL)))
    for name, system, label in (("sta", "RealisticSta", STA), ("pid", "RealisticPidMatched", PID)):
        parts.append(Part(
            name, f"The {label} attitude controller under realistic conditions", system, real_s,
            (("condition", conds), ("controller", {label: {}}), seeds_axis(seeds)), baseline=("condition", NOMINAL)))
    for name, system, controllers in (("wind", "RealisticWind", {k: ISMC_LEVELS[k] for k in ISMC}),
                                      ("wind_sta", "RealisticWindSta", {STA: {}}),
                                      ("wind_pid", "RealisticWindPidMatched", {PID: {}})):
        parts.append(Part(
            name, "Gusty wind under realistic conditions", system, real_s,
            (("condition", {WIND: WIND_LEVEL}), ("controller", controllers), seeds_axis(seeds, wind=True))))

    # lambda1 at a fixed width and at a fixed lambda, under torque gusts (noise on and off) and the CG offset
    levels, meaning = lambda1_levels(LAMBDA1_QUICK if quick else LAMBDA1_LEVELS)
    lambda1_conditions = {"torque gusts": LAMBDA1_GUSTS, "torque gusts, no noise": {**LAMBDA1_GUSTS, **NO_NOISE},
                          CG: {**CALM, "Plant.cg_y": CG_OFFSET_M}}
    parts.append(Part(
        "lambda1", "lambda1: the sliding margin against the linear gain", "RealisticWind", real_s,
        (("condition", lambda1_conditions), ("controller", levels), seeds_axis(seeds, wind=True)), meaning=meaning))
    parts.append(Part(
        "lambda1_exact", "lambda1 under the CG offset without noise (deterministic: one flight each)", "RealisticWind",
        real_s, (("condition", {f"{CG}, no noise": {**CALM, **NO_NOISE, "Plant.cg_y": CG_OFFSET_M}}),
                 ("controller", levels)), meaning=meaning))

    # the width under noise and lag: a realistic Pareto front of sat
    rwidths = (1e-2, 0.2) if quick else REALISTIC_WIDTHS
    parts.append(Part(
        "pareto_realistic", "The boundary-layer width under realistic conditions", "Realistic", real_s,
        (("controller", {_label_width("sat", w): ismc_level("sat", w) for w in rwidths}), seeds_axis(seeds)),
        meaning={_label_width("sat", w): {"function": "sat", "width": w} for w in rwidths}))

    # the iso-chattering fronts: every other attitude controller over the parameter that trades tracking for
    # ripple, on pareto_realistic's seeds, stop time and nominal world (its rows are the ISMC's family)
    parts.extend(front_parts(real_s, seeds, quick))

    # the sample period of every block, and the cases that leave the linear region (motors on)
    periods = (1e-3, 1e-2) if quick else SAMPLE_PERIODS
    parts.append(Part(
        "sample_period", "The control period under realistic conditions", "Realistic", real_s,
        (("Tc", {f"{1e3 * T:g} ms": sample_period_level(T) for T in periods}),
         ("controller", {k: ISMC_LEVELS[k] for k in ("sign", "sat")}), seeds_axis(seeds)),
        meaning={f"{1e3 * T:g} ms": {"period_s": T} for T in periods}))
    parts.append(Part(
        "large_error", "A large initial error and a climb that saturates the allocator", "Realistic", real_s,
        (("condition", {f"roll {LARGE_ROLL_RAD:g} rad": {"Plant.phi0": LARGE_ROLL_RAD}, "aggressive climb": CLIMB}),
         ("controller", {k: ISMC_LEVELS[k] for k in ("sign", "sat", "quasi")}), seeds_axis(seeds))))
    return StudyPlan(quick, seeds, tuple(parts))


LAMBDA1_QUICK = (1.0, 4.0)

# ---- the iso-chattering fronts: one family per attitude controller -------------------------------------------------
#: the PID's lambda [1/s] besides the matched one (baselines.matched_lambda(), 105): rotor ripple 0.66 to 9.6 rad/s in
#: trial flights, across the ISMC's 0.47 to 2.1
FRONT_PID_LAMBDAS = (20.0, 35.0, 60.0, 180.0, 300.0)
#: the STA's L [rad/s^3] (alpha = 1.5 sqrt(L), beta = 1.1 L; the block's default 10): ripple 0.60 to 21 rad/s in trial
#: flights; at L = 300 the loop chatters at 91 rad/s and tracks to 0.6 m, off every front
FRONT_STA_L = (1.0, 2.0, 5.0, 10.0, 30.0, 100.0)
#: the LQG's Bryson tolerance on the angular-acceleration command [rad/s^2], slow to fast (the default 2): ripple 0.53
#: to 4.2 rad/s in trial flights
FRONT_LQG_COMMAND = (0.3, 1.0, 2.0, 5.0, 15.0, 50.0)
#: the quick study's two levels per family, inside the quick ISMC front's ripple range
FRONT_QUICK = {"PID": (20.0, 105.0), "STA": (1.0, 10.0), "LQG": (0.3, 5.0)}
#: the fronts' families, with the system each flies and the part that holds its rows (the ISMC's is pareto_realistic)
FRONT_FAMILIES = {"ISMC": ("Realistic", "pareto_realistic"), "PID": ("RealisticPidMatched", "front_pid"),
                  "STA": ("RealisticSta", "front_sta"), "LQG": ("RealisticLqg", "front_lqg"),
                  "INDI": ("RealisticIndi", "front_indi")}
STA_AXES = ("phi", "theta", "psi")


@lru_cache(maxsize=None)
def lqg_design(command_tolerance: float, system: str = "RealisticLqg") -> Any:
    """The LQG designed by `baselines.design_lqg` for the shipped `system` with Bryson's tolerance
    `command_tolerance` [rad/s^2] on the command (the other weights the defaults): its LqgDesignResult, cached, since
    every study plan asks for it. Raises: InputError for a design that cannot be made."""
    from fmus.core.lqg import LqgWeights

    from .baselines import design_lqg

    return design_lqg(project.system_path(system), weights=LqgWeights(command_tolerance=command_tolerance))


def lqg_level(command_tolerance: float, system: str = "RealisticLqg") -> dict[str, object]:
    """The LqgAttitudeController's parameters of `lqg_design(command_tolerance, system)` (fmus.attitude's
    parameter_values: gains, inertias, tau_m, delay, Tc, omega_f), as 'AttitudeController.name' -> value."""
    from fmus.attitude.lqg_attitude_controller import parameter_values

    return {f"AttitudeController.{k}": float(v)
            for k, v in parameter_values(lqg_design(command_tolerance, system).design).items()}


def sta_level(L: float) -> dict[str, object]:
    """The StaAttitudeController at gain L [rad/s^3] on every axis (its alpha and beta follow L)."""
    return {f"AttitudeController.L_{a}": float(L) for a in STA_AXES}


def front_parts(stop_time: float, seeds: int, quick: bool) -> list[Part]:
    """The fronts' parts: the PID over lambda (through the matched one), the STA over L, the LQG over its command
    tolerance (each level designed by design_lqg) and INDI at its defaults, on the same seeds as pareto_realistic."""
    from .baselines import matched_lambda, pid_family

    pid = FRONT_QUICK["PID"] if quick else tuple(sorted({*FRONT_PID_LAMBDAS, matched_lambda()}))
    sta = FRONT_QUICK["STA"] if quick else FRONT_STA_L
    lqg = FRONT_QUICK["LQG"] if quick else FRONT_LQG_COMMAND
    pid_levels = pid_family(pid)
    sta_levels = {f"STA L={v:g}": sta_level(v) for v in sta}
    lqg_levels = {f"LQG c={v:g}": lqg_level(float(v)) for v in lqg}
    title = "The iso-chattering front of the {} attitude controller over {}"
    return [
        Part("front_pid", title.format("PID", "lambda"), "RealisticPidMatched", stop_time,
             (("controller", pid_levels), seeds_axis(seeds)),
             meaning={f"PID lambda={v:g}": {"family": "PID", "parameter": float(v), "lambda": float(v)} for v in pid}),
        Part("front_sta", title.format("super-twisting", "its gain L"), "RealisticSta", stop_time,
             (("controller", sta_levels), seeds_axis(seeds)),
             meaning={f"STA L={v:g}": {"family": "STA", "parameter": float(v), "L": float(v)} for v in sta}),
        Part("front_lqg", title.format("LQG", "its command tolerance"), "RealisticLqg", stop_time,
             (("controller", lqg_levels), seeds_axis(seeds)),
             meaning={f"LQG c={v:g}": {"family": "LQG", "parameter": float(v), "command_tolerance": float(v)}
                      for v in lqg}),
        Part("front_indi", "INDI at its defaults: a point beside the fronts", "RealisticIndi", stop_time,
             (("controller", {"INDI": {}}), seeds_axis(seeds)),
             meaning={"INDI": {"family": "INDI", "parameter": math.nan}}),
    ]


def lambda1_levels(values: Sequence[float]) -> tuple[dict[str, dict[str, object]], dict[str, dict[str, Any]]]:
    """The lambda1 sweep's controllers: sign, sat at the fixed width w = 0.01 (its linear gain grows with lambda1)
    and sat at the fixed lambda of w = 0.01 and lambda1 = 1 (w = lambda1/100: the same linear law, a margin
    I lambda1 that grows), by label, with what each stands for."""
    levels: dict[str, dict[str, object]] = {}
    meaning: dict[str, dict[str, Any]] = {}
    lam = 5.0 + 1.0 / WIDTH  # sat's effective gain at Table 2 and w = 0.01
    for l1 in values:
        for kind, function, width in (("sign", "sign", None), ("sat, fixed w", "sat", WIDTH),
                                      ("sat, fixed lambda", "sat", l1 / (lam - 5.0))):
            if kind == "sat, fixed lambda" and l1 == 1.0:
                continue  # the same run as sat at a fixed width
            label = f"{kind}, lambda1={l1:g}"
            levels[label] = ismc_level(function, width, **{"AttitudeController.lambda1_*": l1})
            meaning[label] = {"kind": kind, "function": function, "width": width, "lambda1": l1}
    return levels, meaning


# ---- running it ---------------------------------------------------------------------------------------------------
@dataclass
class StudyRun:
    """A study that ran: its plan, each part's sweep result, and what it cost."""

    plan: StudyPlan
    out: Path
    results: dict[str, SweepResult]
    wall_s: float
    cpu_s: float
    sessions: list[dict[str, Any]]

    def rows(self, part: str) -> list[dict[str, Any]]:
        return self.results[part].rows


def _cpu_seconds() -> float:
    """CPU time of this process and of its finished children (pool and cluster workers) [s]."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_study(out: Path, *, quick: bool = False, executor: str | None = None, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, progress: bool = False, command: str | None = None,
              on_part: Callable[[Part, SweepResult], None] | None = None, isolate: bool | list[str] | None = None,
              step_timeout: float | None = None) -> StudyRun:
    """Run every part of the study (the cases not yet in each part's results.csv with `resume`).

    Parameters: `out` the study's folder (a subfolder per part); `quick` the CI version; `executor` serial |
    processes | dask (default: dask with a `scheduler`, else processes on `workers` or the cores, serial for one
    worker); `progress` a bar per part; `command` recorded in study.json; `on_part(part, result)` after each part;
    `isolate`, `step_timeout` FMUs each in a process of its own (written into every part's sweep.toml).
    Returns: a StudyRun. Raises: InputError for a bad option; KeyboardInterrupt (finished cases stay on disk).
    """
    if workers is not None and workers < 1:
        raise InputError(f"--workers: {workers} is not a positive number")
    if executor is None:
        executor = "dask" if scheduler else ("serial" if workers == 1 else "processes")
    plan = study_plan(quick)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "study.json"
    try:
        meta = json.loads(meta_path.read_text()) if resume and meta_path.exists() else {}
    except ValueError:
        meta = {}
    if meta.get("quick") not in (None, quick):
        raise InputError(f"{out} holds a {'quick' if meta['quick'] else 'full'} study: --resume continues it only "
                         f"{'with' if meta['quick'] else 'without'} --quick (or use another --out)")
    wall0, cpu0 = time.perf_counter(), _cpu_seconds()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    results: dict[str, SweepResult] = {}
    session: dict[str, Any] = {"command": command, "executor": executor, "scheduler": scheduler,
                               "workers": workers, "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                               "load_average_at_start": round(load0, 2), "parts": {}}
    try:
        for part in plan.parts:
            folder = out / part.name
            folder.mkdir(parents=True, exist_ok=True)
            spec = folder / "sweep.toml"
            spec.write_text(part.toml(project.system_path(part.system), folder, isolate, step_timeout), encoding="utf-8")
            t0 = time.perf_counter()
            log.info("study: %s (%d cases)", part.name, part.cases)
            result = run_sweep(spec, folder, executor=executor, scheduler=scheduler, workers=workers, resume=resume,
                               progress=progress, command=command)
            results[part.name] = result
            session["parts"][part.name] = {"cases": result.total, "ran": result.ran, "skipped": result.skipped,
                                           "failed": result.failed, "wall_s": round(time.perf_counter() - t0, 1)}
            if on_part is not None:
                on_part(part, result)
    finally:
        session.update(wall_s=round(time.perf_counter() - wall0, 1), cpu_s=round(_cpu_seconds() - cpu0, 1),
                       load_average_at_end=round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
                       cores=os.cpu_count())
        sessions = (meta.get("sessions", []) if resume else []) + [session]
        meta_path.write_text(json.dumps({"quick": quick, "seeds": plan.seeds, "cases": plan.cases,
                                         "sessions": sessions}, indent=2) + "\n")
    return StudyRun(plan, out, results, sum(s["wall_s"] for s in sessions), sum(s["cpu_s"] for s in sessions),
                    sessions)


def load_study(out: Path, quick: bool | None = None) -> StudyRun:
    """The study already in `out` (every part's results.csv), without running anything.

    Raises: InputError when a part's results are missing."""
    from .spec import read_spec
    from .table import ResultTable

    out = Path(out)
    meta = json.loads((out / "study.json").read_text()) if (out / "study.json").exists() else {}
    plan = study_plan(meta.get("quick", bool(quick)) if quick is None else quick)
    results = {}
    for part in plan.parts:
        folder = out / part.name
        if not (folder / "results.csv").exists():
            raise InputError(f"{folder}: no results.csv; run `quadcosim study --out {out}` first")
        spec = read_spec(folder / "sweep.toml")
        columns = ["case", "case_id", "status", "message", "wall_s"] + spec.label_columns + spec.metrics + ["set"]
        rows = ResultTable(folder / "results.csv", columns).read()
        results[part.name] = SweepResult(spec, folder / "results.csv", len(rows), len(rows), 0,
                                         sum(r["status"] != "ok" for r in rows), 0.0, text_rows=rows)
    sessions = meta.get("sessions", [])
    return StudyRun(plan, out, results, sum(s.get("wall_s", 0.0) for s in sessions),
                    sum(s.get("cpu_s", 0.0) for s in sessions), sessions)


__all__ = ["Part", "StudyPlan", "StudyRun", "study_plan", "run_study", "load_study", "CONTROLLERS"]


def part_names(plan: StudyPlan) -> Sequence[str]:
    return [p.name for p in plan.parts]
