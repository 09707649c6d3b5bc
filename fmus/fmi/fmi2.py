"""The FMI 2.0 binding of the blocks: pythonfmu 0.7's `Fmi2Slave`.

`Block` already has pythonfmu 0.7's method names (get_real, set_real, do_step, ...), so the binding adds
nothing but the base class pythonfmu's binary looks for. An FMI 2.0 FMU's entry module defines
`class <Block>(<the block class>, Fmi2Block)` (fmus/fmi/build.py).
"""

from __future__ import annotations

from pythonfmu import Fmi2Slave


class Fmi2Block(Fmi2Slave):
    """The FMI 2.0 side of a block: pythonfmu's instance name, resources and `log()`."""
