# The compiler's types for position.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

@cython.locals(lift=cython.double, lift_guarded=cython.bint, u1=cython.double, s=cython.double, c=cython.double,
               arg=cython.double, phi_raw=cython.double, theta_raw=cython.double, phi_d=cython.double,
               theta_d=cython.double, tilt_clamped=cython.bint)
cpdef guarded_inversion(double vx, double vy, double vz, double psi_d, double m, double g, double tilt_max,
                        bint guards=*)

@cython.locals(ex=cython.double, ey=cython.double, ez=cython.double, vx=cython.double, vy=cython.double,
               vz=cython.double, Tc=cython.double)
cpdef tuple position_step(x, u, p)
