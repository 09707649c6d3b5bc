# The compiler's types for ismc.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

# no cimport of another compiled module: Cython would look it up by its compiled name (fmus.core....), not in
# the FMU's own package, so derivative_filter's estimate is called as a Python function

@cython.locals(r=cython.double)
cpdef double wrap_angle(double angle) except? -1.0

@cython.locals(k1=cython.double, k2=cython.double, lambda1=cython.double, lambda2=cython.double,
               s=cython.double, sw=cython.double, torque=cython.double)
cpdef tuple axis_law(double inertia, double accel_d, double drift, double e, double e_dot, double integral, gains,
                     int switching, double width)

@cython.locals(Tc=cython.double, I_phi=cython.double, I_theta=cython.double, I_psi=cython.double,
               d_phi=cython.double, d_theta=cython.double, d_psi=cython.double, sw=cython.int, width=cython.double,
               u2=cython.double, u3=cython.double, u4=cython.double, s_phi=cython.double, s_theta=cython.double,
               s_psi=cython.double)
cpdef tuple ismc_step(x, u, p)
