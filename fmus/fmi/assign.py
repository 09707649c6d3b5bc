"""The blocks' bulk store: a run of values into the instance's attributes, on the step path of every block.

`Block.set_real` stores the inputs the master sets and `Block.write` the outputs a law returns, every
communication step. As `self.__dict__.update(zip(names, values))` that costs CPython about 550 instructions per
value (the pairs zip makes and the dictionary's generic merge); this loop, compiled (`assign.pxd`, by
fmus/fmi/law_compiler.py like the laws), stores each value with one dictionary insertion, about 250. The `.py`
runs where the compiled module cannot, with the same effect.
"""

from __future__ import annotations

from typing import Any, Sequence


def assign(target: dict, names: tuple[str, ...], values: Sequence[Any]) -> None:
    """target[names[i]] = values[i] for every i, in order.

    Parameters: `target`, the dictionary (a block's `__dict__`); `names`, a tuple of keys; `values`, a sequence
    (a list, a tuple or a NamedTuple) at least as long as `names`.
    Raises: IndexError if `values` is shorter than `names`.
    """
    items = tuple(values)  # a tuple already is itself; a NamedTuple or a list is copied once, then indexed fast
    for i in range(len(names)):
        target[names[i]] = items[i]
