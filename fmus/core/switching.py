"""The switching function sign(s) of the ISMC and its four continuous approximations (eq. 21-24, model §7).

Each approximation has a boundary-layer width w > 0 (the paper's phi or epsilon).
FIX 6: the linear branch of sat is |s/w| <= 1. FIX 7: tanh and erf are scaled by 1/w (w = 1 is the paper).
"""

from __future__ import annotations

import math
from typing import Callable

SIGN = 0
SAT = 1
QUASI = 2
TANH = 3
ERF = 4

#: the functions' names: the items of the ISMC FMU's Enumeration parameter `switching`, whose values are the codes
NAMES: dict[int, str] = {SIGN: "sign", SAT: "sat", QUASI: "quasi", TANH: "tanh", ERF: "erf"}
CODES: dict[str, int] = {name: code for code, name in NAMES.items()}
#: what each function is (the descriptions of those items)
DESCRIPTIONS: dict[int, str] = {SIGN: "sgn(s)", SAT: "eq. (21): s/w inside |s| <= w, sgn(s) outside",
                                QUASI: "eq. (22): s/(|s| + w)", TANH: "eq. (23): tanh(s/w)", ERF: "eq. (24): erf(s/w)"}


def sign(s: float, width: float = 0.0) -> float:
    """sgn(s), with sgn(0) = 0; the width is ignored."""
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


def sat(s: float, width: float) -> float:
    """Eq. (21): s/w inside the layer |s| <= w, sgn(s) outside."""
    return min(1.0, max(-1.0, s / width))


def quasi(s: float, width: float) -> float:
    """Eq. (22): quasi-sliding s/(|s| + eps)."""
    return s / (abs(s) + width)


def tanh(s: float, width: float) -> float:
    """Eq. (23): tanh(s/w)."""
    return math.tanh(s / width)


def erf(s: float, width: float) -> float:
    """Eq. (24): erf(s/w)."""
    return math.erf(s / width)


FUNCTIONS = {SIGN: sign, SAT: sat, QUASI: quasi, TANH: tanh, ERF: erf}


def switching_function(kind: int, s: float, width: float) -> float:
    """Evaluate the switching function with code `kind` (0 sign, 1 sat, 2 quasi, 3 tanh, 4 erf)."""
    return FUNCTIONS[kind](s, width)


def name_of(name_or_code: str | int) -> str:
    """'sat' for 'sat', ' SAT ' or 1; raises ValueError naming the valid choices."""
    return NAMES[code_of(name_or_code)]


def function_of(name_or_code: str | int) -> Callable[[float, float], float]:
    """The switching function sw(s, width) of a name or code; raises ValueError naming the valid choices."""
    return FUNCTIONS[code_of(name_or_code)]


def code_of(name_or_code: str | int) -> int:
    """Accept 'sat' or 1 alike; raise ValueError naming the valid choices."""
    if isinstance(name_or_code, int) and name_or_code in NAMES:
        return name_or_code
    key = str(name_or_code).strip().lower()
    if key in CODES:
        return CODES[key]
    if key.isdigit() and int(key) in NAMES:
        return int(key)
    raise ValueError(f"unknown switching function {name_or_code!r}: choose one of {', '.join(CODES)}")
