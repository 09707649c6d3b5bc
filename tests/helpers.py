"""Helpers shared by the tests: run a system in-process, drive one FMU alone, and edit copies of the project's
.ssd files."""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
from lxml import etree

import orchestrator
from orchestrator.engine.fmu import FmuInstance, FmuModel
from orchestrator.ssp.model import NS

from .conftest import REPO

SSD = f"{{{NS['ssd']}}}"


def simulate(path: Path, **settings) -> dict[str, np.ndarray]:
    """Run a system through the public API and return {column: array}, including 'time'."""
    return orchestrator.simulate(path, **settings).data


def simulate_zero_start(path: Path, **settings) -> dict[str, np.ndarray]:
    """A Jacobi run of our master that starts like fmpy's SSP runner: every connected input is set to 0.0
    after initialization, so the first step is taken on zero inputs. Returns the rows after that step
    (t = h, 2h, ...), as fmpy's runner records them."""
    with orchestrator.load_system(path) as system, orchestrator.Simulation(system, algorithm="jacobi", **settings) as sim:

        def zero_inputs(sim: orchestrator.Simulation) -> None:
            for c in system.structure.connections:
                sim.instances[c.end_element].set_value(system.variable(c.end_element, c.end_connector), 0.0,
                                                       sim.start_time)

        data = sim.run(after_initialize=zero_inputs).data
    return {name: values[1:] for name, values in data.items()}  # the start row is not kept


def initialize_alone(inst: FmuInstance, stop_time: float = 1.0) -> None:
    """Setup, then initialization mode entered and left at t = 0 (one FMU, no inputs exchanged)."""
    inst.setup_experiment(0.0, stop_time)
    inst.enter_initialization_mode(0.0)
    inst.exit_initialization_mode(0.0)


@contextmanager
def fmu_alone(model: FmuModel, name: str, start_values: dict[str, float] | None = None,
              stop_time: float = 1.0) -> Iterator[FmuInstance]:
    """An instance of `model` with `start_values` set and initialized alone; terminated and freed after."""
    inst = FmuInstance(model, name)
    try:
        for var, value in (start_values or {}).items():
            inst.set_value(model.variables[var], value)
        initialize_alone(inst, stop_time)
        yield inst
    finally:
        inst.terminate()
        inst.free()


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


# ---- running the command line as a user, and checking what it wrote ---------------------------------
def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """relative path -> (size, mtime) of every file under root."""
    found = {}
    for p in Path(root).rglob("*"):
        if p.is_file() or p.is_symlink():
            st = p.lstat()
            found[p.relative_to(root).as_posix()] = (st.st_size, st.st_mtime_ns)
    return found


@dataclass
class Outcome:
    """What one `quadcosim` command did: exit code, its output, and the files it created or changed."""

    code: int
    out: str
    err: str
    written: list[str]  # relative to the sandbox root
    leftovers: list[str]  # files left in the sandbox's TMPDIR

    @property
    def text(self) -> str:
        return self.out + self.err

    def refused(self, code: int, *fragments: str) -> "Outcome":
        """Assert a clean refusal: the exit code, every fragment in the output, no traceback, nothing left
        behind in TMPDIR and nothing written outside the output folder."""
        assert self.code == code, (self.code, self.text[-3000:])
        for fragment in fragments:
            assert fragment in self.text, (fragment, self.text[-3000:])
        assert "Traceback" not in self.text and "internal error" not in self.text, self.text[-3000:]
        assert self.leftovers == [], self.leftovers
        outside = [p for p in self.written if not p.startswith("cwd/out/")]
        assert outside == [], outside
        return self


