# The compiler's types for sensors.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math


# a C class: sensor_tick calls `at` in C; nothing copies, pickles or inspects a stream (the sensor block's FMU
# state holds none: configure() makes new streams, which replay their samples by index)
cdef class IndexedNormal:
    cdef str _key
    cdef object _rng
    cdef Py_ssize_t _k
    cdef double _value

    cpdef _restart(self)

    cpdef double at(self, Py_ssize_t k) except? -1.0


@cython.locals(j=Py_ssize_t, i=Py_ssize_t, k=Py_ssize_t, delay=Py_ssize_t, period=Py_ssize_t, first=cython.bint,
               value=cython.double, beta=cython.double, y=cython.double, sigma=cython.double,
               walk_step=cython.double, out=list, bias=list, history=list,
               past=tuple, stream=IndexedNormal)
cpdef tuple sensor_tick(x, tuple true_values, p, streams)
