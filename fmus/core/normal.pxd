# The compiler's types for normal.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the draw loop on C
# doubles, `rng.random` fetched once, math.log through libm as CPython's math calls it (pymath.pxd).

import cython

from . cimport pymath as math

cdef double NV_MAGICCONST

@cython.locals(mu=cython.double, sigma=cython.double, u1=cython.double, u2=cython.double, z=cython.double,
               zz=cython.double)
cpdef double standard_normal(rng) except? -1.0
