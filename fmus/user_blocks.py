"""The block kit's tooling: the templates of `quadcosim block new` and the build of a user's block file.

A user's block is a Python file that imports the kit (`from fmus.kit import ...`), maybe some of our laws
(`from fmus.core.parameters import ...`) and their own modules beside it (`import my_gains`,
`from my_laws import pd`). `build_user_block` turns it into the FMI 2.0 and 3.0 FMUs of our blocks
(fmus/fmi/build.py: the same launcher, FMU state, documentation page and reproducible archive): it bundles the
file and exactly the local modules it imports, directly or not, under `<bundle>/user/`, and the modules of
`fmus` they need under the bundle itself. Their imports of `fmus` and of the local modules are rewritten to
relative ones (as ours are), on the statement's own line, so that line numbers stay right and FMUs of other
builds can share a process. Mistakes are reported as UserBlockError naming the file and the line.
"""

from __future__ import annotations

import ast
import importlib.util
import inspect
import keyword
import logging
import re
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

from .blocks import block_class
from .fmi.slave import Block, SampledBlock
from .fmi.variables import UNITS, Variable

# the builder (fmpy, lxml, pythonfmu) is imported where a build needs it: `quadcosim block --help` and `block new`
# start quickly (orchestrator/cli/verbs.py)
PACKAGE_NAME = "fmus"  # = fmus.fmi.build.PACKAGE_NAME

log = logging.getLogger(__name__)

#: where a user's modules go inside the bundled package
USER_PACKAGE = f"{PACKAGE_NAME}.user"
#: the kit's module: what a user's block imports
KIT_MODULE = f"{PACKAGE_NAME}.kit"
#: `--interface` of `quadcosim block new` -> the block whose interface (docs/blocks.md) the template takes, and
#: the component that block is in our systems
INTERFACES: dict[str, tuple[str, str]] = {
    "attitude-controller": ("IsmcAttitudeController", "AttitudeController"),
    "position-controller": ("PdPositionController", "PositionController"),
    "plant": ("QuadrotorPlant", "Plant"),
    "reference": ("ReferenceTrajectory", "Reference"),
    "disturbance": ("WindDisturbance", "Wind"),
    "allocator": ("ControlAllocator", "Allocator"),
    "motors": ("MotorDynamics", "Motors"),
    "sensors": ("SensorModel", "Sensors"),
    "estimator": ("AttitudeEstimator", "Estimator"),
}


class UserBlockError(ValueError):
    """A mistake in a user's block file: the message names the file and the line."""

    def __init__(self, file: Path, line: int | None, message: str) -> None:
        self.file, self.line = Path(file), line
        super().__init__(f"{file}:{line}: {message}" if line else f"{file}: {message}")


# ---- the templates -------------------------------------------------------------------------------
def module_name(name: str) -> str:
    """The file name (without .py) of block `name`: MyPdController -> my_pd_controller."""
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def _literal(value: object) -> str:
    return repr(value)


def _declaration(v: Variable) -> str:
    if v.causality == "input":
        return f"input({v.name!r}, {_literal(v.start)}, {v.unit!r}, {v.description!r}),"
    return f"output({v.name!r}, {v.unit!r}, {v.description!r}, {v.depends_on!r}, {v.variability!r}),"


