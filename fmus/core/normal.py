"""N(0, 1) draws from a `random.Random`: the numbers of its `normalvariate(0.0, 1.0)`, in code that compiles.

`random.Random.normalvariate` is Python code (Lib/random.py), which runs interpreted even where our laws are
compiled (fmus/fmi/law_compiler.py); this is the same algorithm, operation for operation, so that the sensors'
and the gusts' streams (fmus/core/sensors.py, wind.py) give the same numbers, bit for bit, compiled or not:
Kinderman and Monahan's ratio of uniforms, as CPython 3.11 writes it. It draws through `rng.random()` exactly
as often as `normalvariate` does and touches nothing else of the generator, so the generator's state
(getstate/setstate) is what `normalvariate` would leave.
"""

from __future__ import annotations

import math
import random

#: Lib/random.py's own constant, 4 exp(-1/2) / sqrt(2), not recomputed
NV_MAGICCONST = random.NV_MAGICCONST


def standard_normal(rng: random.Random) -> float:
    """The value `rng.normalvariate(0.0, 1.0)` returns, drawn from `rng` the same way.

    Parameters: `rng`, a `random.Random` (or anything whose `random()` gives floats in [0, 1)).
    Returns: the N(0, 1) sample; `rng` has advanced by the same draws as `normalvariate`'s.
    Raises: what `rng.random()` raises.
    """
    mu, sigma = 0.0, 1.0  # normalvariate's arguments: `mu + z * sigma` maps -0.0 to 0.0, as it does there
    draw = rng.random
    while True:
        u1 = draw()
        u2 = 1.0 - draw()
        z = NV_MAGICCONST * (u1 - 0.5) / u2
        zz = z * z / 4.0
        if zz <= -math.log(u2):
            break
    return mu + z * sigma
