"""SSP 1.0 system structures as data: namespaces and the typed object model the reader produces.

Supported subset (what libcosim and fmpy's SSP runner also read): one System of FMU Components with
typed Connectors, component- or system-level ParameterBindings (.ssv files or inline ParameterValues),
Connections between component connectors (optionally with a LinearTransformation), Units, and a
DefaultExperiment whose step size is given by the OSP annotation
<osp:FixedStepAlgorithm baseStepSize="..."/>, the one libcosim reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

from ..errors import SspError, did_you_mean

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    # OMSimulator's annotations, under the prefix it reads them by (it matches "oms:..." names literally)
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OSP_ANNOTATION = "com.opensimulationplatform"
#: OMSimulator's vendor annotation: without it, its importer cannot tell a system's type ([NewSystem] internal error)
OMS_ANNOTATION = "org.openmodelica"
#: a component annotation of this type runs the component's FMU in a process of its own (engine/isolation.py);
#: an <Isolation stepTimeout="S"/> inside it sets the longest a call may take [s] (0: no limit)
ISOLATION_ANNOTATION = "org.quadcosim.isolation"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

ParameterValue = Union[float, int, bool, str]


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: tuple[int, ...]  # in the order of BASE_UNITS
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str | None  # input, output, parameter, calculatedParameter, inout; None when missing (an XSD problem)
    type: str | None  # Real, Integer, Boolean, String, ... or None when not given
    unit: str | None
    line: int | None = None


@dataclass(frozen=True)
class Parameter:
    """One value of a parameter set, applied as a start value of the component's variable `name`."""

    name: str
    type: str
    value: ParameterValue
    unit: str | None
    file: str
    line: int | None


@dataclass
class Component:
    name: str
    source: str  # as written in the .ssd
    fmu_path: Path  # resolved
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameters: list[Parameter] = field(default_factory=list)
    line: int | None = None
    #: the file asks for the FMU to run in a process of its own (ISOLATION_ANNOTATION), with this step timeout [s]
    isolate: bool = False
    step_timeout: float | None = None


@dataclass(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    line: int | None = None

    @property
    def start(self) -> str:
        return f"{self.start_element}.{self.start_connector}"

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}"


@dataclass
class SystemStructure:
    name: str
    file: Path  # the .ssd read
    origin: Path  # what the user gave: .ssd or .ssp
    system_name: str
    components: dict[str, Component]
    connections: list[Connection]
    units: dict[str, Unit]
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None

    def component(self, name: str) -> Component:
        if name not in self.components:
            raise SspError(f"no component named {name!r}{did_you_mean(name, self.components)}", file=self.origin)
        return self.components[name]