def template(name: str, interface: str) -> str:
    """The source of a block `name` with the inputs and outputs of `interface` (a key of INTERFACES): a
    SampledBlock (sample period Tc) for a sampled interface, else a continuous Block, whose law outputs zeros
    (comments say where the law goes). It builds and runs as it is.

    Raises: ValueError for a name that is not a Python class name or an unknown interface."""
    if not name.isidentifier() or keyword.iskeyword(name):
        raise ValueError(f"block name {name!r}: use a Python class name, e.g. MyAttitudeController")
    if interface not in INTERFACES:
        raise ValueError(f"unknown interface {interface!r}; the interfaces are {', '.join(INTERFACES)}")
    reference, component = INTERFACES[interface]
    ref = block_class(reference)
    inputs = [v for v in ref.VARIABLES if v.causality == "input"]
    outputs = [v for v in ref.VARIABLES if v.causality == "output"]
    sampled = issubclass(ref, SampledBlock)
    tc = next((v.start for v in ref.VARIABLES if v.name == "Tc"), 1e-3)
    body = "\n".join(f"        {_declaration(v)}" for v in inputs + outputs)
    zeros = ", ".join("0.0" for _ in outputs)
    names = ", ".join(repr(v.name) for v in outputs) + ("," if len(outputs) == 1 else "")
    head = f'''"""{name}: my own block with the {interface} interface (the inputs and outputs of {reference}, docs/blocks.md).

Build it:  quadcosim block build {module_name(name)}.py   (FMI 2.0 and 3.0: build/fmus/{name}.fmu, build/fmus3/)
Fly it:    point the `{component}` component's source in a copy of an .ssd (quadcosim init) at the FMU
"""

from __future__ import annotations

from fmus.kit import {"SampledBlock" if sampled else "Block"}, input, output, parameter


class {name}({"SampledBlock" if sampled else "Block"}):
    """My {interface.replace("-", " ")} (the first line is the FMU's description)."""

'''
    if sampled:
        return head + f'''    OUTPUT_NAMES = ({names})  # what sample() returns, in this order
    VARIABLES = (
        # a parameter: name, start value, unit (one of fmus.kit.UNITS), description
        parameter("gain", 1.0, "1", "an example gain: put your law's parameters here"),
        parameter("Tc", {tc!r}, "s", "sample period; the communication step must divide it"),
        # the interface: an output lists the inputs it depends on directly (its ModelStructure)
{body}
    )

    def initial_state(self):
        """The law's state at the start (plain numbers or tuples of them: it is saved in FMU states)."""
        return ()

    def sample(self, state):
        """One sample: (the outputs, in OUTPUT_NAMES' order, the next state). The inputs and parameters are
        attributes: self.gain, self.{inputs[0].name if inputs else "Tc"}, ..."""
        outputs = ({zeros}{"," if len(outputs) == 1 else ""})  # replace with your law
        return outputs, state
'''
    return head + f'''    VARIABLES = (
        # a parameter: name, start value, unit (one of fmus.kit.UNITS), description
        parameter("gain", 1.0, "1", "an example gain: put your model's parameters here"),
        # the interface: an output lists the inputs it depends on directly (its ModelStructure)
{body}
    )

    def configure(self):
        """Check the parameters (raise ValueError) and return what the law derives from them."""
        return None

    def compute_outputs(self):
        """Write every output from the inputs and the state."""
        self.write(({names}), ({zeros}{"," if len(outputs) == 1 else ""}))

    def advance(self, current_time, step_size):
        """Advance the state over [current_time, current_time + step_size]."""
'''


# ---- the build -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class UserModule:
    """One module of a user's block: its name under the user's folder (`my_laws`, `pkg.sub`), file, source."""

    name: str
    path: Path
    is_package: bool
    source: bytes


def _local_file(root: Path, name: str) -> tuple[Path, bool] | None:
    """The file of module `name` (dotted) in the user's folder `root`, and whether it is a package."""
    base = root.joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py", True
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py"), False
    return None


def _parse(path: Path, source: bytes) -> ast.Module:
    try:
        return ast.parse(source, filename=str(path))
    except SyntaxError as error:
        raise UserBlockError(path, error.lineno, f"syntax error: {error.msg}") from None


def _rewrite(module: UserModule, root: Path, tree: ast.Module) -> tuple[bytes, list[str], list[str]]:
    """The module's source with its imports of `fmus` and of the user's modules made relative (on the
    statement's first line), the user's modules it imports and the `fmus` modules it imports."""
    from .fmi.build import package_module_exists

    lines = module.source.decode("utf-8").splitlines(keepends=True)
    parts = module.name.split(".")
    package_depth = len(parts) if module.is_package else len(parts) - 1  # packages below the user's folder
    local, ours = [], []

    def target(name: str, line: int) -> str | None:
        """The relative form of an absolute module name, or None for a module neither ours nor the user's."""
        top = name.split(".")[0]
        if top == PACKAGE_NAME:
            ours.append(name)
            rest = name.split(".")[1:]
            return "." * (package_depth + 2) + ".".join(rest)
        if _local_file(root, top) is not None:
            if _local_file(root, name) is None:
                raise UserBlockError(module.path, line, f"no module {name!r} in {root}")
            local.append(name)
            return "." * (package_depth + 1) + name
        if top not in sys.stdlib_module_names and top not in ("pythonfmu", "pythonfmu3"):
            log.warning("%s:%d: imports %s, which the FMU does not bundle: the Python of every host that runs it "
                        "needs it installed", module.path, line, top)
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            new = target(node.module, node.lineno)
            if new is None:
                continue
            for alias in node.names:  # `from fmus.core import plant`, `from pkg import sub`: maybe a module
                full = f"{node.module}.{alias.name}"
                if full.split(".")[0] == PACKAGE_NAME and package_module_exists(full):
                    ours.append(full)
                elif full.split(".")[0] != PACKAGE_NAME and _local_file(root, full) is not None:
                    local.append(full)
            text = lines[node.lineno - 1]
            m = re.compile(r"from\s+" + re.escape(node.module) + r"(?=\s)").match(text, node.col_offset)
            if m is None:
                raise UserBlockError(module.path, node.lineno, "write `from MODULE import ...` with MODULE on "
                                     "the line of `from`")
            lines[node.lineno - 1] = text[:m.start()] + f"from {new}" + text[m.end():]
        elif isinstance(node, ast.Import):
            moved = [(a, t) for a, t in ((a, target(a.name, node.lineno)) for a in node.names) if t is not None]
            if not moved:
                continue
            if len(node.names) > 1:
                raise UserBlockError(module.path, node.lineno, "import one module per line (`import a` then "
                                     "`import b`), so that the build can bundle it")
            alias, new = moved[0]
            if alias.name == PACKAGE_NAME:
                raise UserBlockError(module.path, node.lineno, "import what you use from fmus.kit "
                                     "(`from fmus.kit import SampledBlock, ...`)")
            if "." in alias.name and alias.asname is None:
                parent, leaf = alias.name.rsplit(".", 1)
                raise UserBlockError(module.path, node.lineno, f"write `from {parent} import {leaf}` instead of "
                                     f"`import {alias.name}`")
            dots = len(new) - len(new.lstrip("."))
            parent, _, leaf = new[dots:].rpartition(".")
            statement = f"from {'.' * dots}{parent} import {leaf}" + (f" as {alias.asname}" if alias.asname else "")
            text = lines[node.lineno - 1]
            m = re.compile(r"import\s+" + re.escape(alias.name) + r"(\s+as\s+\w+)?").match(text, node.col_offset)
            if m is None:
                raise UserBlockError(module.path, node.lineno, "write the import on one line")
            lines[node.lineno - 1] = text[:m.start()] + statement + text[m.end():]
        elif isinstance(node, ast.ImportFrom) and node.level > 0 and package_depth == 0:
            raise UserBlockError(module.path, node.lineno, "a relative import outside a package: import your "
                                 "module by its name (`import my_laws`)")
    return "".join(lines).encode("utf-8"), local, ours


