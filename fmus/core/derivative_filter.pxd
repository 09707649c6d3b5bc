# The compiler's types for derivative_filter.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

@cython.locals(x1=cython.double, x2=cython.double, n1=cython.double, n2=cython.double, rate=cython.double,
               w=cython.double)
cpdef estimate(int mode, state, double a_d, double Tc, coeffs)
