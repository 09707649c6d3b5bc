# The compiler's types for derivative_filter.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

@cython.locals(x1=cython.double, x2=cython.double, n1=cython.double, n2=cython.double, rate=cython.double,
               a11=cython.double, a12=cython.double, a21=cython.double, a22=cython.double, b1=cython.double,
               b2=cython.double, w=cython.double, zeta=cython.double)
cpdef estimate(int mode, state, double a_d, double Tc, coeffs)