class Sandbox:
    """A user's folders for CLI runs: a working folder (cwd), TMPDIR, and the output folder cwd/out."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.cwd = self.root / "cwd"
        self.tmp = self.root / "tmp"
        self.out = self.cwd / "out"
        self.cwd.mkdir(parents=True, exist_ok=True)
        self.tmp.mkdir(parents=True, exist_ok=True)

    def env(self, **extra: str) -> dict[str, str]:
        return dict(os.environ, TMPDIR=str(self.tmp), QUADCOSIM_DEBUG="", **extra)

    def _outcome(self, before: dict, code: int, out: str, err: str) -> Outcome:
        after = snapshot(self.root)
        written = sorted(p for p, stamp in after.items() if before.get(p) != stamp)
        return Outcome(code, out, err, written, sorted(snapshot(self.tmp)))

    def run(self, *args: str, env: dict[str, str] | None = None, timeout: float = 600) -> Outcome:
        """`quadcosim ARGS` in a separate process, as a user would type it."""
        before = snapshot(self.root)
        exe = Path(sys.executable).with_name("quadcosim")
        done = subprocess.run([str(exe), *args], cwd=self.cwd, env=self.env(**(env or {})), capture_output=True,
                              text=True, timeout=timeout)
        return self._outcome(before, done.returncode, done.stdout, done.stderr)

    def main(self, *args: str, capsys, monkeypatch, env: dict[str, str] | None = None) -> Outcome:
        """The same in this process (faster): cwd and TMPDIR as for `run`."""
        import tempfile

        from orchestrator.cli import main

        before = snapshot(self.root)
        monkeypatch.chdir(self.cwd)
        monkeypatch.setenv("TMPDIR", str(self.tmp))
        for name, value in (env or {}).items():
            monkeypatch.setenv(name, value)
        monkeypatch.setattr(tempfile, "tempdir", str(self.tmp))
        capsys.readouterr()
        code = main(list(args))
        captured = capsys.readouterr()
        return self._outcome(before, code, captured.out, captured.err)


# ---- systems of any FMUs (third-party ones included) -----------------------------------------------------
def system_of(path: Path, components: dict[str, Path], connections: list[tuple[str, str]] = (),
              parameters: dict[str, object] | None = None, stop_time: float = 1.0, step: float = 1e-2,
              enumerations_as: str = "Enumeration") -> Path:
    """Write an .ssd at `path` with `components` (name -> FMU; every input and output of each FMU becomes a
    connector, typed as in its modelDescription), `connections` ('A.y' -> 'B.u') and inline start values
    (`parameters`, 'Component.variable' -> value, typed by the FMU). `enumerations_as="Integer"` declares
    Enumeration connectors as ssc:Integer (what libcosim reads)."""
    from fmpy import read_model_description

    from orchestrator.engine.fmu import FMI3_TYPES
    from orchestrator.ssp.literals import format_literal

    ssd, ssc, ssv, osp = (f"{{{NS[p]}}}" for p in ("ssd", "ssc", "ssv", "osp"))
    root = etree.Element(f"{ssd}SystemStructureDescription", nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp")},
                         version="1.0", name=path.stem)
    system = etree.SubElement(root, f"{ssd}System", name=path.stem)
    elements = etree.SubElement(system, f"{ssd}Elements")
    parameters = parameters or {}
    for name, fmu in components.items():
        md = read_model_description(str(fmu))
        comp = etree.SubElement(elements, f"{ssd}Component", name=name, type="application/x-fmu-sharedlibrary",
                                source=str(Path(fmu).resolve()))
        connectors = etree.SubElement(comp, f"{ssd}Connectors")
        types = {}
        for v in md.modelVariables:
            if md.fmiVersion.startswith("3."):  # SSP 1.0's names of FMI 3.0's types; no connector for the others
                if v.type not in FMI3_TYPES:
                    continue
                v.type = FMI3_TYPES[v.type]
            types[v.name] = v
            if v.causality in ("input", "output"):
                c = etree.SubElement(connectors, f"{ssd}Connector", name=v.name, kind=v.causality)
                kind = etree.SubElement(c, f"{ssc}{enumerations_as if v.type == 'Enumeration' else v.type}")
                if v.type == "Enumeration" and enumerations_as == "Enumeration":
                    kind.set("name", v.declaredType.name)
        mine = {k.split(".", 1)[1]: value for k, value in parameters.items() if k.split(".", 1)[0] == name}
        if mine:
            binding = etree.SubElement(etree.SubElement(comp, f"{ssd}ParameterBindings"), f"{ssd}ParameterBinding")
            pset = etree.SubElement(etree.SubElement(binding, f"{ssd}ParameterValues"), f"{ssv}ParameterSet",
                                    version="1.0", name="start values")
            plist = etree.SubElement(pset, f"{ssv}Parameters")
            for var, value in mine.items():
                type_ = types[var].type
                p = etree.SubElement(plist, f"{ssv}Parameter", name=var)
                etree.SubElement(p, f"{ssv}{type_}", value=value if type_ in ("String", "Enumeration") and isinstance(value, str)
                                 else format_literal(value, type_))
    conns = etree.SubElement(system, f"{ssd}Connections") if connections else None
    for start, end in connections:
        (se, sc), (ee, ec) = start.split(".", 1), end.split(".", 1)
        etree.SubElement(conns, f"{ssd}Connection", startElement=se, startConnector=sc, endElement=ee, endConnector=ec)
    ex = etree.SubElement(root, f"{ssd}DefaultExperiment", startTime="0.0", stopTime=repr(float(stop_time)))
    ann = etree.SubElement(etree.SubElement(ex, f"{ssd}Annotations"), f"{ssc}Annotation", type="com.opensimulationplatform")
    etree.SubElement(etree.SubElement(ann, f"{osp}Algorithm"), f"{osp}FixedStepAlgorithm", baseStepSize=repr(float(step)))
    path.parent.mkdir(parents=True, exist_ok=True)
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return path


# ---- a block under other names, as an FMU of another tool would name it ------------------------------------------
def renamed_fmu(source: Path, target: Path, renames: dict[str, str]) -> Path:
    """A copy of the FMU `source` at `target` whose modelDescription.xml names variables as `renames` says
    ({'Tc': 'Ts', 'u2': 'Mx'}); the binary is unchanged (it knows its variables by value reference)."""
    import re
    import zipfile

    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in renames.items():
                    text = re.sub(rf'name="{re.escape(old)}"', f'name="{new}"', text)
                data = text.encode()
            dst.writestr(info, data)
    return target


def swap_component(root: etree._Element, component: str, fmu: Path, renames: dict[str, str]) -> None:
    """In an .ssd's root: `component` runs `fmu`, without its parameter binding, its connectors and the connections
    to them renamed as `renames` says."""
    for comp in root.iter(f"{SSD}Component"):
        if comp.get("name") == component:
            comp.set("source", str(fmu))
            for bindings in comp.findall(f"{SSD}ParameterBindings"):
                comp.remove(bindings)
            for c in comp.iter(f"{SSD}Connector"):
                c.set("name", renames.get(c.get("name"), c.get("name")))
    for c in root.iter(f"{SSD}Connection"):
        for side in ("start", "end"):
            if c.get(f"{side}Element") == component:
                name = c.get(f"{side}Connector")
                c.set(f"{side}Connector", renames.get(name, name))
