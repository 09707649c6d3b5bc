# The compiler's types for plant.py (Cython, pure-Python mode: see fmus/fmi/law_compiler.py). The .py is the
# source; this file only says which locals are C doubles and which math calls are libm's (pymath.pxd).

import cython

from . cimport pymath as math


@cython.locals(n=Py_ssize_t, hs=cython.double)
cpdef advance(x, double h, f, c, double h_max)

cpdef Py_ssize_t substeps(double h, double h_max) except -1

@cython.locals(px=cython.double, py=cython.double, pz=cython.double, vx=cython.double, vy=cython.double,
               vz=cython.double, phi=cython.double, th=cython.double, psi=cython.double, p=cython.double,
               q=cython.double, r=cython.double, m=cython.double, g=cython.double, Od=cython.double, T=cython.double,
               fx=cython.double, fy=cython.double, fz=cython.double, a1=cython.double, a2=cython.double,
               a3=cython.double, a4=cython.double, a5=cython.double, bx=cython.double, by=cython.double,
               bz=cython.double, h2=cython.double, h6=cython.double, sf=cython.double, cf=cython.double,
               st=cython.double, ct=cython.double, ss=cython.double, cs=cython.double, ax1=cython.double,
               ay1=cython.double, az1=cython.double, dp1=cython.double, dq1=cython.double, dr1=cython.double,
               ax2=cython.double, ay2=cython.double, az2=cython.double, dp2=cython.double, dq2=cython.double,
               dr2=cython.double, ax3=cython.double, ay3=cython.double, az3=cython.double, dp3=cython.double,
               dq3=cython.double, dr3=cython.double, ax4=cython.double, ay4=cython.double, az4=cython.double,
               dp4=cython.double, dq4=cython.double, dr4=cython.double, vx2=cython.double, vy2=cython.double,
               vz2=cython.double, phi2=cython.double, th2=cython.double, psi2=cython.double, p2=cython.double,
               q2=cython.double, r2=cython.double, vx3=cython.double, vy3=cython.double, vz3=cython.double,
               phi3=cython.double, th3=cython.double, psi3=cython.double, p3=cython.double, q3=cython.double,
               r3=cython.double, vx4=cython.double, vy4=cython.double, vz4=cython.double, phi4=cython.double,
               th4=cython.double, psi4=cython.double, p4=cython.double, q4=cython.double, r4=cython.double)
cpdef tuple _advance_paper(x, Py_ssize_t n, double h, f, c)

@cython.locals(sphi=cython.double, cphi=cython.double, cth=cython.double, k=cython.double)
cpdef tuple euler_rates_from_body(double phi, double theta, double p, double q, double r)

@cython.locals(phi=cython.double, theta=cython.double, dphi=cython.double, dth=cython.double, dpsi=cython.double,
               sphi=cython.double, cphi=cython.double, sth=cython.double, cth=cython.double)
cpdef tuple body_rates(x, c)
