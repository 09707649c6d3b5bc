# The compiler's types for motor.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

cpdef double _ramp_square_integral(double start, double slope, double t) except? -1.0

@cython.locals(e1=cython.double, e2=cython.double)
cpdef double _exponential_square_integral(double target, double gap, double tau, double t) except? -1.0

@cython.locals(gap=cython.double, tau=cython.double, rate=cython.double, area=cython.double, elapsed=cython.double,
               slope=cython.double, ramp=cython.double, rest=cython.double)
cpdef tuple motor_interval(double omega, double command, double T, p)
