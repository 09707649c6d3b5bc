"""The execution order of a bound system, from the FMUs' declared output dependencies: stages that set
inputs and read outputs in the order of the direct-feedthrough graph; algebraic loops are refused."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import AlgebraicLoopError
from ..ssp.model import Connection
from .system import System


@dataclass
class Stage:
    """At one stage, set `inputs` of `component` from their sources, then read `outputs`."""

    component: str
    inputs: list[Connection]
    outputs: list[str]


def _tarjan(nodes: list[tuple], edges: dict[tuple, list[tuple]]) -> list[list[tuple]]:
    index: dict[tuple, int] = {}
    low: dict[tuple, int] = {}
    on_stack: set[tuple] = set()
    stack: list[tuple] = []
    sccs: list[list[tuple]] = []
    counter = [0]

    def visit(v: tuple) -> None:  # recursion depth is bounded by the number of variables
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            sccs.append(scc)

    for v in nodes:
        if v not in index:
            visit(v)
    return sccs


def schedule(bound: System, needed_outputs: dict[str, list[str]]) -> list[Stage]:
    """Stages that propagate outputs to inputs in the order of the direct-feedthrough graph.

    Nodes are output variables (those connected or `needed`) and connected inputs; edges run from an
    output to the inputs it feeds and from an input to the outputs of the same FMU that depend on it.
    A cycle is an algebraic loop and is reported with its variables.
    """
    structure = bound.structure
    incoming: dict[tuple[str, str], Connection] = {(c.end_element, c.end_connector): c for c in structure.connections}
    wanted: dict[str, set[str]] = {name: set(needed_outputs.get(name, ())) for name in structure.components}
    for c in structure.connections:
        wanted[c.start_element].add(c.start_connector)
    nodes: list[tuple] = []
    edges: dict[tuple, list[tuple]] = {}
    for comp in structure.components:
        deps = bound.models[comp].output_dependencies
        for out in sorted(wanted[comp]):
            node = ("out", comp, out)
            nodes.append(node)
            for inp in deps.get(out, ()):
                if (comp, inp) in incoming:
                    edges.setdefault(("in", comp, inp), []).append(node)
    for (comp, inp), c in incoming.items():
        node = ("in", comp, inp)
        nodes.append(node)
        edges.setdefault(("out", c.start_element, c.start_connector), []).append(node)

    loops = [scc for scc in _tarjan(nodes, edges) if len(scc) > 1 or scc[0] in edges.get(scc[0], ())]
    if loops:
        described = []
        for scc in loops:
            names = sorted(f"{comp}.{var}" for _, comp, var in scc)
            comps = sorted({comp for _, comp, _ in scc})
            described.append(f"components {', '.join(comps)} through {', '.join(names)}")
        raise AlgebraicLoopError("algebraic loop (outputs that depend on themselves through direct feedthrough): "
                                 + "; ".join(described), file=structure.origin)

    # Kahn's algorithm, taking all ready nodes of one component at a time to batch FMI calls
    indegree = {n: 0 for n in nodes}
    for dsts in edges.values():
        for d in dsts:
            indegree[d] += 1
    ready = [n for n in nodes if indegree[n] == 0]
    stages: list[Stage] = []
    order = list(structure.components)
    while ready:
        comp = min((n[1] for n in ready), key=order.index)
        stage = Stage(comp, [], [])
        read_here: set[str] = set()
        taken = True
        while taken:  # all inputs of a stage are set before any of its outputs is read
            taken = False
            for n in sorted(n for n in ready if n[1] == comp):
                if n[0] == "in":
                    c = incoming[(comp, n[2])]
                    if c.start_element == comp and c.start_connector in read_here:
                        continue  # fed by an output read in this very stage: next stage
                    stage.inputs.append(c)
                else:
                    stage.outputs.append(n[2])
                    read_here.add(n[2])
                ready.remove(n)
                taken = True
                for d in edges.get(n, ()):
                    indegree[d] -= 1
                    if indegree[d] == 0:
                        ready.append(d)
        stages.append(stage)
    return _defer_inputs(stages)


def _defer_inputs(stages: list[Stage]) -> list[Stage]:
    """Set inputs as late as possible: with the next read of the same component, else once at the end.

    Valid because an input only affects its own component's outputs, and every source value is
    final once read. This turns one setReal per ready source into one per component and stage.
    """
    pending: dict[str, list[Connection]] = {}
    result: list[Stage] = []
    for stage in stages:
        pending.setdefault(stage.component, []).extend(stage.inputs)
        if stage.outputs:
            result.append(Stage(stage.component, pending.pop(stage.component), list(stage.outputs)))
    for comp, inputs in pending.items():
        if inputs:
            result.append(Stage(comp, inputs, []))
    return result
