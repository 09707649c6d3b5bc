# The compiler's types for wind.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

cpdef double constant(double t, double level)

cpdef double step(double t, double level, double t_step)

cpdef double sinusoid(double t, double level, double frequency_hz, double phase_rad) except? -1.0

cpdef double profile_value(int kind, double t, double level, double t_step, double frequency_hz,
                           double phase_rad) except? -1.0

cpdef double gust_next(double x, double white, double a, double sigma) except? -1.0


# a C class: disturbance calls `at` in C; its state leaves as plain data (state, restore)
cdef class Gust:
    cdef readonly object seed
    cdef readonly str channel
    cdef readonly double sigma, a, Ts, t0
    cdef object _rng
    cdef object _k
    cdef double _x0, _x1

    cpdef _restart(self)

    cpdef double sample(self, k) except? -1.0

    @cython.locals(u=cython.double, x0=cython.double, frac=cython.double)
    cpdef double at(self, double t) except? -1.0


@cython.locals(g=Gust, profile=cython.int, t_step=cython.double, frequency_hz=cython.double,
               phase_rad=cython.double, values=list)
cpdef tuple disturbance(double t, p, tuple gusts)
