"""`quadcosim diagram`: the wiring of an .ssd/.ssp as a block diagram, in the style of the paper's Fig. 3.

Components are boxes (name, FMU, connected inputs on the left, outputs on the right), laid out in
columns by signal flow; connections between two components are bundled into one labelled arrow.
Feedback (out of blocks whose outputs do not feed through, like the plant) runs below the boxes.
"""

from __future__ import annotations

import textwrap
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

from ..engine.system import bind
from ..errors import InputError, ProblemList, SspError
from ..ssp.model import SystemStructure
from ..ssp.reader import SsdReader
from ..workfolder import WorkFolder


def _feedthrough_components(system: SystemStructure, work: Path) -> set[str]:
    """Components with at least one output that depends on an input (from the FMUs if they load)."""
    bound = bind(system, work, ProblemList())
    result = set()
    for name, model in bound.models.items():
        if any(model.output_dependencies.values()):
            result.add(name)
    unknown = set(system.components) - set(bound.models)
    return result | unknown  # without an FMU, assume feedthrough


def layout(system: SystemStructure, feedthrough: set[str]) -> tuple[dict[str, int], set[tuple[str, str]]]:
    """Column of each component and the set of feedback (back) edges."""
    names = list(system.components)
    edges = {(c.start_element, c.end_element) for c in system.connections if c.start_element != c.end_element}
    forward = {e for e in edges if e[0] in feedthrough}
    # edges out of non-feedthrough blocks (plants) are forward only if they close no cycle
    for e in sorted(edges - forward):
        trial = forward | {e}
        if not _has_cycle(names, trial):
            forward = trial
    # anything still cyclic (loops of feedthrough blocks): keep DFS-forward edges only
    while _has_cycle(names, forward):
        forward = _drop_back_edges(names, forward)
    rank = {n: 0 for n in names}
    for _ in names:  # longest path by relaxation (graph is acyclic)
        for a, b in forward:
            rank[b] = max(rank[b], rank[a] + 1)
    return rank, edges - forward


def _has_cycle(names: list[str], edges: set[tuple[str, str]]) -> bool:
    succ = defaultdict(list)
    for a, b in edges:
        succ[a].append(b)
    state: dict[str, int] = {}

    def visit(n: str) -> bool:
        state[n] = 1
        for m in succ[n]:
            if state.get(m) == 1 or (m not in state and visit(m)):
                return True
        state[n] = 2
        return False

    return any(n not in state and visit(n) for n in names)


def _drop_back_edges(names: list[str], edges: set[tuple[str, str]]) -> set[tuple[str, str]]:
    succ = defaultdict(list)
    for a, b in sorted(edges):
        succ[a].append(b)
    state: dict[str, int] = {}
    back = set()

    def visit(n: str) -> None:
        state[n] = 1
        for m in succ[n]:
            if state.get(m) == 1:
                back.add((n, m))
            elif m not in state:
                visit(m)
        state[n] = 2

    for n in names:
        if n not in state:
            visit(n)
    return edges - back


def _label(signals: list[str], width: int = 26) -> str:
    text = ", ".join(_common_suffix(signals))
    return "\n".join(textwrap.wrap(text, width)) or ""


def _common_suffix(signals: list[str]) -> list[str]:
    """'x>x_true', 'y>y_true' -> 'x, y (→*_true)': a bundle that renames every signal by one suffix."""
    pairs = [s.split(">", 1) for s in signals]
    if len(pairs) < 2 or any(len(p) != 2 for p in pairs):
        return signals
    suffixes = {end[len(start):] for start, end in pairs if end.startswith(start)}
    if len(suffixes) != 1 or not all(end.startswith(start) for start, end in pairs):
        return signals
    names = [start for start, _ in pairs]
    return names[:-1] + [f"{names[-1]} (\u2192*{suffixes.pop()})"]


@dataclass
class Wire:
    """One bundled connection as drawn: a polyline ending in an arrow head, and its label."""

    points: list[tuple[float, float]]
    color: str
    label: str
    label_at: tuple[float, float]
    label_va: str


