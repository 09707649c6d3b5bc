# The compiler's types for allocation.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): compiled as it is
# (allocate's generator expressions cannot live in a cpdef function).

from . cimport pymath as math
