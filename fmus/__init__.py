"""quadcosim blocks: the paper's quadrotor, ISMC and PD controllers and the reference, as FMI 2.0 FMUs.

`fmus.core` holds the plain physics and control functions (no FMI); each block folder holds the thin
pythonfmu wrapper that exposes them; `fmus.fmi` holds the shared wrapper base and the builder.
"""

__version__ = "0.1.0"