def user_modules(path: Path) -> tuple[dict[str, UserModule], set[str]]:
    """The user's block file and the local modules it imports, directly or not (name -> module, rewritten), and
    the modules of `fmus` they import. Raises UserBlockError (file and line) for a syntax error or an import
    the build cannot bundle."""
    path = Path(path).resolve()
    root = path.parent
    top = path.stem
    if not top.isidentifier():
        raise UserBlockError(path, None, "the file's name must be a Python module name (my_block.py)")
    found: dict[str, UserModule] = {}
    ours: set[str] = set()
    todo = [(top, path, False)]
    while todo:
        name, file, is_package = todo.pop()
        if name in found:
            continue
        source = file.read_bytes()
        module = UserModule(name, file, is_package, source)
        tree = _parse(file, source)
        rewritten, local, fmus_modules = _rewrite(module, root, tree)
        found[name] = UserModule(name, file, is_package, rewritten)
        ours.update(fmus_modules)
        for dependency in local:
            parts = dependency.split(".")
            for i in range(1, len(parts) + 1):  # a package's __init__ runs before its submodules
                located = _local_file(root, ".".join(parts[:i]))
                if located is not None:
                    todo.append((".".join(parts[:i]), *located))
    return found, ours


def _error_line(error: BaseException, files: set[Path]) -> tuple[Path, int] | None:
    """The innermost frame of a traceback in one of the user's files."""
    for frame in reversed(traceback.extract_tb(error.__traceback__)):
        if Path(frame.filename).resolve() in files:
            return Path(frame.filename), frame.lineno or 0
    return None


def load_block_class(path: Path, modules: dict[str, UserModule]) -> type:
    """Import the user's block file (its folder first on sys.path, the modules removed again afterwards) and
    return its one block class. Raises UserBlockError naming the file and line of what failed."""
    path = Path(path).resolve()
    root = str(path.parent)
    files = {m.path.resolve() for m in modules.values()}
    before = set(sys.modules)
    sys.path.insert(0, root)
    try:
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[path.stem] = module
        try:
            spec.loader.exec_module(module)
        except Exception as error:
            where = _error_line(error, files)
            message = f"{type(error).__name__}: {error}"
            if isinstance(error, TypeError) and "required positional argument" in str(error):
                message += (" (is the unit missing? every parameter, input and output has one: parameter(name, "
                            "start, unit, description), input(name, start, unit, description), output(name, "
                            "unit, description, depends_on); units: fmus.kit.UNITS)")
            if where is None:
                raise UserBlockError(path, None, message) from None
            raise UserBlockError(where[0], where[1], message) from None
    finally:
        sys.path.remove(root)
        for name in set(sys.modules) - before:
            if name.split(".")[0] in modules or name == path.stem:
                del sys.modules[name]
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
               if issubclass(c, Block) and c.__module__ == path.stem and c.__dict__.get("VARIABLES")]
    if len(classes) != 1:
        found = ", ".join(c.__name__ for c in classes) or "none"
        raise UserBlockError(path, None, f"a block file defines one block class (a Block or SampledBlock with its "
                             f"own VARIABLES); found {found}")
    return classes[0]


