"""This project's knowledge, in one place: where its systems and FMUs are, the default system, the flight
limits, the sample-period convention of our discrete blocks, and the paper's Fig. 3 wiring from which ssp/
is generated (`orchestrator.project.files`, with the model §20 systems in `orchestrator.project.realistic`).

Where things are. A *home* folder holds `ssp/` (the systems, their parameter sets, the sweep files) and
`build/fmus/` (the FMUs `quadcosim build` makes), so that the `source="../build/fmus/X.fmu"` of every .ssd
resolves for every engine, ours, libcosim and fmpy's, which read the .ssd files themselves. The home is
`$QUADCOSIM_HOME` if set; else the current folder if it holds ssp/SystemStructure.ssd (a checkout); else
the checkout this package runs from (an editable install); else, for an installed wheel, the user cache
folder `<user cache>/quadcosim/<version>` (`~/.cache/quadcosim/<version>` on Linux). Where the home is not a
checkout, its ssp/ is a copy of the files shipped in the package (orchestrator/systems/, read through
importlib.resources), written when first needed and rewritten when the package's differ: edit copies made
by `quadcosim init DIR` instead.

The generic layers (orchestrator.ssp, orchestrator.engine, orchestrator.adapters) know nothing of this;
the API, the studies and the CLI pass these defaults to them.
"""

from __future__ import annotations

import math
import os
import tempfile
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

import platformdirs
from lxml import etree

from fmus import __version__

from ..engine.settings import RunSettings
from ..engine.system import System
from ..engine.system import load_system as _load_system
from ..errors import InputError, did_you_mean
from ..ssp.model import NS
from ..ssp.safety import parse_xml

#: where `quadcosim build` writes each FMI version's FMUs (under its --out-dir, build/ by default)
FMU_FOLDERS = {2: "fmus", 3: "fmus3"}
#: the folder of the repository (a checkout) this package lives in, if it lives in one
CHECKOUT = Path(__file__).resolve().parents[2]
SYSTEMS_DIR = "ssp"  # in a home: the systems, parameters/ and sweeps/
DEFAULT_SSD = Path(SYSTEMS_DIR) / "SystemStructure.ssd"
BUILD_DIR = "build"  # in a home: fmus/ and quadrotor.ssp
#: the environment variable that names the home folder (see the module's documentation)
HOME_VARIABLE = "QUADCOSIM_HOME"
#: the package data folder that holds a copy of ssp/ in an installed wheel (setup.py maps it)
PACKAGED_SYSTEMS = "systems"

#: Flight limits checked on any component output of these names (a diverging flight stops the run).
DEFAULT_LIMITS: dict[str, tuple[float, float]] = {
    "*.phi": (-math.pi / 2, math.pi / 2),
    "*.theta": (-math.pi / 2, math.pi / 2),
    "*.x": (-1e3, 1e3),
    "*.y": (-1e3, 1e3),
    "*.z": (-1e3, 1e3),
}

#: the whole default loop as one FMU (`quadcosim build --container`), FMI 2.0 and FMI 3.0
CONTAINER_FMU = "QuadrotorClosedLoop.fmu"
CONTAINER_FMU3 = "QuadrotorClosedLoop3.fmu"
#: Fig. 3 on the FMI 3.0 FMUs (ssp/, beside the default system)
FMI3_SYSTEM = "SystemStructure-fmi3.ssd"
#: that system packed with the FMI 3.0 FMUs by `quadcosim build` (under its --out-dir)
FMI3_ARCHIVE = "quadrotor-fmi3.ssp"

#: variables of our FMUs that a release renamed: model name -> {old name: new name}. A .ssv, a sweep file or
#: a --set with an old name is refused with a message naming the new one. `model` -> `dynamics`: OMSimulator's
#: path helper drops every path element named `model` (docs/interop.md).
RENAMED_VARIABLES: dict[str, dict[str, str]] = {"QuadrotorPlant": {"model": "dynamics"}}

#: our sampled blocks' sample period: a Real parameter `Tc` in seconds (the step must divide it)
SAMPLE_PERIOD_PARAMETER = "Tc"


def packaged_files() -> Traversable:
    """The systems, parameter sets and sweep files shipped with quadcosim: the package data folder
    orchestrator/systems/ of an installed wheel, or the ssp/ folder of the checkout this package runs from.

    Raises: InputError when neither is there (a broken installation)."""
    data = resources.files("orchestrator") / PACKAGED_SYSTEMS
    if data.is_dir():
        return data
    if (CHECKOUT / DEFAULT_SSD).is_file():
        return CHECKOUT / SYSTEMS_DIR
    raise InputError(f"this installation of quadcosim has no example systems ({data} is missing): reinstall it")


def _home() -> tuple[Path, bool]:
    """The home folder (see the module's documentation), and whether its ssp/ is a copy of packaged_files()."""
    named = os.environ.get(HOME_VARIABLE)
    if named:
        home = Path(named).expanduser().absolute()
        return home, (home / SYSTEMS_DIR).resolve() != Path(str(packaged_files())).resolve()
    cwd = Path.cwd()
    if (cwd / DEFAULT_SSD).is_file():
        return cwd, False
    if (CHECKOUT / DEFAULT_SSD).is_file():
        return CHECKOUT, False
    return platformdirs.user_cache_path("quadcosim", appauthor=False) / __version__, True


def project_home() -> Path:
    """The folder holding ssp/ (the systems) and build/fmus/ (the FMUs they reference)."""
    return _home()[0]


def build_folder() -> Path:
    """Where `quadcosim build` writes fmus/ and quadrotor.ssp by default: the home's build/."""
    return project_home() / BUILD_DIR


