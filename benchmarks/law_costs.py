"""What one call of each law of the default loop costs, and what a NamedTuple costs to make: where the direct
loop's time goes once the laws are compiled.

    .venv/bin/python benchmarks/law_costs.py                          # the compiled laws (after `quadcosim build`)
    QUADCOSIM_COMPILED=0 .venv/bin/python benchmarks/law_costs.py     # their .py
    .venv/bin/python benchmarks/law_costs.py --quick --json FILE      # a smoke test, and the figures in FILE

Each law is called with the inputs it had at t = 2 s of the default loop (fmus/core/closed_loop.py), best of 7
repeats of 20 000 calls, in microseconds per call from Python (a call from Python costs about 0.03 us more than
one from compiled code). The records are made with the fields the loop gives them.
"""

from __future__ import annotations

import argparse
import json
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.core import closed_loop, derivative_filter, ismc  # noqa: E402
from fmus.core.ismc import IsmcInputs, ismc_step  # noqa: E402
from fmus.core.mixer import realise  # noqa: E402
from fmus.core.plant import Forcing, advance, euler_rates, plant_model  # noqa: E402
from fmus.core.position import PositionInputs, PositionState, position_step  # noqa: E402
from fmus.core.reference import helix  # noqa: E402



def per_call(fn, calls: int, repeats: int) -> float:
    """Microseconds per call of fn(), best of `repeats` runs of `calls` calls."""
    return min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="500 calls, 2 repeats: checks that it works")
    parser.add_argument("--json", metavar="FILE", help="also write the figures to FILE")
    args = parser.parse_args()
    calls, repeats = (500, 2) if args.quick else (20_000, 7)
    config = closed_loop.LoopConfig()
    samples = list(closed_loop.run(config, 2.0))
    s, before = samples[-1], samples[-2]
    x, ref, outer = s.state, s.reference, s.outer
    c = plant_model(config.plant)
    p = config.plant
    rates = euler_rates(x, c)
    position_in = PositionInputs(x[0], x[1], x[2], x[3], x[4], x[5], ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz,
                                 ref.ax, ref.ay, ref.az, ref.psi)
    attitude_in = IsmcInputs(x[6], x[7], x[8], rates[0], rates[1], rates[2], outer.phi_d, outer.theta_d, ref.psi,
                             ref.psi_dot, ref.psi_ddot, before.rotor.Omega_d)
    # the controllers' states at t = 2 s: one step from their start, which exercises the same code paths
    _, position_state = position_step(PositionState(), position_in, config.position)
    _, attitude_state = ismc_step(ismc.IsmcState(), attitude_in, config.ismc)
    rotor = s.rotor
    forcing = Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    coefficients = config.ismc.filter
    rows = [
        ("reference: helix", lambda: helix(2.0, config.helix)),
        ("position: position_step", lambda: position_step(position_state, position_in, config.position)),
        ("attitude: ismc_step", lambda: ismc_step(attitude_state, attitude_in, config.ismc)),
        ("  of which one derivative estimate", lambda: derivative_filter.estimate(
            config.ismc.derivative_mode, attitude_state.phi_d_filter, outer.phi_d, 1e-3, coefficients)),
        ("mixer: realise", lambda: realise(outer.u1, rotor.u2, rotor.u3, rotor.u4, p.b, p.d, p.l, p.Omega_max)),
        ("plant: advance (10 RK4 sub-steps)", lambda: advance(x, 1e-3, forcing, c, config.internal_step)),
        ("plant: euler_rates", lambda: euler_rates(x, c)),
        ("a NamedTuple of 9 floats (IsmcOutputs)", lambda: ismc.IsmcOutputs(*x[:9])),
        ("a NamedTuple of 16 floats (PositionInputs)", lambda: PositionInputs(*x, *x[:4])),
        ("a plain tuple of 16 floats", lambda: (*x, *x[:4])),
    ]
    print(f"the laws {'compiled' if not ismc.__file__.endswith('.py') else 'as their .py'}: {ismc.__file__}")
    print(f"{'us per call':>52}")
    figures = {"compiled": not ismc.__file__.endswith(".py"), "us_per_call": {}}
    for name, fn in rows:
        figures["us_per_call"][name.strip()] = cost = per_call(fn, calls, repeats)
        print(f"  {name:44s} {cost:7.2f}")
    direct = min(timeit.repeat(lambda: sum(1 for _ in closed_loop.run(config, 2.0)), number=1, repeat=3)) / 2001
    figures["us_per_direct_loop_step"] = direct * 1e6
    print(f"  {'one step of the direct loop (for scale)':44s} {direct * 1e6:7.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
