"""docs/blocks.md: one interface table per block, generated from the blocks' declarations.

    python -m fmus.interface_doc docs/blocks.md
"""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

from .blocks import BLOCKS, block_class
from .fmi.build import interface_rows

HEADER = """# Block interfaces

The interface contract of every block: swap in your own FMU by giving it inputs and outputs of these
names, types and units (and declaring its output dependencies in ModelStructure), then point the
component's `source` in the .ssd at it. SI units throughout; angles in rad; z points up.
Generated from the blocks' declarations by `python -m fmus.interface_doc docs/blocks.md`.

Runtime requirement of every FMU: a host process with a Python 3 interpreter (pythonfmu executes the
block's Python code in the importing process); the blocks need nothing beyond the standard library.

Every block is built twice from the same declarations: as an FMI 2.0 FMU (`build/fmus/`, the types below) and
as an FMI 3.0 FMU (`build/fmus3/`: Real is Float64, Integer is Int32, Boolean stays; the same names, units,
value references and dependencies, plus FMI 3.0's independent variable `time`).
"""


def _escape(cell: str) -> str:
    return cell.replace("|", "\\|")


def block_table(name: str) -> str:
    cls = block_class(name)
    doc = inspect.cleandoc(cls.__doc__ or "")
    lines = [f"## {name}", "", doc, "",
             "| name | causality | type | unit | start | depends on | description |",
             "|---|---|---|---|---|---|---|"]
    deps = {v.name: v.depends_on for v in cls.VARIABLES}
    order = {"input": 0, "output": 1, "parameter": 2}
    rows = sorted(interface_rows(cls), key=lambda r: order[r[1]])
    for n, causality, kind, unit, start, description in rows:
        depends = ", ".join(deps[n]) if causality == "output" else ""
        if causality == "output" and not depends:
            depends = "(none)"
        lines.append(f"| `{n}` | {causality} | {kind} | {unit} | {start} | {_escape(depends)} | {_escape(description)} |")
    return "\n".join(lines) + "\n"


def document() -> str:
    return HEADER + "\n" + "\n".join(block_table(name) for name in BLOCKS)


if __name__ == "__main__":
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/blocks.md")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(document(), encoding="utf-8")
    print(target)
