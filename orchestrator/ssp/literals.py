"""One rule for the literals of every input: .ssv values, `--set` values, sweep (TOML) values, CSV cells.

`parse_literal` turns a text (or a TOML/Python value) into the value of an FMI type; `format_literal`
writes a value back so that `parse_literal` reads the same value (floats with repr: exact round trip).
Booleans are `true`/`false` or `1`/`0` (any case, surrounding blanks ignored) everywhere.
"""

from __future__ import annotations

import math
from typing import Union

Value = Union[float, int, bool, str]

TRUE = ("true", "1")
FALSE = ("false", "0")


class LiteralError(ValueError):
    """A literal that is not a value of the wanted type; `expected` says what was wanted."""

    def __init__(self, expected: str) -> None:
        self.expected = expected  # 'number', 'finite', 'integer', 'boolean', 'value'
        super().__init__(expected)


def parse_literal(type_: str, text: object) -> Value:
    """The value of FMI type `type_` (Real, Integer, Enumeration, Boolean, String) that `text` denotes.

    Parameters: `type_` the FMI/SSP type name; `text` a string, or a value already typed (TOML, Python).
    Returns: float, int, bool or str.
    Raises: LiteralError with `expected` = 'value' (None), 'number', 'finite', 'integer' or 'boolean'.
    """
    if text is None:
        raise LiteralError("value")
    if type_ == "Real":
        if isinstance(text, bool):
            raise LiteralError("number")
        try:
            value = float(text)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise LiteralError("number") from None
        if not math.isfinite(value):
            raise LiteralError("finite")
        return value
    if type_ in ("Integer", "Enumeration"):
        if isinstance(text, bool):
            return int(text)
        if isinstance(text, int):
            return text
        try:
            number = float(text)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise LiteralError("integer") from None
        if not math.isfinite(number) or number != int(number):
            raise LiteralError("integer")
        return int(number)
    if type_ == "Boolean":
        if isinstance(text, bool):
            return text
        if isinstance(text, (int, float)) and text in (0, 1):
            return bool(text)
        literal = str(text).strip().lower()
        if literal in TRUE:
            return True
        if literal in FALSE:
            return False
        raise LiteralError("boolean")
    return str(text)


def format_literal(value: object, type_: str | None = None) -> str:
    """The literal of `value` (as FMI type `type_`, else as its Python type) that parse_literal reads back.

    Booleans 'true'/'false', Integers in decimal, Reals with repr (shortest exact round trip).
    """
    if type_ == "Boolean" or (type_ is None and isinstance(value, bool)):
        return "true" if value else "false"
    if type_ in ("Integer", "Enumeration"):
        return str(int(value))  # type: ignore[call-overload]
    if type_ == "Real" or isinstance(value, float):
        return repr(float(value))  # type: ignore[arg-type]
    return str(value)
