"""Helpers shared by the tests: run a system in-process, and edit copies of the project's .ssd files."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
from lxml import etree

from orchestrator.master import CoSimulation, RunSettings
from orchestrator.ssd import NS
from orchestrator.system import load

from .conftest import REPO

SSD = f"{{{NS['ssd']}}}"


def simulate(path: Path, **settings) -> dict[str, np.ndarray]:
    """Run a system and return {column: array}, including 'time'."""
    with load(path) as bound:
        sim = CoSimulation(bound, RunSettings(**settings))
        try:
            sim.instantiate()
            return sim.run(None, keep=True).data
        finally:
            sim.close()


def simulate_zero_start(path: Path, **settings) -> dict[str, np.ndarray]:
    """A Jacobi run of our master that starts like fmpy's SSP runner: every connected input is set to 0.0
    after initialization, so the first step is taken on zero inputs. Returns the rows after that step
    (t = h, 2h, ...), as fmpy's runner records them."""
    with load(path) as bound:
        sim = CoSimulation(bound, RunSettings(algorithm="jacobi", **settings))

        def zero_inputs(sim: CoSimulation) -> None:
            for c in bound.structure.connections:
                sim.instances[c.end_element].set_value(bound.variable(c.end_element, c.end_connector), 0.0,
                                                       sim.start_time)

        try:
            sim.instantiate()
            data = sim.run(None, keep=True, after_initialize=zero_inputs).data
        finally:
            sim.close()
    return {name: values[1:] for name, values in data.items()}  # the start row is not kept


def edited_copy(tmp_path: Path, edit: Callable[[etree._Element], None], source: str = "SystemStructure.ssd",
                name: str = "edited.ssd") -> Path:
    """A copy of ssp/<source> in tmp_path, with absolute references, after `edit(root)`."""
    src = REPO / "ssp" / source
    tree = etree.parse(str(src))
    root = tree.getroot()
    for comp in root.iter(f"{SSD}Component"):
        comp.set("source", str((src.parent / comp.get("source")).resolve()))
    for b in root.iter(f"{SSD}ParameterBinding"):
        if b.get("source"):
            b.set("source", str((src.parent / b.get("source")).resolve()))
    edit(root)
    out = tmp_path / name
    tree.write(str(out), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return out


def connection(root: etree._Element, start: str, end: str) -> etree._Element:
    se, sc = start.split(".")
    ee, ec = end.split(".")
    for c in root.iter(f"{SSD}Connection"):
        if (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector")) == (se, sc, ee, ec):
            return c
    raise KeyError(f"{start} -> {end}")