@dataclass
class Geometry:
    """Where everything goes, in diagram units: boxes (x, top y, height; all box_w wide) and wires."""

    name: str
    n_columns: int
    column_w: float  # box and gap
    box_w: float
    boxes: dict[str, tuple[float, float, float]]
    inputs: dict[str, list[str]]
    outputs: dict[str, list[str]]
    sources: dict[str, str]
    wires: list[Wire]
    n_back: int
    n_skips: int
    below: float


def _box_below(name: str, pos: dict[str, tuple[float, float]], rank: dict[str, int]) -> bool:
    """Is there another box below `name` in its column?"""
    return any(rank[other] == rank[name] and y < pos[name][1] for other, (_, y) in pos.items())


def geometry(path: Path) -> Geometry:
    """Lay out the system of `path` (.ssd or .ssp): boxes in columns by signal flow, and the wires."""
    with WorkFolder("diagram") as work:
        reader = SsdReader(Path(path), work.path)
        system = reader.read()
        if system is None:
            raise SspError("; ".join(reader.problems))
        feedthrough = _feedthrough_components(system, work.path)
    rank, back = layout(system, feedthrough)

    inputs = defaultdict(list)
    outputs = defaultdict(list)
    bundles: dict[tuple[str, str], list[str]] = defaultdict(list)
    for c in system.connections:
        outputs[c.start_element].append(c.start_connector)
        inputs[c.end_element].append(c.end_connector)
        sig = c.start_connector if c.start_connector == c.end_connector else f"{c.start_connector}>{c.end_connector}"
        bundles[(c.start_element, c.end_element)].append(sig)

    columns = defaultdict(list)
    for name in system.components:
        columns[rank[name]].append(name)
    box_w, gap_x, gap_y = 3.2, 2.6, 1.2
    heights = {n: 1.2 + 0.22 * max(len(set(inputs[n])), len(set(outputs[n])), 1) for n in system.components}
    pos: dict[str, tuple[float, float]] = {}
    for col, names in columns.items():
        y = 0.0
        for n in names:
            pos[n] = (col * (box_w + gap_x), y)
            y -= heights[n] + gap_y
    lowest = min(y - heights[n] for n, (_, y) in pos.items())
    skips = sorted((a, b) for (a, b) in bundles if (a, b) not in back and rank[b] != rank[a] + 1)
    below = lowest - 0.8
    blue, orange = "#2b4c7e", "#b05a00"
    wires: list[Wire] = []
    for (a, b), signals in sorted(bundles.items()):
        (xa, ya), (xb, yb) = pos[a], pos[b]
        ha, hb = heights[a], heights[b]
        label = _label(signals)
        if (a, b) in back:
            index = sorted(back).index((a, b))
            lane = below - 0.9 * index
            side = 0.15 + 0.12 * index
            # below the boxes; a box with another one below it in its column is left or entered by its side
            if _box_below(a, pos, rank):
                pts = [(xa + box_w + 0.05, ya - ha / 2), (xa + box_w + side, ya - ha / 2), (xa + box_w + side, lane)]
            else:
                pts = [(xa + box_w / 2 + 0.3, ya - ha), (xa + box_w / 2 + 0.3, lane)]
            if _box_below(b, pos, rank):
                pts += [(xb - side, lane), (xb - side, yb - hb / 2), (xb - 0.05, yb - hb / 2)]
            else:
                pts += [(xb + box_w / 2 - 0.3, lane), (xb + box_w / 2 - 0.3, yb - hb)]
            bottom = [p for p in pts if p[1] == lane]
            wires.append(Wire(pts, orange, label, ((bottom[0][0] + bottom[-1][0]) / 2, lane - 0.12), "top"))
        elif rank[b] == rank[a] + 1:  # neighbouring columns: a straight arrow between the boxes
            start = (xa + box_w + 0.05, ya - ha / 2)
            end = (xb - 0.05, yb - hb / 2)
            wires.append(Wire([start, end], blue, label, ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2 + 0.12),
                              "bottom"))
        else:  # skipping columns: over the top of the boxes, one lane per arrow
            index = skips.index((a, b))
            lane = 0.7 + 0.75 * index
            side = 0.15 + 0.12 * index  # a box below another in its column is left and entered by its side
            if ya < 0.0:
                pts = [(xa + box_w + 0.05, ya - ha / 2), (xa + box_w + side, ya - ha / 2), (xa + box_w + side, lane)]
            else:
                pts = [(xa + box_w / 2 + 0.3, ya + 0.05), (xa + box_w / 2 + 0.3, lane)]
            if yb < 0.0:
                pts += [(xb - side, lane), (xb - side, yb - hb / 2), (xb - 0.05, yb - hb / 2)]
            else:
                pts += [(xb + box_w / 2 - 0.3, lane), (xb + box_w / 2 - 0.3, yb + 0.05)]
            top = [p for p in pts if p[1] == lane]
            wires.append(Wire(pts, blue, label, ((top[0][0] + top[-1][0]) / 2, lane + 0.08), "bottom"))
    boxes = {n: (x, y, heights[n]) for n, (x, y) in pos.items()}
    sources = {n: Path(system.components[n].source).name for n in system.components}
    return Geometry(system.name, max(columns) + 1, box_w + gap_x, box_w, boxes, inputs, outputs, sources, wires, len(back), len(skips), below)


