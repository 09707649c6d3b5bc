"""Reading SSP 1.0 files: an .ssd (or the SystemStructure.ssd of an .ssp) into a SystemStructure, and
.ssv parameter sets, with lxml, checked against the SSP XSDs. Every problem is collected, so that
`validate` can list all of them at once.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterator

from lxml import etree

from ..errors import ProblemList, QuadcosimError, SspError, did_you_mean
from ..workfolder import WorkFolder
from .literals import LiteralError, parse_literal
from .model import (BASE_UNITS, ISOLATION_ANNOTATION, NS, OSP_ANNOTATION, TYPES, Component, Connection, Connector,
                    Parameter, ParameterValue, SystemStructure, Unit)
from .safety import parse_xml, safe_extract
from .schema import xsd_problems

_SSV_EXPECTED = {"value": "have a value", "number": "be a number", "finite": "be finite",
                 "integer": "be an integer", "boolean": "be true or false"}


def exists(path: Path) -> bool:
    """Path.exists() that is False (not an OSError) for a name the file system cannot hold (too long)."""
    try:
        return path.exists()
    except OSError:
        return False


# ---- parsing helpers ---------------------------------------------------------------------------
def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _float(text: str | None, what: str, file: str, line: int | None) -> float:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SspError(f"{what} must be a number (got {text!r})", file=file, line=line) from None
    if not math.isfinite(value):
        raise SspError(f"{what} must be finite (got {text!r})", file=file, line=line)
    return value


def parse_value(type_: str, text: str | None, what: str, file: str, line: int | None) -> ParameterValue:
    """A typed parameter value from its XML literal (the rule of orchestrator.ssp.literals). An Enumeration
    is an item name (SSP 1.0) or its number; a name is resolved against the FMU's items when it is bound."""
    if type_ == "Enumeration" and text is not None and text.strip() and not text.strip().lstrip("+-").isdigit():
        return text.strip()
    try:
        return parse_literal(type_, text)
    except LiteralError as error:
        if error.expected == "value":
            raise SspError(f"{what} has no value", file=file, line=line) from None
        raise SspError(f"{what} must {_SSV_EXPECTED[error.expected]} (got {text!r})", file=file, line=line) from None


def _typed_child(element: etree._Element, prefix: str) -> tuple[str | None, etree._Element | None]:
    for t in TYPES:
        child = element.find(_q(prefix, t))
        if child is not None:
            return t, child
    return None, None


def read_ssv(source: Path | bytes, label: str, problems: ProblemList) -> list[Parameter]:
    """The parameters of an .ssv file (or of an inline ssv:ParameterSet given as bytes)."""
    try:
        tree = parse_xml(source, name=label)
    except QuadcosimError as error:
        problems.add(error)
        return []
    for p in xsd_problems(tree, "SystemStructureParameterValues.xsd", label):
        problems.add(p)
    return _parameter_set(tree.getroot(), label, problems)


def _parameter_set(root: etree._Element, label: str, problems: ProblemList) -> list[Parameter]:
    params = []
    for p in root.iterfind(f"{_q('ssv', 'Parameters')}/{_q('ssv', 'Parameter')}"):
        name = p.get("name")
        type_, child = _typed_child(p, "ssv")
        if name is None or type_ is None or child is None:  # type_ and child are None together
            problems.add(SspError("parameter without a name or a typed value", file=label, line=p.sourceline))
            continue
        try:
            value = parse_value(type_, child.get("value"), f"parameter {name!r}", label, child.sourceline)
        except SspError as error:
            problems.add(error)
            continue
        params.append(Parameter(name, type_, value, child.get("unit"), label, child.sourceline))
    return params


