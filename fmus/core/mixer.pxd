# The compiler's types for mixer.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

@cython.locals(w1=cython.double, w2=cython.double, w3=cython.double, w4=cython.double)
cpdef tuple mix(omega_sq, double b, double d, double l)

@cython.locals(thrust=cython.double, roll=cython.double, pitch=cython.double, yaw=cython.double)
cpdef tuple unmix(double u1, double u2, double u3, double u4, double b, double d, double l)

# realise and from_speeds clamp in generator expressions, which a cpdef function cannot hold: compiled as they are
