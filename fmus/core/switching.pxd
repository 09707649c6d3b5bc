# The compiler's types for switching.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

from . cimport pymath as math

cpdef double sign(double s, double width=*) except? -1.0
cpdef double sat(double s, double width) except? -1.0
cpdef double quasi(double s, double width) except? -1.0
cpdef double tanh(double s, double width) except? -1.0
cpdef double erf(double s, double width) except? -1.0
