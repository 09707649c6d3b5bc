# The compiler's types for sta.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): compiled as it is.

from . cimport pymath as math