# ---- the reader --------------------------------------------------------------------------------
class SsdReader:
    """Reads an .ssd (or the SystemStructure.ssd of an .ssp) into a SystemStructure, collecting problems."""

    def __init__(self, origin: Path, work_dir: Path | None = None) -> None:
        """`work_dir`: a new or empty folder to extract an .ssp into (needed only for an .ssp)."""
        self.origin = Path(origin)
        self.work_dir = None if work_dir is None else Path(work_dir)
        self.problems = ProblemList()

    def _resolve_ssd(self) -> Path:
        origin = self.origin
        if not exists(origin):
            raise SspError("file not found", file=origin)
        if origin.is_dir():
            candidate = origin / "SystemStructure.ssd"
            if not exists(candidate):
                raise SspError("folder has no SystemStructure.ssd", file=origin)
            return candidate
        if origin.suffix.lower() == ".ssp":
            if self.work_dir is None:
                raise ValueError("SsdReader needs a work_dir to read an .ssp archive")
            extracted = safe_extract(origin, self.work_dir / "ssp")
            ssd = extracted / "SystemStructure.ssd"
            if not exists(ssd):
                raise SspError("archive has no SystemStructure.ssd at its root", file=origin)
            return ssd
        return origin

    def read(self) -> SystemStructure | None:
        """The system, or None when the file cannot be read at all (see `problems`)."""
        try:
            ssd_path = self._resolve_ssd()
            tree = parse_xml(ssd_path, name=self._label(ssd_path))
        except QuadcosimError as error:
            self.problems.add(error)
            return None
        label = self._label(ssd_path)
        for p in xsd_problems(tree, "SystemStructureDescription.xsd", label):
            self.problems.add(p)
        root = tree.getroot()
        if root.tag != _q("ssd", "SystemStructureDescription"):
            self.problems.add(SspError(f"root element is {root.tag!r}, not ssd:SystemStructureDescription",
                                       file=label, line=root.sourceline))
            return None
        system = root.find(_q("ssd", "System"))
        if system is None:
            self.problems.add(SspError("no ssd:System element", file=label))
            return None
        base = ssd_path.parent
        units = self._units(root, label)
        components = self._components(system, base, label)
        for binding in self._bindings(system, base, label):
            self._assign_system_parameter(binding, components, label)
        connections = list(self._connections(system, components, label))
        start, stop, step = self._experiment(root, label)
        return SystemStructure(
            name=root.get("name", ""), file=ssd_path, origin=self.origin, system_name=system.get("name", ""),
            components=components, connections=connections, units=units,
            start_time=start, stop_time=stop, step_size=step)

    def _label(self, path: Path) -> str:
        if self.origin.suffix.lower() == ".ssp" and self.work_dir is not None:
            try:
                return f"{self.origin}!/{path.relative_to(self.work_dir / 'ssp').as_posix()}"
            except ValueError:
                pass
        return str(path)

    def _units(self, root: etree._Element, label: str) -> dict[str, Unit]:
        units: dict[str, Unit] = {}
        for u in root.iterfind(f"{_q('ssd', 'Units')}/{_q('ssc', 'Unit')}"):
            base = u.find(_q("ssc", "BaseUnit"))
            attrs: etree._Attrib | dict[str, str] = base.attrib if base is not None else {}
            try:
                exps = tuple(int(attrs.get(k, "0")) for k in BASE_UNITS)
                factor = float(attrs.get("factor", "1"))
                offset = float(attrs.get("offset", "0"))
            except ValueError:
                self.problems.add(SspError(f"unit {u.get('name')!r} has a non-numeric BaseUnit", file=label, line=u.sourceline))
                continue
            if not (math.isfinite(factor) and math.isfinite(offset)) or factor == 0.0:
                self.problems.add(SspError(f"unit {u.get('name')!r}: the BaseUnit factor must be finite and non-zero "
                                           "and the offset finite", file=label, line=u.sourceline))
                continue
            name = u.get("name", "")  # required by the XSD, whose problems are reported
            units[name] = Unit(name, exps, factor, offset)
        return units

    def _components(self, system: etree._Element, base: Path, label: str) -> dict[str, Component]:
        components: dict[str, Component] = {}
        elements = system.find(_q("ssd", "Elements"))
        if elements is None:
            self.problems.add(SspError("the system has no ssd:Elements", file=label, line=system.sourceline))
            return components
        for el in elements:
            if not isinstance(el.tag, str):
                continue  # comments
            if el.tag != _q("ssd", "Component"):
                local = etree.QName(el).localname
                self.problems.add(SspError(f"element ssd:{local} is not supported (only FMU components in one system)",
                                           file=label, line=el.sourceline))
                continue
            name = el.get("name")
            if name is None:  # the XSD says so too; a nameless component cannot be connected or reported
                self.problems.add(SspError("a component without a name", file=label, line=el.sourceline))
                continue
            if name in components:
                self.problems.add(SspError(f"duplicate component name {name!r}", file=label, line=el.sourceline))
                continue
            kind = el.get("type", "application/x-fmu-sharedlibrary")
            if kind != "application/x-fmu-sharedlibrary":
                self.problems.add(SspError(f"component {name!r}: type {kind!r} is not supported (FMUs only)",
                                           file=label, line=el.sourceline))
            source = el.get("source", "")
            comp = Component(name=name, source=source, fmu_path=(base / source), line=el.sourceline)
            for c in el.iterfind(f"{_q('ssd', 'Connectors')}/{_q('ssd', 'Connector')}"):
                type_, child = _typed_child(c, "ssc")
                cname = c.get("name")
                if cname is None:
                    self.problems.add(SspError(f"component {name!r}: a connector without a name",
                                               file=label, line=c.sourceline))
                    continue
                if cname in comp.connectors:
                    self.problems.add(SspError(f"component {name!r}: duplicate connector {cname!r}",
                                               file=label, line=c.sourceline))
                comp.connectors[cname] = Connector(cname, c.get("kind"), type_,
                                                   child.get("unit") if child is not None else None, c.sourceline)
            for binding in self._bindings(el, base, label):
                comp.parameters.extend(binding)
            self._isolation(el, comp, label)
            components[name] = comp
        return components

    def _isolation(self, element: etree._Element, comp: Component, label: str) -> None:
        """The component's ISOLATION_ANNOTATION: isolate it, with the step timeout of an <Isolation stepTimeout=.../>."""
        for a in element.iterfind(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}"):
            if a.get("type") != ISOLATION_ANNOTATION:
                continue
            comp.isolate = True
            for child in a:
                if not isinstance(child.tag, str) or etree.QName(child).localname != "Isolation":
                    continue
                text = child.get("stepTimeout")
                if text is None:
                    continue
                try:
                    value = _float(text, "stepTimeout", label, child.sourceline)
                except SspError as error:
                    self.problems.add(error)
                    continue
                if value < 0.0:
                    self.problems.add(SspError(f"component {comp.name!r}: stepTimeout must be a number of seconds "
                                               f">= 0 (0: no limit), got {text!r}", file=label, line=child.sourceline))
                    continue
                comp.step_timeout = value

    def _bindings(self, element: etree._Element, base: Path, label: str) -> Iterator[list[Parameter]]:
        for b in element.iterfind(f"{_q('ssd', 'ParameterBindings')}/{_q('ssd', 'ParameterBinding')}"):
            if b.find(_q("ssd", "ParameterMapping")) is not None:
                self.problems.add(SspError("ParameterMapping is not supported", file=label, line=b.sourceline))
            prefix = b.get("prefix", "")
            source = b.get("source")
            if source is not None:
                path = base / source
                found = exists(path)
                params = read_ssv(path, self._label(path), self.problems) if found else []
                if not found:
                    self.problems.add(SspError(f"parameter file {source!r} not found", file=label, line=b.sourceline))
            else:
                inline = b.find(f"{_q('ssd', 'ParameterValues')}/{_q('ssv', 'ParameterSet')}")
                params = _parameter_set(inline, label, self.problems) if inline is not None else []
            if prefix:
                params = [Parameter(p.name[len(prefix):] if p.name.startswith(prefix) else p.name, p.type, p.value,
                                    p.unit, p.file, p.line) for p in params]
            yield params

    def _assign_system_parameter(self, params: list[Parameter], components: dict[str, Component], label: str) -> None:
        """System-level bindings name variables 'Component.variable'."""
        for p in params:
            comp_name, _, var = p.name.partition(".")
            if not var:
                self.problems.add(SspError(f"system parameter {p.name!r} does not name a component variable "
                                           "('Component.variable')", file=p.file, line=p.line))
                continue
            if comp_name not in components:
                self.problems.add(SspError(f"system parameter {p.name!r}: no component named {comp_name!r}"
                                           f"{did_you_mean(comp_name, components)}", file=p.file, line=p.line))
                continue
            components[comp_name].parameters.append(Parameter(var, p.type, p.value, p.unit, p.file, p.line))

    def _connections(self, system: etree._Element, components: dict[str, Component], label: str) -> Iterator[Connection]:
        for c in system.iterfind(f"{_q('ssd', 'Connections')}/{_q('ssd', 'Connection')}"):
            se, sc, ee, ec = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
            where = f"connection {se}.{sc} -> {ee}.{ec}"
            if se is None or ee is None:
                self.problems.add(SspError(f"{where}: connections to system connectors are not supported",
                                           file=label, line=c.sourceline))
                continue
            if sc is None or ec is None:
                self.problems.add(SspError(f"{where}: a connection needs a startConnector and an endConnector",
                                           file=label, line=c.sourceline))
                continue
            bad = False
            for elem, conn in ((se, sc), (ee, ec)):
                if elem not in components:
                    self.problems.add(SspError(f"{where}: no component named {elem!r}{did_you_mean(elem, components)}",
                                               file=label, line=c.sourceline))
                    bad = True
                elif conn not in components[elem].connectors:
                    self.problems.add(SspError(
                        f"{where}: component {elem!r} has no connector {conn!r}"
                        f"{did_you_mean(conn, components[elem].connectors)}", file=label, line=c.sourceline))
                    bad = True
            if bad:
                continue
            factor, offset = 1.0, 0.0
            lt = c.find(_q("ssc", "LinearTransformation"))
            if lt is not None:
                try:
                    factor = _float(lt.get("factor", "1"), "factor", label, lt.sourceline)
                    offset = _float(lt.get("offset", "0"), "offset", label, lt.sourceline)
                except SspError as error:
                    self.problems.add(error)
            yield Connection(se, sc, ee, ec, factor, offset, c.sourceline)

    def _experiment(self, root: etree._Element, label: str) -> tuple[float, float | None, float | None]:
        ex = root.find(_q("ssd", "DefaultExperiment"))
        if ex is None:
            return 0.0, None, None
        try:
            start = _float(ex.get("startTime", "0"), "startTime", label, ex.sourceline)
            stop = _float(ex.get("stopTime"), "stopTime", label, ex.sourceline) if ex.get("stopTime") else None
        except SspError as error:
            self.problems.add(error)
            return 0.0, None, None
        step = None
        for a in ex.iterfind(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}"):
            if a.get("type") == OSP_ANNOTATION:
                fixed = a.find(f"{_q('osp', 'Algorithm')}/{_q('osp', 'FixedStepAlgorithm')}")
                if fixed is not None:
                    try:
                        step = _float(fixed.get("baseStepSize"), "baseStepSize", label, fixed.sourceline)
                    except SspError as error:
                        self.problems.add(error)
        return start, stop, step


def read_system(path: Path, work_dir: Path | None = None) -> SystemStructure:
    """Read and check the structure of an .ssd/.ssp; raise SspError listing every problem found.

    An .ssp is extracted into `work_dir`; without one, into a work folder removed before returning
    (the structure's FMU paths then point to files that are gone: pass a work_dir to use them).
    """
    if work_dir is None and Path(path).suffix.lower() == ".ssp":
        with WorkFolder("ssp") as work:
            return read_system(path, work.path)
    reader = SsdReader(Path(path), work_dir)
    system = reader.read()
    if reader.problems:
        raise SspError(reader.problems.joined())
    assert system is not None
    return system