def _declaration_line(tree: ast.Module, variable: str) -> int | None:
    """The line of the declaration call (`output("u2", ...)`) of `variable`."""
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
                and node.args[0].value == variable):
            return node.lineno
    return None


def check_user_block(cls: type[Block], path: Path) -> None:
    """The checks our builder makes (fmus.fmi.build.check_declarations) and those of a sampled block, with the
    line of the declaration at fault. Raises UserBlockError."""
    from .fmi.build import RUNTIMES, check_declarations

    tree = ast.parse(Path(path).read_bytes())
    variables = {v.name: v for v in cls.VARIABLES}
    inputs = {n for n, v in variables.items() if v.causality == "input"}
    for v in cls.VARIABLES:
        unknown = sorted(set(v.depends_on) - inputs)
        if unknown:
            raise UserBlockError(path, _declaration_line(tree, v.name),
                                 f"output {v.name!r} depends on {', '.join(map(repr, unknown))}, which "
                                 f"{'is not an input' if len(unknown) == 1 else 'are not inputs'} of {cls.__name__} "
                                 f"(its inputs: {', '.join(sorted(inputs)) or 'none'})")
    if issubclass(cls, SampledBlock):
        if "Tc" not in variables or variables["Tc"].causality != "parameter" or variables["Tc"].unit != "s":
            raise UserBlockError(path, None, f"{cls.__name__} is a SampledBlock: declare its sample period, "
                                 "parameter(\"Tc\", 1e-3, \"s\", \"sample period\")")
        outputs = {n for n, v in variables.items() if v.causality == "output"}
        odd = sorted(set(cls.OUTPUT_NAMES) - outputs)
        if odd or (outputs and not cls.OUTPUT_NAMES):
            raise UserBlockError(path, None, "OUTPUT_NAMES names the outputs sample() returns, in order: "
                                 + (f"{', '.join(odd)} are not declared outputs" if odd else "it is empty"))
    for version in RUNTIMES:
        try:
            check_declarations(cls, version)
        except ValueError as error:
            raise UserBlockError(path, None, str(error)) from None


def user_block_contents(path: Path, fmi_versions: tuple[int, ...] = (2,),
                        compiled: bool | None = None) -> tuple[str, dict[int, dict[str, bytes]]]:
    """(the block's name, FMI version -> archive name -> bytes of its FMU) of the user's block file `path`, read
    and checked once for every version of `fmi_versions`.

    Raises: UserBlockError for a mistake in the user's files; BuildError on a machine where we cannot build."""
    from .fmi.build import RUNTIMES, block_fmu_contents, check_build_platform, import_closure, package_sources

    check_build_platform()
    path = Path(path).resolve()
    if not path.is_file():
        raise UserBlockError(path, None, "no such file")
    modules, ours = user_modules(path)
    cls = load_block_class(path, modules)
    check_user_block(cls, path)
    archives = {}
    for version in fmi_versions:
        fmus_modules = set(import_closure(RUNTIMES[version].binding))
        for name in ours | {KIT_MODULE}:
            fmus_modules |= set(import_closure(_closest_module(name)))
        sources = package_sources(sorted(fmus_modules))
        for m in modules.values():
            sources[f"{USER_PACKAGE}.{m.name}"] = (m.source, m.is_package)
        archives[version] = block_fmu_contents(cls, f"{USER_PACKAGE}.{path.stem}", sources, version,
                                               sorted(fmus_modules), compiled)
    return cls.__name__, archives


def _closest_module(name: str) -> str:
    """`name` if it is a module of fmus, else its parent (`fmus.kit.SampledBlock` -> `fmus.kit`)."""
    from .fmi.build import package_module_exists

    while not package_module_exists(name) and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def build_user_block(path: Path, out_dir: Path, compiled: bool | None = None) -> list[Path]:
    """Build the user's block file into out_dir/fmus/<Name>.fmu (FMI 2.0) and out_dir/fmus3/<Name>.fmu (FMI
    3.0), as `quadcosim build` builds ours. Returns the two paths.

    Raises: UserBlockError naming the file and line of a mistake; BuildError without a C compiler."""
    from orchestrator.archive import write_zip

    folders = {2: "fmus", 3: "fmus3"}
    name, archives = user_block_contents(path, tuple(folders), compiled)
    return [write_zip(Path(out_dir) / folders[v] / f"{name}.fmu", files) for v, files in archives.items()]


__all__ = ["INTERFACES", "UNITS", "UserBlockError", "build_user_block", "template", "user_block_contents"]
