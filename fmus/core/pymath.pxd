# Python's `math` on C doubles, for the compiled laws (fmus/fmi/law_compiler.py).
#
# A module whose .pxd says `from <package> cimport pymath as math` and whose .py says `import math` calls these
# for math.sin(x) & co. on C doubles: the same libm call as CPython's math module (gcc may not fold, fuse or
# replace it: -fno-builtin-<f>), and the same exceptions (CPython 3.11 Modules/mathmodule.c, math_1 and
# math_2: a NaN from a non-NaN argument is ValueError "math domain error"; an infinity from a finite one is
# OverflowError "math range error" for the functions that can overflow, ValueError otherwise). Every other
# name (math.pi, math.floor, math.radians, ...) is the Python module's own attribute.

from libc cimport math as libm


cdef inline double _checked(double x, double r, bint can_overflow) except? -1.0:
    if libm.isnan(r) and not libm.isnan(x):
        raise ValueError("math domain error")
    if libm.isinf(r) and libm.isfinite(x):
        if can_overflow:
            raise OverflowError("math range error")
        raise ValueError("math domain error")
    return r


cdef inline double sin(double x) except? -1.0:
    return _checked(x, libm.sin(x), False)


cdef inline double cos(double x) except? -1.0:
    return _checked(x, libm.cos(x), False)


cdef inline double tan(double x) except? -1.0:
    return _checked(x, libm.tan(x), False)


cdef inline double asin(double x) except? -1.0:
    return _checked(x, libm.asin(x), False)


cdef inline double sqrt(double x) except? -1.0:
    return _checked(x, libm.sqrt(x), False)


cdef inline double tanh(double x) except? -1.0:
    return _checked(x, libm.tanh(x), False)


cdef inline double exp(double x) except? -1.0:
    return _checked(x, libm.exp(x), True)


cdef inline double expm1(double x) except? -1.0:
    return _checked(x, libm.expm1(x), True)


cdef inline double log(double x) except? -1.0:
    # math.log of a float: m_log's special values are libm's (log(0) = -inf, log(x < 0) = nan), then math_1's
    # checks without overflow: ValueError for 0 and the negatives
    return _checked(x, libm.log(x), False)


cdef inline double erf(double x) noexcept:
    return libm.erf(x)  # math_1a: no check


cdef inline double copysign(double x, double y) noexcept:
    return libm.copysign(x, y)


cdef inline bint isfinite(double x) noexcept:
    return libm.isfinite(x)


cdef inline double _two_argument(double x, double y, double r) except? -1.0:
    # math_2: a NaN from non-NaN arguments is a domain error, an infinity from finite ones a range error
    if libm.isnan(r):
        if not libm.isnan(x) and not libm.isnan(y):
            raise ValueError("math domain error")
    elif libm.isinf(r) and libm.isfinite(x) and libm.isfinite(y):
        raise OverflowError("math range error")
    return r


cdef inline double atan2(double y, double x) except? -1.0:
    # m_atan2: C99 Annex F's special values, which CPython spells out
    cdef double r
    if libm.isnan(x) or libm.isnan(y):
        r = libm.NAN
    elif libm.isinf(y):
        if libm.isinf(x):
            r = libm.copysign(0.25 * libm.M_PI if libm.copysign(1.0, x) == 1.0 else 0.75 * libm.M_PI, y)
        else:
            r = libm.copysign(0.5 * libm.M_PI, y)
    elif libm.isinf(x) or y == 0.0:
        r = libm.copysign(0.0 if libm.copysign(1.0, x) == 1.0 else libm.M_PI, y)
    else:
        r = libm.atan2(y, x)
    return _two_argument(y, x, r)


cdef inline double remainder(double x, double y) except? -1.0:
    # m_remainder, exactly: IEEE 754's remainder
    cdef double absx, absy, c, m, r
    if libm.isfinite(x) and libm.isfinite(y):
        if y == 0.0:
            r = libm.NAN
        else:
            absx = libm.fabs(x)
            absy = libm.fabs(y)
            m = libm.fmod(absx, absy)
            c = absy - m
            if m < c:
                r = m
            elif m > c:
                r = -c
            else:
                r = m - 2.0 * libm.fmod(0.5 * (absx - m), absy)
            r = libm.copysign(1.0, x) * r
    elif libm.isnan(x):
        r = x
    elif libm.isnan(y):
        r = y
    elif libm.isinf(x):
        r = libm.NAN
    else:
        r = x
    return _two_argument(x, y, r)
