"""Property: whatever is done to a valid .ssd or .ssv (attributes and elements deleted, renamed, duplicated,
values changed, text truncated, garbage inserted), reading and validating it raises only the project's
own errors (QuadcosimError and its subclasses), never another exception, and `validate` never raises.

No FMU is instantiated: reading, binding to the model descriptions and scheduling are enough to reach
every check of the input.
"""

from __future__ import annotations

import copy
import shutil
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from orchestrator.errors import QuadcosimError
from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.ssp.reader import read_system
from orchestrator.engine.system import load_system as load
from orchestrator.engine.validate import problems_of

from .conftest import REPO
from .helpers import edited_copy

TRICKY_VALUES = ["", " ", "0", "-1", "1e400", "nan", "inf", "-inf", "1.5", "true", "x", "Plant", "Plant.x",
                 "../x", "/etc/passwd", "input", "output", "parameter", "Real", "m", "rad", "1/s", "\u00e9\u00e8",
                 "a" * 300, "0x10", "1,5", "Reference", "AttitudeController"]

mutation = st.tuples(
    st.sampled_from(["delete attribute", "rename attribute", "set attribute", "delete element", "duplicate element",
                     "rename element", "move element", "truncate", "insert garbage"]),
    st.integers(min_value=0, max_value=10**6),  # which element / attribute / position
    st.integers(min_value=0, max_value=10**6),
    st.one_of(st.sampled_from(TRICKY_VALUES), st.text(max_size=20)),
)


def mutate(data: bytes, mutations: list[tuple[str, int, int, str]]) -> bytes:
    """Apply the mutations in order; the tree ones while the text still parses, then the text ones."""
    for kind, i, j, value in mutations:
        if kind in ("truncate", "insert garbage"):
            cut = i % (len(data) + 1)
            garbage = value.encode("utf-8", "replace") or b"<"
            data = data[:cut] if kind == "truncate" else data[:cut] + garbage + data[cut:]
            continue
        try:
            root = etree.fromstring(data)
        except etree.XMLSyntaxError:
            continue
        elements = [e for e in root.iter() if isinstance(e.tag, str)]
        element = elements[i % len(elements)]
        names = list(element.attrib)
        if kind == "delete attribute" and names:
            del element.attrib[names[j % len(names)]]
        elif kind == "rename attribute" and names:
            old = names[j % len(names)]
            new = "a" + "".join(ch for ch in value if ch.isascii() and ch.isalnum())  # a valid XML name
            text = element.attrib.pop(old)
            element.set(new, text)
        elif kind == "set attribute":
            name = names[j % len(names)] if names else "name"
            element.set(name, "".join(ch for ch in value if ch.isprintable() and ch != "\x7f"))
        elif kind == "delete element" and element is not root:
            element.getparent().remove(element)
        elif kind == "duplicate element" and element is not root:
            element.addnext(copy.deepcopy(element))
        elif kind == "rename element":
            qname = etree.QName(element)
            local = "E" + "".join(ch for ch in value if ch.isascii() and ch.isalnum())
            element.tag = f"{{{qname.namespace}}}{local}" if qname.namespace else local
        elif kind == "move element" and element is not root:
            target = elements[j % len(elements)]
            if element not in target.iterancestors() and target is not element:
                element.getparent().remove(element)
                target.append(element)
        data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    return data


_ORIGINALS: dict[str, bytes] = {}


def originals() -> dict[str, bytes]:
    """The default .ssd (with absolute references) and its .ssv files, as bytes."""
    if not _ORIGINALS:
        folder = Path(tempfile.mkdtemp(prefix="quadcosim-fuzz-originals-"))
        try:
            _ORIGINALS["SystemStructure.ssd"] = edited_copy(folder, lambda root: None).read_bytes()
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        for ssv in sorted((REPO / "ssp" / "parameters").glob("*.ssv")):
            _ORIGINALS[ssv.name] = ssv.read_bytes()
    return _ORIGINALS


def write_system(folder: Path) -> Path:
    """The system's files in `folder`, the .ssd naming the .ssv files there."""
    for name, data in originals().items():
        (folder / name).write_bytes(data)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    for name in originals():
        text = text.replace(str(REPO / "ssp" / "parameters" / name), str(folder / name))
    ssd.write_text(text)
    return ssd


FUZZ = settings(max_examples=150, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(target=st.sampled_from(["SystemStructure.ssd", "Plant.ssv", "AttitudeController.ssv"]),
       mutations=st.lists(mutation, min_size=1, max_size=4))
def test_reading_a_mutated_file_raises_only_project_errors(built, target, mutations):
    folder = Path(tempfile.mkdtemp(prefix="quadcosim-fuzz-"))
    try:
        ssd = write_system(folder)
        mutated = folder / target
        mutated.write_bytes(mutate(mutated.read_bytes(), mutations))
        try:
            read_system(ssd, folder / "work")
        except QuadcosimError as error:
            assert str(error)  # a message, never an empty one
    finally:
        shutil.rmtree(folder, ignore_errors=True)


BIND = settings(max_examples=12, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
tree_mutation = mutation.filter(lambda m: m[0] not in ("truncate", "insert garbage"))


@BIND
@given(mutations=st.lists(tree_mutation, min_size=1, max_size=3))
def test_validating_and_binding_a_mutated_ssd_raises_only_project_errors(built, mutations):
    """Mutations that keep the XML readable reach the checks against the FMUs and the scheduler."""
    folder = Path(tempfile.mkdtemp(prefix="quadcosim-fuzz-"))
    try:
        ssd = write_system(folder)
        ssd.write_bytes(mutate(ssd.read_bytes(), mutations))
        problems = problems_of(ssd)
        assert all(isinstance(p, str) and p for p in problems)
        try:
            bound = load(ssd, folder / "work")
        except QuadcosimError as error:
            assert problems, f"run refuses what validate passes: {error}"
            return
        with bound:
            try:
                Simulation(bound, RunSettings(stop_time=0.01))
            except QuadcosimError as error:  # a value of the experiment (the step, the times): still ours
                assert str(error)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
