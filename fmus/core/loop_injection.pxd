# The compiler's types for loop_injection.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): compiled as it is.

from . cimport pymath as math
