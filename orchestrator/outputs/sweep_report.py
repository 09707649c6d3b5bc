"""The report of a sweep: report.md with figures (metric over the axes as lines, heatmaps, scatter plots).

Everything is computed from results.csv, so `quadcosim sweep SPEC --resume` with every case done
rewrites the report without running anything. Where a figure shows fewer axes than the sweep has,
each point is the mean over the cases that differ only in the other axes (and random samples); a
point with a failed case is marked with a red cross instead of a value: a diverging flight is not
an average.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from ..ssp.literals import format_literal
from ..studies.spec import SweepSpec

NAN = float("nan")


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return NAN


def default_figures(spec: SweepSpec) -> list[dict[str, Any]]:
    axes = [a.name for a in spec.axes]
    randoms = list(spec.random.distributions) if spec.random else []
    figures = []
    for metric in spec.metrics[:3]:
        if len(axes) >= 2:
            figures.append({"kind": "heatmap", "metric": metric, "x": axes[0], "y": axes[1]})
        elif axes:
            figures.append({"kind": "lines", "metric": metric, "x": axes[0]})
        elif randoms:
            figures.append({"kind": "scatter", "metric": metric, "x": randoms[0]})
    return figures


class Table:
    """The rows of results.csv with the metrics as floats and the axes' levels in the sweep's order."""

    def __init__(self, spec: SweepSpec, rows: list[dict[str, str]]) -> None:
        self.spec = spec
        self.rows: list[dict[str, Any]] = sorted(rows, key=lambda r: int(r["case"]))  # and each row's _ok
        self.levels = {a.name: [label for label, _ in a.levels] for a in spec.axes}
        for r in self.rows:
            r["_ok"] = r["status"] == "ok"

    def select(self, where: dict[str, Any]) -> list[dict]:
        return [r for r in self.rows if all(r.get(k) == _label(v) for k, v in where.items())]

    def value(self, rows: list[dict], metric: str) -> tuple[float, int, int]:
        """(mean over the ok rows or NaN if any failed, ok count, failed count)."""
        ok = [_float(r[metric]) for r in rows if r["_ok"]]
        failed = sum(1 for r in rows if not r["_ok"])
        if failed or not ok:
            return NAN, len(ok), failed
        return float(np.mean(ok)), len(ok), failed


def _label(value: Any) -> str:
    return format_literal(value)


def _metric_label(metric: str, fig: dict) -> str:
    unit = fig.get("unit")
    if unit:
        return f"{re.sub(r'_(rad|m|deg|s)$', '', metric)} [{unit}]"
    return metric


def _averaged_over(spec: SweepSpec, shown: list[str | None], where: dict) -> str:  # None: a figure's unset role
    others = [a.name for a in spec.axes if a.name not in shown and a.name not in where]
    if spec.random:
        others.append(f"{spec.random.samples} random samples")
    return ", ".join(others)


def _panels(fig: dict, table: Table) -> tuple[list, Any]:
    panels = table.levels[fig["panels"]] if fig.get("panels") else [None]
    n = len(panels)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    return panels, (rows, cols)


def lines_figure(fig: dict, table: Table, path: Path) -> str:
    metric, x = fig["metric"], fig["x"]
    scale = float(fig.get("scale", 1.0))
    where = dict(fig.get("where", {}))
    series = table.levels[fig["series"]] if fig.get("series") else [None]
    panels, (nr, nc) = _panels(fig, table)
    xs = table.levels[x]
    f = Figure(figsize=(4.2 * nc + 1.2, 3.4 * nr + 0.6))
    axes = f.subplots(nr, nc, sharey=True, squeeze=False)
    crosses = False
    for k, panel in enumerate(panels):
        ax = axes[k // nc, k % nc]
        for s in series:
            ys = []
            bad = []
            for i, level in enumerate(xs):
                sel = dict(where, **{x: level})
                if s is not None:
                    sel[fig["series"]] = s
                if panel is not None:
                    sel[fig["panels"]] = panel
                v, _, failed = table.value(table.select(sel), metric)
                ys.append(v * scale)
                if failed:
                    bad.append(i)
            line, = ax.plot(range(len(xs)), ys, marker="o", ms=4, lw=1.2, label=s if s is not None else metric)
            if bad:
                crosses = True
                ax.plot(bad, [0] * len(bad), "x", color="red", ms=8, mew=2, transform=ax.get_xaxis_transform())
        ax.set_xticks(range(len(xs)), xs, rotation=20 if max(map(len, xs)) > 6 else 0)
        ax.set_xlabel(x)
        if panel is not None:
            ax.set_title(f"{fig['panels']} = {panel}", fontsize=10)
        if fig.get("log"):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if k % nc == 0:
            ax.set_ylabel(_metric_label(metric, fig))
    for k in range(len(panels), nr * nc):
        axes[k // nc, k % nc].set_visible(False)
    if fig.get("series"):
        axes[0, 0].legend(title=fig["series"], fontsize=8, title_fontsize=8)
    f.suptitle(fig.get("title", f"{metric} over {x}"), fontsize=11)
    f.tight_layout()
    f.savefig(path, dpi=110)
    notes = []
    avg = _averaged_over(table.spec, [x, fig.get("series"), fig.get("panels")], where)
    if avg:
        notes.append(f"each point is the mean over {avg}")
    if where:
        notes.append("only " + ", ".join(f"{k} = {v}" for k, v in where.items()))
    if crosses:
        notes.append("a red cross marks a point where a case failed (see the table)")
    return "; ".join(notes)


def heatmap_figure(fig: dict, table: Table, path: Path) -> str:
    metric, x, y = fig["metric"], fig["x"], fig["y"]
    scale = float(fig.get("scale", 1.0))
    where = dict(fig.get("where", {}))
    panels, (nr, nc) = _panels(fig, table)
    xs, ys = table.levels[x], table.levels[y]
    grids = []
    for panel in panels:
        grid = np.full((len(ys), len(xs)), NAN)
        failed = np.zeros_like(grid, dtype=bool)
        for i, yl in enumerate(ys):
            for j, xl in enumerate(xs):
                sel = dict(where, **{x: xl, y: yl})
                if panel is not None:
                    sel[fig["panels"]] = panel
                v, _, n_failed = table.value(table.select(sel), metric)
                grid[i, j] = v * scale
                failed[i, j] = n_failed > 0
        grids.append((grid, failed))
    finite = np.concatenate([g[np.isfinite(g)] for g, _ in grids]) if grids else np.array([])
    positive = bool(finite.size) and bool(np.all(finite > 0))
    wide = positive and finite.max() > 100 * finite.min()
    use_log = positive and bool(fig.get("log", wide))  # by default log colours when the values span decades
    if finite.size:
        norm = LogNorm(finite.min(), finite.max()) if use_log else Normalize(finite.min(), finite.max())
    else:
        norm = Normalize(0, 1)
    f = Figure(figsize=(0.9 * len(xs) * nc + 2.6, 0.55 * len(ys) * nr + 2.0))
    axes = f.subplots(nr, nc, squeeze=False)
    image = None
    for k, (panel, (grid, failed)) in enumerate(zip(panels, grids)):
        ax = axes[k // nc, k % nc]
        image = ax.imshow(np.ma.masked_invalid(grid), norm=norm, cmap="viridis", aspect="auto", origin="lower")
        for i in range(len(ys)):
            for j in range(len(xs)):
                if failed[i, j]:
                    text, color = "failed", "red"
                elif np.isfinite(grid[i, j]):
                    text = f"{grid[i, j]:.3g}"
                    color = "white" if norm(grid[i, j]) < 0.5 else "black"
                else:
                    text, color = "", "black"
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
        ax.set_xticks(range(len(xs)), xs, rotation=20 if max(map(len, xs)) > 6 else 0)
        ax.set_yticks(range(len(ys)), ys)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        if panel is not None:
            ax.set_title(f"{fig['panels']} = {panel}", fontsize=10)
    for k in range(len(panels), nr * nc):
        axes[k // nc, k % nc].set_visible(False)
    if image is not None:
        f.colorbar(image, ax=axes.ravel().tolist(), label=_metric_label(metric, fig))
    f.suptitle(fig.get("title", f"{metric} over {x} and {y}"), fontsize=11)
    f.savefig(path, dpi=110, bbox_inches="tight")
    notes = []
    avg = _averaged_over(table.spec, [x, y, fig.get("panels")], where)
    if avg:
        notes.append(f"each cell is the mean over {avg}")
    if where:
        notes.append("only " + ", ".join(f"{k} = {v}" for k, v in where.items()))
    return "; ".join(notes)


def scatter_figure(fig: dict, table: Table, path: Path) -> str:
    metric, x = fig["metric"], fig["x"]
    scale = float(fig.get("scale", 1.0))
    rows = table.select(dict(fig.get("where", {})))
    series = table.levels[fig["series"]] if fig.get("series") else [None]
    f = Figure(figsize=(6.4, 4.4))
    ax = f.subplots()
    for s in series:
        sel = [r for r in rows if s is None or r[fig["series"]] == s]
        ok = [r for r in sel if r["_ok"]]
        ax.plot([_float(r[x]) for r in ok], [_float(r[metric]) * scale for r in ok], "o", ms=4,
                label=s if s is not None else None)
        bad = [r for r in sel if not r["_ok"]]
        if bad:
            ax.plot([_float(r[x]) for r in bad], [0] * len(bad), "x", color="red", ms=8, mew=2,
                    transform=ax.get_xaxis_transform())
    ax.set(xlabel=x, ylabel=_metric_label(metric, fig), title=fig.get("title", f"{metric} over {x}"))
    if fig.get("log"):
        ax.set_yscale("log")
    if fig.get("series"):
        ax.legend(title=fig["series"], fontsize=8)
    ax.grid(alpha=0.3)
    f.tight_layout()
    f.savefig(path, dpi=110)
    return "one point per case; red crosses on the axis are failed cases"


DRAW = {"lines": lines_figure, "heatmap": heatmap_figure, "scatter": scatter_figure}


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower()[:60]


def _shown(path: Path) -> str:
    try:
        return os.path.relpath(path)
    except ValueError:
        return str(path)


def _fmt(text: str) -> str:
    v = _float(text)
    return text if not math.isfinite(v) and text else (f"{v:.4g}" if math.isfinite(v) else "")


def write_report(spec: SweepSpec, rows: list[dict[str, str]], out_dir: Path, meta: dict) -> Path:
    """out_dir/report.md and its figures, from the rows of results.csv."""
    out_dir = Path(out_dir)
    table = Table(spec, [dict(r) for r in rows])
    ok = sum(1 for r in table.rows if r["_ok"])
    failed = len(table.rows) - ok
    total = meta.get("cases", len(table.rows))
    lines = [f"# {spec.title}", ""]
    if spec.description:
        lines += [spec.description, ""]
    settings = meta.get("settings", {})
    stop = settings.get("stop_time")
    step = settings.get("step")
    runs = meta.get("runs", [])
    lines += ["| | |", "|---|---|",
              f"| sweep file | `{_shown(spec.path)}` |",
              f"| system | `{_shown(spec.system)}` |",
              f"| run settings | stop time {'the system' + chr(39) + 's' if stop is None else f'{stop:g} s'}, "
              f"step {'the system' + chr(39) + 's' if step is None else f'{step:g} s'}, algorithm "
              f"{settings.get('algorithm', 'ordered')} |",
              f"| cases | {len(table.rows)} of {total} in `results.csv`: {ok} ok, {failed} failed |"]
    for run in runs:
        how = ("in one process" if run.get("serial") else
               f"on the Dask cluster at {run['scheduler']}" if run.get("scheduler") else
               f"on a local Dask cluster of {run.get('workers')} workers")
        command = f"`{run['command']}`, " if run.get("command") else ""
        lines.append(f"| computed | {command}{run['cases']} cases in {run['wall_s']:.0f} s wall {how} |")
    lines.append("")

    figures = spec.figures or default_figures(spec)
    if figures and table.rows:
        lines += ["## Figures", ""]
        for i, fig in enumerate(figures, 1):
            kind = fig.get("kind", "lines")
            name = fig.get("file") or f"fig{i}_{_slug(kind + '_' + fig['metric'] + '_' + fig['x'])}.png"
            caption = DRAW[kind](dict(fig, kind=kind), table, out_dir / name)
            title = fig.get("title", f"{fig['metric']} over {fig['x']}" + (f" and {fig['y']}" if kind == "heatmap" else ""))
            lines += [f"### {title}", "", f"![{title}]({name})", ""]
            if caption:
                lines += [caption[0].upper() + caption[1:] + ".", ""]

    labels = spec.label_columns
    metrics = spec.table_metrics
    lines += ["## Results", "", f"Metrics: {', '.join(f'`{m}`' for m in metrics)} "
              f"(all {len(spec.metrics)} collected metrics are in `results.csv`).", "",
              "| case | " + " | ".join(labels + metrics) + " | status |",
              "|" + "---|" * (len(labels) + len(metrics) + 2)]
    for r in table.rows:
        cells = [r["case"]] + [_fmt(r[c]) if spec.random and c in spec.random.distributions else r[c] for c in labels]
        cells += [_fmt(r[m]) if r["_ok"] else "" for m in metrics] + [r["status"]]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    bad = [r for r in table.rows if not r["_ok"]]
    if bad:
        lines += ["## Failed cases", ""]
        for r in bad:
            where = ", ".join(f"{c} = {r[c]}" for c in labels)
            lines.append(f"* case {r['case']} ({where}): {r['message']}")
        lines.append("")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
