# The compiler's types for pid_attitude.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): compiled as it is.

from . cimport pymath as math