def fmu_folder() -> Path:
    """The folder of the built FMUs that the home's systems reference."""
    return build_folder() / "fmus"


def _write_if_changed(path: Path, data: bytes) -> bool:
    """Write `data` to `path` unless the file holds them already; atomically, as concurrent runs may do the same.
    Returns: whether it wrote."""
    try:
        if path.read_bytes() == data:
            return False
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".part", dir=path.parent)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return True


def _packaged_items(folder: Traversable, prefix: str = "") -> list[tuple[str, Traversable]]:
    """(relative path, file) of every .ssd, .ssv and .toml file under `folder`, sorted."""
    items = []
    for entry in folder.iterdir():
        if entry.is_dir() and not entry.name.startswith(("_", ".")):
            items.extend(_packaged_items(entry, f"{prefix}{entry.name}/"))
        elif entry.is_file() and entry.name.endswith((".ssd", ".ssv", ".toml")):
            items.append((prefix + entry.name, entry))
    return sorted(items, key=lambda item: item[0])


def systems_folder() -> Path:
    """The home's ssp/ folder: the systems, parameters/ and sweeps/; written from packaged_files() first
    where the home is not a checkout."""
    home, copied = _home()
    folder = home / SYSTEMS_DIR
    if copied:
        for rel, item in _packaged_items(packaged_files()):
            _write_if_changed(folder / rel, item.read_bytes())
    return folder


def default_system() -> Path:
    """The default system, ssp/SystemStructure.ssd of the home (the paper's Fig. 3)."""
    return systems_folder() / DEFAULT_SSD.name


def _is_name(text: str) -> bool:
    return bool(text) and "/" not in text and os.sep not in text and not Path(text).suffix


def _by_name(text: str | Path, folder: Path, suffix: str, kind: str) -> Path:
    path = Path(text)
    if path.exists() or not _is_name(str(text)):
        return path
    candidate = folder / f"{text}{suffix}"
    if candidate.is_file():
        return candidate
    names = sorted(p.stem for p in folder.glob(f"*{suffix}"))
    raise InputError(f"no such file, and no {kind} of that name{did_you_mean(str(text), names)} "
                     f"(the {kind}s in {folder}: {', '.join(names)})", file=text)


def system_path(text: str | Path) -> Path:
    """A system given by its path, or by the name of one of the home's (`PidAttitude` -> ssp/PidAttitude.ssd).
    A path that exists is itself, whatever its name. Raises: InputError for a name that is neither."""
    return _by_name(text, systems_folder(), ".ssd", "system")


def sweep_path(text: str | Path) -> Path:
    """A sweep file given by its path, or by name (`quick` -> the home's ssp/sweeps/quick.toml).
    Raises: InputError for a name that is neither a file nor a sweep of the home."""
    return _by_name(text, systems_folder() / "sweeps", ".toml", "sweep")


def init_folder(dest: Path, *, force: bool = False) -> list[Path]:
    """Copy the home's systems, parameter sets and sweep files into `dest`, for a user to edit.

    In the copies of the .ssd files, every component's source is the absolute path of the FMU it
    referenced (the built FMUs, in fmu_folder()), so they run from wherever `dest` is; the parameter sets
    and the sweeps' systems stay relative (parameters/X.ssv, ../Wind.ssd), i.e. the copies' own.
    Returns: the files written, sorted. Raises: InputError if a file would be replaced (unless `force`).
    """
    dest = Path(dest)
    source = systems_folder()
    items = _packaged_items(source)
    if not force:
        existing = [rel for rel, _ in items if (dest / rel).exists()]
        if existing:
            raise InputError(f"{len(existing)} of the files to write exist already ({', '.join(existing[:3])}"
                             f"{', ...' if len(existing) > 3 else ''}): choose an empty folder, or add --force "
                             "to replace them", file=dest)
    written = []
    for rel, item in items:
        data = item.read_bytes()
        if rel.endswith(".ssd"):
            tree = parse_xml(data, name=source / rel)
            for comp in tree.getroot().iter(f"{{{NS['ssd']}}}Component"):
                src = comp.get("source", "")
                if src and not Path(src).is_absolute() and ":" not in src:
                    comp.set("source", str(((source / rel).parent / src).resolve()))
            data = etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8")
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
        written.append(target)
    return written


#: how the generationTool of the FMUs `quadcosim build` makes begins (fmus/fmi/build.py)
OWN_GENERATION_TOOL = "quadcosim "


def load_system(path: Path, work_dir: Path | None = None) -> System:
    """orchestrator.engine.system.load_system with this project's renamed variables (RENAMED_VARIABLES), so
    that an old name gets a message naming the new one.

    Parameters: `path` an .ssd, an .ssp or a folder with a SystemStructure.ssd; `work_dir` as for the engine's.
    Returns: the System (use it in a `with` block).
    Raises: SspError listing every problem found."""
    return _load_system(Path(path), work_dir, RENAMED_VARIABLES)


def third_party_components(system: System) -> tuple[str, ...]:
    """The components whose FMUs quadcosim did not build (another generationTool, or none): what a run of FMUs
    brought by users (`evaluate`) isolates by default, as the API's `isolate=` takes them."""
    return tuple(name for name, model in system.models.items()
                 if not (model.md.generationTool or "").startswith(OWN_GENERATION_TOOL))


def run_settings(*, limits: dict[str, tuple[float, float]] | None = None, **settings) -> RunSettings:
    """RunSettings with this project's defaults: DEFAULT_LIMITS when `limits` is None ({} = none), and the
    `Tc` sample-period convention. Other keywords are RunSettings' own."""
    return RunSettings(limits=DEFAULT_LIMITS if limits is None else limits,
                       sample_period_parameter=SAMPLE_PERIOD_PARAMETER, **settings)