def draw(path: Path, out: Path) -> Path:
    """Draw the system of `path` (.ssd or .ssp) to `out` (.svg or .png)."""
    out = Path(out)
    if out.suffix.lower() not in (".svg", ".png", ".pdf"):
        raise InputError(f"--out {out}: use a .svg, .png or .pdf file name")
    g = geometry(path)
    box_w = g.box_w
    fig_w = max(8.0, g.n_columns * g.column_w * 0.9)
    fig_h = max(4.0, (-(g.below + 0.8) + 3.0 + 0.9 * g.n_back + 0.75 * g.n_skips) * 0.9)
    fig = Figure(figsize=(fig_w, fig_h))
    ax = fig.subplots()
    ax.set_axis_off()

    for name, (x, y, h) in g.boxes.items():
        ax.add_patch(FancyBboxPatch((x, y - h), box_w, h, boxstyle="round,pad=0.05", fc="#eef3fb", ec="#2b4c7e", lw=1.4))
        ax.text(x + box_w / 2, y - 0.28, name, ha="center", va="center", fontsize=10, weight="bold")
        ax.text(x + box_w / 2, y - 0.58, g.sources[name], ha="center", va="center", fontsize=7, color="#555")
        for i, s in enumerate(sorted(set(g.inputs[name]), key=g.inputs[name].index)):
            ax.text(x + 0.08, y - 0.95 - 0.22 * i, s, ha="left", va="center", fontsize=6.5, color="#1b5e20")
        for i, s in enumerate(sorted(set(g.outputs[name]), key=g.outputs[name].index)):
            ax.text(x + box_w - 0.08, y - 0.95 - 0.22 * i, s, ha="right", va="center", fontsize=6.5, color="#8e2020")

    for w in g.wires:
        if len(w.points) > 2:
            ax.plot([p[0] for p in w.points[:-1]], [p[1] for p in w.points[:-1]], color=w.color, lw=1.1)
        ax.add_patch(FancyArrowPatch(w.points[-2], w.points[-1], arrowstyle="-|>", mutation_scale=12, color=w.color,
                                     lw=1.1))
        ax.text(*w.label_at, w.label, ha="center", va=w.label_va, fontsize=6.5, color=w.color)
    xs = [x for x, _, _ in g.boxes.values()]
    ax.set_xlim(min(xs) - 1.0, max(xs) + box_w + 1.0)
    ax.set_ylim(g.below - 0.9 * g.n_back - 0.8, 1.2 + 0.75 * g.n_skips)
    ax.set_title(f"{g.name}: {Path(path).name}", fontsize=11)
    out.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # labels stay text in SVG: searchable, smaller
        fig.savefig(out, bbox_inches="tight", dpi=130)
    return out
