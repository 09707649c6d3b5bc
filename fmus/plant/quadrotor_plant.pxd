# The compiler's types for quadrotor_plant.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the block's step path,
# compiled as it is.

from ..core cimport pymath as math
