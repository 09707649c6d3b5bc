"""`quadcosim design lqg`: the LQG attitude controller's gains for a system (model §21), as a parameter set."""

from __future__ import annotations

import argparse
import math

from .common import parse_parameters
from .verbs import help_of

EXAMPLES = """examples:
  quadcosim design lqg --out parameters/Lqg.ssv            for ssp/Realistic.ssd: ssp/parameters/Lqg.ssv
  quadcosim design lqg RealisticMotors --out lqg.ssv       exact sensors: refused (the filter needs their noise)
  quadcosim design lqg --set Motors.tau_m=0.05 --out lqg-50ms.ssv
  quadcosim design lqg --command-tolerance 5 --out lqg-fast.ssv   a faster loop (Bryson's rule: less weight on u)

The system gives the plant's inertias (QuadrotorPlant Ix, Iy, Iz), the motor lag (MotorDynamics tau_m) and the
sensors' noise and delay (SensorModel sigma_attitude, sigma_gyro, bias_walk_gyro, delay_attitude = delay_gyro);
the weights are Bryson's tolerances (each weight 1/tolerance^2). Put the .ssv in place of an
LqgAttitudeController's parameter set (ssp/RealisticLqg.ssd uses parameters/Lqg.ssv).
"""


def _fmt(value: float, digits: int = 4) -> str:
    return f"{value:.{digits}g}" if math.isfinite(value) else str(value)


def cmd_design_lqg(args: argparse.Namespace) -> int:
    from .. import api

    result = api.design_lqg(args.path, parameters=parse_parameters(args.set), angle_tolerance=args.angle_tolerance,
                            rate_tolerance=args.rate_tolerance, integral_tolerance=args.integral_tolerance,
                            command_tolerance=args.command_tolerance, disturbance=args.disturbance,
                            torque_error=args.torque_error, out=args.out)
    d = result.design
    where = result.system or "the blocks' defaults"
    print(f"LQG for {where}: plant {result.sources['plant']}, motors {result.sources['motors']}, sensors "
          f"{result.sources['sensors']}, controller {result.sources['controller']}")
    print(f"  tau_m = {_fmt(d.tau_m)} s, delay = {_fmt(d.delay)} s, sigma_angle = {_fmt(d.noise.sigma_angle)} rad, "
          f"sigma_rate = {_fmt(d.noise.sigma_rate)} rad/s, bias walk = {_fmt(d.noise.bias_walk)} rad/s/sqrt(s)")
    for i, (label, g) in enumerate(zip(("roll", "pitch", "yaw"), d.gains)):
        m = result.margins[i]
        poles = ", ".join(f"{p.real:.3g}{p.imag:+.3g}j" if abs(p.imag) > 1e-9 else f"{p.real:.3g}"
                          for p in result.poles_rad_s(i) if p.imag >= -1e-9)
        print(f"  {label}: K = ({_fmt(g.k_e)} 1/s2, {_fmt(g.k_e_dot)} 1/s, {_fmt(g.k_m)}, {_fmt(g.k_int)} 1/s3); "
              f"crossover {_fmt(m.crossover_rad_s)} rad/s, phase margin {_fmt(m.phase_margin_deg, 3)} deg, "
              f"gain margins {_fmt(m.gain_reduction_margin_db, 3)} / +{_fmt(m.gain_margin_db, 3)} dB, "
              f"Ms {_fmt(m.sensitivity_peak, 3)}")
        print(f"        poles [1/s] (LQR and filter, ln z / Tc): {poles}")
    for note in result.notes:
        print(f"  note: {note}")
    if result.file is not None:
        print(f"wrote {result.file}")
    return 0


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "design", help=help_of("design"),
        description="Design a baseline attitude controller for a system, from its own blocks' parameters and "
                    "stated weights, and write its parameter set (needs the `analysis` extra for the margins).")
    kinds = p.add_subparsers(dest="kind", metavar="KIND")
    kinds.required = True
    q = kinds.add_parser(
        "lqg", help="the LQG (model §21): per axis a discrete LQR with an integral state on the model with the "
                    "motor lag, and a steady-state Kalman filter for the sensors' noise, gyro bias and delay",
        description="Per axis and unit inertia: the discrete LQR of (e, e', m, int e) on the double integrator "
                    "behind the motor lag, and the steady-state Kalman filter of (a, w, m, gyro bias) for the "
                    "system's sensors, both from the discrete Riccati equation; prints the gains, the poles and the "
                    "margins of the loop broken at the actuator, and writes the parameter set with --out.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("path", nargs="?", default="Realistic",
                   help="the system whose plant, motors and sensors it is designed for (default Realistic)")
    q.add_argument("--set", action="append", metavar="COMPONENT.VAR=VALUE",
                   help="a parameter of the system, applied before the design, e.g. --set Motors.tau_m=0.05")
    q.add_argument("--angle-tolerance", type=float, metavar="RAD", help="Bryson: the angle error worth the "
                   "command tolerance (default 0.01 rad)")
    q.add_argument("--rate-tolerance", type=float, metavar="RAD_S", help="the rate error's tolerance "
                   "(default inf: not weighted)")
    q.add_argument("--integral-tolerance", type=float, metavar="RAD_S", help="the error integral's tolerance "
                   "(default 0.005 rad s)")
    q.add_argument("--command-tolerance", type=float, metavar="RAD_S2", help="the angular-acceleration "
                   "command's tolerance (default 2 rad/s2; larger: a faster loop)")
    q.add_argument("--disturbance", type=float, metavar="RAD_S2", help="the filter's unmodelled angular "
                   "acceleration per sample (default 1 rad/s2)")
    q.add_argument("--torque-error", type=float, metavar="RAD_S2", help="the filter's error of the modelled "
                   "rotor torque per sample (default 0.1 rad/s2)")
    q.add_argument("--out", metavar="FILE.ssv", help="write the LqgAttitudeController's parameter set there")
    q.set_defaults(func=cmd_design_lqg)
