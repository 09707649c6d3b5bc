"""Small dense matrices as lists of rows, and the discrete algebraic Riccati equation, in plain Python.

The LQG block designs its default gains when its module is imported, and an FMU needs nothing beyond the
standard library: this module is what `scipy.linalg.solve_discrete_are` would otherwise do. The matrices are
a few states wide (an attitude axis), so clarity wins over speed. `tests/test_baselines.py` checks `dare`
against scipy.
"""

from __future__ import annotations

Matrix = list[list[float]]


def zeros(rows: int, columns: int) -> Matrix:
    return [[0.0] * columns for _ in range(rows)]


def identity(n: int) -> Matrix:
    m = zeros(n, n)
    for i in range(n):
        m[i][i] = 1.0
    return m


def diagonal(values: list[float]) -> Matrix:
    m = zeros(len(values), len(values))
    for i, v in enumerate(values):
        m[i][i] = v
    return m


def column(values: list[float]) -> Matrix:
    return [[v] for v in values]


def transpose(a: Matrix) -> Matrix:
    return [list(row) for row in zip(*a)]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """a b; raises ValueError when the inner dimensions differ."""
    if len(a[0]) != len(b):
        raise ValueError(f"cannot multiply a {len(a)}x{len(a[0])} by a {len(b)}x{len(b[0])} matrix")
    bt = transpose(b)
    return [[sum(x * y for x, y in zip(row, col)) for col in bt] for row in a]


def add(a: Matrix, b: Matrix) -> Matrix:
    return [[x + y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def subtract(a: Matrix, b: Matrix) -> Matrix:
    return [[x - y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def scale(a: Matrix, factor: float) -> Matrix:
    return [[factor * x for x in row] for row in a]


def inverse(a: Matrix) -> Matrix:
    """The inverse by Gauss-Jordan elimination with partial pivoting; raises ValueError if `a` is singular."""
    n = len(a)
    work = [list(map(float, row)) + unit for row, unit in zip(a, identity(n))]
    size = max(abs(x) for row in a for x in row) or 1.0
    for c in range(n):
        pivot = max(range(c, n), key=lambda r: abs(work[r][c]))
        if abs(work[pivot][c]) <= 1e-14 * size:
            raise ValueError("the matrix is singular")
        work[c], work[pivot] = work[pivot], work[c]
        p = work[c][c]
        work[c] = [x / p for x in work[c]]
        for r in range(n):
            if r != c and work[r][c] != 0.0:
                f = work[r][c]
                work[r] = [x - f * y for x, y in zip(work[r], work[c])]
    return [row[n:] for row in work]


def norm(a: Matrix) -> float:
    """The largest absolute entry."""
    return max(abs(x) for row in a for x in row)


def dare(a: Matrix, b: Matrix, q: Matrix, r: Matrix, tolerance: float = 1e-13, max_iterations: int = 100) -> Matrix:
    """X of the discrete algebraic Riccati equation X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q.

    By the structured doubling algorithm (Chu, Fan and Lin 2005), which converges quadratically when (A, B) is
    stabilisable and (A, Q) detectable: A0 = A, G0 = B R^-1 B', H0 = Q, W = I + G H,
    A <- A W^-1 A, G <- G + A W^-1 G A', H <- H + A' H W^-1 A; H tends to X.
    Raises ValueError when it does not converge (no stabilising solution) or R is singular.
    """
    n = len(a)
    ak, gk, hk = a, matmul(matmul(b, inverse(r)), transpose(b)), q
    for _ in range(max_iterations):
        w_inv = inverse(add(identity(n), matmul(gk, hk)))
        aw = matmul(ak, w_inv)
        h_next = add(hk, matmul(matmul(transpose(ak), hk), matmul(w_inv, ak)))
        g_next = add(gk, matmul(matmul(aw, gk), transpose(ak)))
        a_next = matmul(aw, ak)
        change = norm(subtract(h_next, hk))
        ak, gk, hk = a_next, g_next, h_next
        if change <= tolerance * max(norm(hk), 1e-300):
            return [[0.5 * (hk[i][j] + hk[j][i]) for j in range(n)] for i in range(n)]  # symmetric
    raise ValueError("the Riccati equation did not converge: is (A, B) stabilisable and (A, Q) detectable?")


def lqr_gain(a: Matrix, b: Matrix, q: Matrix, r: Matrix) -> Matrix:
    """K of the discrete LQR u = -K x minimising sum x'Qx + u'Ru: K = (R + B'XB)^-1 B'XA, X from `dare`."""
    x = dare(a, b, q, r)
    btx = matmul(transpose(b), x)
    return matmul(inverse(add(r, matmul(btx, b))), matmul(btx, a))


def kalman_gain(a: Matrix, c: Matrix, w: Matrix, v: Matrix) -> tuple[Matrix, Matrix]:
    """(L, P) of the steady-state Kalman filter of x[k+1] = A x + w, y = C x + v (cov(w) = W, cov(v) = V).

    P is the a-priori error covariance (the dual Riccati equation) and L = P C' (C P C' + V)^-1 the gain of the
    measurement update x[k|k] = x[k|k-1] + L (y[k] - C x[k|k-1]).
    """
    p = dare(transpose(a), transpose(c), w, v)
    pct = matmul(p, transpose(c))
    return matmul(pct, inverse(add(matmul(c, pct), v))), p
