"""quadcosim blocks: the paper's quadrotor, ISMC and PD controllers and the reference, as FMI 2.0 FMUs.

`fmus.core` holds the plain physics and control functions (no FMI); each block folder holds the thin
pythonfmu wrapper that exposes them; `fmus.fmi` holds the shared wrapper base and the builder.
"""

__version__ = "0.1.0"

from .fmi import compiled_modules as _compiled_modules  # noqa: E402

# the compiled laws of these sources from the user cache, if `quadcosim build` made them (else the .py modules)
_compiled_modules.install_for_package(__name__, __path__[0])
