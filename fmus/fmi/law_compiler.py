"""Compiles the laws: every module of the `fmus` package with an augmenting `.pxd` beside its `.py`, by Cython (in
pure-Python mode: the `.py` is the source, the `.pxd` types it for the compiler) and the C compiler, into the user
cache, `<cache>/quadcosim/compiled/<source key>/` (fmus/fmi/compiled_modules.py loads them from there and from
the FMUs, which carry them next to their `.py`).

What is compiled, on measurement (executed instructions per 1 ms step of the default loop, benchmarks/
instruction_ratio.py's method): the laws of `fmus/core`, 679 k -> 264 k for the whole master. The blocks'
bookkeeping (fmus/fmi/slave.py's get/set/doStep) and the blocks' modules stay interpreted: compiled as they are
they made it 277 k, 13 k more, because CPython 3.11 specialises their many attribute accesses (`self.x`, the
NamedTuples' fields) and Cython's generic attribute lookup does not; typed as extension types (a slave.pxd
with C fields for the flags and the clock) they made it 9.5 % more again, the blocks' own methods losing
those specialisations on subclasses of an extension type (docs/performance.md). What pays is the one loop of
the bookkeeping that is not attribute access: the bulk store of the inputs set and the outputs written,
fmus/fmi/assign.py, 10-11 % fewer instructions per step of the default and the realistic loop. A module joins
by getting a `.pxd` beside its `.py`. Inside
the laws, two classes are C classes, declared in their `.pxd` where the profile showed their attribute
traffic: the sensors' noise streams (core/sensors.py's IndexedNormal) and the gusts (core/wind.py's Gust).
Their N(0, 1) draws are core/normal.py's, compiled: the standard library's `random.Random.normalvariate`,
Python code in Lib/random.py, would run interpreted (0.55 us a draw against 0.23).

Why Cython and not mypyc (measured on the plant's ten RK4 sub-steps, `fmus.core.plant.advance`): both compile
the unchanged source about 30 times faster once the math calls are typed, but a Cython module resolves its
relative imports at run time, so one compiled file serves this package (`fmus.core.plant`) and every FMU's
renamed copy (`qcfmu_<hash>.core.plant`); mypyc writes the absolute module names into the C code and needs a
runtime library beside the modules, and its native classes have no `__dict__`, which `Block` is built on.

The same numbers as the `.py`, bit for bit (tested):
* `-ffp-contract=off`: no fused multiply-add (gcc contracts a*b + c on aarch64 by default, on x86-64 with FMA
  targets), no -ffast-math, no -march: every operation is the IEEE double operation CPython makes, in the
  source's order (Cython keeps the parentheses);
* `-fno-builtin-<f>` for the libm functions: gcc neither folds them at compile time nor merges sin and cos into
  sincos or pow(x, 2) into x*x; each is the call to libm that CPython's `math` makes (fmus/core/pymath.pxd maps
  `math.sin` & co. on C doubles to them, with `math`'s exceptions);
* Cython's own semantics where Python's differ stay off: `cdivision` is False (ZeroDivisionError; its message
  reads "float division" where Python's reads "float division by zero", the one difference, tested), the .py
  annotations are not read as C types (`annotation_typing=False`: only the .pxd types).

Byte-reproducible: the sources are compiled from a private copy under relative paths, with no debug information,
no symbol table beyond the dynamic one, no build id (`-s -Wl,--build-id=none`); Cython's output depends only
on its input and its version (pinned in pyproject.toml, like pythonfmu's runtime).

Without Cython, a C compiler or Python's headers, nothing is compiled and the reason is returned: the FMUs then
carry the `.py` modules only, and run them.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from . import compiled_modules
from .compiled_modules import COMPLETE, SUFFIX, cache_root, compiled_sources, source_key

log = logging.getLogger(__name__)

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # the `fmus` package directory
#: the libm functions that gcc must call as CPython does (no folding, no sincos, no pow -> multiplications)
LIBM_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "expm1",
                  "log", "log1p", "pow", "erf", "erfc", "sincos", "remainder", "fmod", "hypot")
C_FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-fwrapv", "-fno-strict-aliasing", "-ffp-contract=off",
           *(f"-fno-builtin-{f}" for f in LIBM_FUNCTIONS), "-DNDEBUG", "-s", "-Wl,--build-id=none", "-pipe")
#: Cython's directives for every module (the .pxd files add their own types)
DIRECTIVES = ("language_level=3", "annotation_typing=False", "cdivision=False", "binding=True",
              "emit_code_comments=False")


@dataclass(frozen=True)
class CompiledLaws:
    """The outcome of `compile_laws`: the cache folder and the compiled modules (relative paths of their `.py`),
    or `folder` None and the reason nothing was compiled."""

    folder: Path | None
    modules: tuple[str, ...] = ()
    reason: str = ""
    compiled_now: tuple[str, ...] = field(default=(), compare=False)

    def module_file(self, rel_source: str) -> Path | None:
        """The compiled file of the module whose `.py` is `rel_source` (e.g. "core/plant.py"), or None."""
        if self.folder is None or rel_source not in self.modules:
            return None
        return self.folder / (rel_source[: -len(".py")] + SUFFIX)


def _c_compiler() -> list[str] | None:
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc"):
        found = shutil.which(name)
        if found:
            return [found]
    return None


def toolchain() -> tuple[list[str] | None, str]:
    """(the C compiler command or None, a line naming Cython, the compiler, the flags and Python's headers, or
    why there is no toolchain)."""
    if importlib.util.find_spec("Cython") is None:
        return None, "Cython is not installed (pip install cython)"
    compiler = _c_compiler()
    if compiler is None:
        return None, "no C compiler (cc, gcc or $CC)"
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        return None, f"no Python headers in {include} (Debian/Ubuntu: apt-get install python3-dev)"
    try:
        version = subprocess.run([*compiler, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as error:
        return None, f"cannot run the C compiler {compiler[0]!r}: {error}"
    from Cython import __version__ as cython_version

    first_line = (version.stdout.splitlines() or ["?"])[0]
    return compiler, (f"Cython {cython_version}; {first_line}; {shlex.join(C_FLAGS)}; "
                      f"{' '.join(DIRECTIVES)}; {include}")


def _work_tree(package_dir: Path, work: Path, sources: list[Path]) -> list[str]:
    """Copy the compiled modules' `.py`, every `.pxd` and the packages' `__init__.py` into work/fmus/ (Cython
    names a module by its package folders: fmus.core.plant). Returns the `.py` paths relative to work."""
    root = work / "fmus"
    wanted = {*sources, *package_dir.rglob("*.pxd")}
    for path in list(wanted):
        for parent in path.relative_to(package_dir).parents:
            wanted.add(package_dir / parent / "__init__.py")
    for path in sorted(wanted):
        target = root / path.relative_to(package_dir)
        target.parent.mkdir(parents=True, exist_ok=True)
        if path.is_file():
            shutil.copyfile(path, target)
        else:
            target.write_bytes(b"")
    return [(Path("fmus") / p.relative_to(package_dir)).as_posix() for p in sources]


def _run(command: list[str], cwd: Path, what: str) -> str | None:
    """Run a compile step; None if it succeeded, else the reason."""
    try:
        done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=900,
                              env={**os.environ, "TMPDIR": str(cwd)})
    except (OSError, subprocess.SubprocessError) as error:
        return f"{what}: {error}"
    if done.returncode != 0:
        return f"{what} failed ({shlex.join(command[:3])} ...):\n{(done.stderr or done.stdout).strip()[-3000:]}"
    return None


def compile_laws(package_dir: Path = PACKAGE_ROOT, *, into: Path | None = None, again: bool = False) -> CompiledLaws:
    """The compiled modules of `package_dir` (the `fmus` package), compiled now unless the cache already holds
    them for these sources and this toolchain.

    Parameters: `into`, the folder of the compiled modules (default: the cache folder of these sources, the one
    fmus/fmi/compiled_modules.py looks in); `again`, compile even if that folder is complete (the test of
    reproducible builds).
    Returns: CompiledLaws; its `folder` is None, with the reason, when there is no toolchain or when compiling
    failed (logged as a warning).
    """
    package_dir = Path(package_dir)
    sources = compiled_sources(package_dir)
    rel = tuple(p.relative_to(package_dir).as_posix() for p in sources)
    compiler, description = toolchain()
    if compiler is None:
        return CompiledLaws(None, reason=description)
    folder = Path(into) if into is not None else cache_root() / source_key(package_dir)
    marker = folder / COMPLETE
    if not again and marker.is_file() and marker.read_text(encoding="utf-8") == description:
        return CompiledLaws(folder, rel)
    folder.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="build-", dir=folder))  # the compilers' temporary files go here too
    try:
        py_files = _work_tree(package_dir, work, sources)
        directives = [arg for d in DIRECTIVES for arg in ("-X", d)]
        failure = _run([sys.executable, "-m", "cython", *directives, *py_files], work, "Cython")
        include = sysconfig.get_paths()["include"]

        def compile_c(py: str) -> str | None:
            stem = py[: -len(".py")]
            command = [*compiler, *C_FLAGS, f"-ffile-prefix-map={work}=.", f"-I{include}", "-o", stem + SUFFIX,
                       stem + ".c"]
            return _run(command, work, f"the C compiler on {stem}.c")

        if failure is None:  # one C compiler per core, at most two: the machine is shared
            with ThreadPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
                failure = next((f for f in pool.map(compile_c, py_files) if f is not None), None)
        if failure is not None:
            log.warning("the laws are not compiled (the FMUs carry their .py modules): %s", failure)
            return CompiledLaws(None, reason=failure.splitlines()[0])
        for py in py_files:
            stem = py[len("fmus/"): -len(".py")]
            target = folder / (stem + SUFFIX)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(work / "fmus" / (stem + SUFFIX), target)  # atomic: a concurrent build writes the same bytes
        marker_tmp = work / COMPLETE
        marker_tmp.write_text(description, encoding="utf-8")
        os.replace(marker_tmp, marker)  # last: the folder is complete
    finally:
        shutil.rmtree(work, ignore_errors=True)
    log.info("compiled %d law modules into %s", len(rel), folder)
    return CompiledLaws(folder, rel, compiled_now=rel)


#: the `__init__.py` of an FMU's package when it carries compiled modules
BUNDLE_INIT = (b"# bundled by quadcosim build: a compiled module beside its .py loads first, else the .py "
               b"(fmi/compiled_modules.py)\n"
               b"from .fmi import compiled_modules as _compiled_modules\n\n"
               b"_compiled_modules.install(__name__, __path__[0])\n")


def compiled_files(modules: list[str], compiled: bool | None = None) -> dict[str, bytes]:
    """Module name (fmus.core.plant) -> the bytes of its compiled module, for those of `modules` that are compiled
    (compiled now if the cache lacks them). Empty with `compiled` False, with QUADCOSIM_COMPILED=0 (`compiled`
    None), or when nothing could be compiled (the reason is logged once by `compile_laws`)."""
    if compiled is False or (compiled is None and not compiled_modules.enabled()):
        return {}
    laws = laws_of_this_build()
    found = {}
    for module in modules:
        path = laws.module_file("/".join(module.split(".")[1:]) + ".py")
        if path is not None:
            found[module] = path.read_bytes()
    return found


def laws_of_this_build() -> CompiledLaws:
    """compile_laws() once per source key and toolchain in this process (a build asks for every FMU)."""
    key = (source_key(PACKAGE_ROOT), os.environ.get("CC"), os.environ.get(compiled_modules.VARIABLE))
    if key not in _LAWS:
        _LAWS[key] = compile_laws()
    return _LAWS[key]


_LAWS: dict[tuple, CompiledLaws] = {}
