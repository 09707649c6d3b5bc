# The compiler's types for reference.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py).

import cython

from . cimport pymath as math

@cython.locals(u2=cython.double)
cpdef tuple smoothstep(double u)

@cython.locals(v=cython.double, u4=cython.double, v3=cython.double, S=cython.double)
cpdef tuple smoothstep4(double u)

cpdef double ramp4(double u) except? -1.0

@cython.locals(u=cython.double, u4=cython.double, S=cython.double, dS=cython.double)
cpdef tuple phase(double t, double omega, double Tr)

@cython.locals(u=cython.double, S=cython.double, dS=cython.double)
cpdef tuple phase4(double t, double omega, double Tr)

@cython.locals(p=cython.double, dp=cython.double, ddp=cython.double, Sz=cython.double, dSz=cython.double,
               ddSz=cython.double, wy=cython.double, half=cython.double)
cpdef helix(double t, h=*)

@cython.locals(p=cython.double, dp=cython.double, ddp=cython.double, Sz=cython.double, dSz=cython.double,
               ddSz=cython.double, tau=cython.double, dtau=cython.double, ddtau=cython.double, wy=cython.double,
               half=cython.double, sy=cython.double, cy=cython.double)
cpdef _helix4(double t, h)

@cython.locals(sp=cython.double, cp=cython.double)
cpdef _on_path(h, double p, double dp, double ddp, double Sz, double dSz, double ddSz, double psi, double psi_dot,
               double psi_ddot)
