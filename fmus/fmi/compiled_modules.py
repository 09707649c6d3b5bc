"""The import hook of the compiled laws: a module's compiled twin where it loads, else its .py, said once.

The modules of the `fmus` package that have an augmenting `.pxd` beside their `.py` (the laws in `fmus/core`)
are compiled by `quadcosim build` (fmus/fmi/law_compiler.py) into extension modules;
the `.py` stays the source and the fallback. Two places load them, through the same `CompiledFinder`:

* an FMU: the compiled module sits next to its `.py` in the FMU's Python package tree
  (`resources/<bundle>/core/plant.cpython-311-x86_64-linux-gnu.so` beside `.../core/plant.py`), and the bundle's
  `__init__.py` installs the finder for the bundle's package;
* this package in a checkout or an installed wheel (`fmus/__init__.py`): the compiled modules are in the user
  cache, `<cache>/quadcosim/compiled/<key>/`, where `key` is the hash of the sources (`source_key`), so a
  compiled module never stands in for a `.py` that was edited after it was built. The FMI-free loops
  (fmus/core/closed_loop.py, realistic_loop.py, the studies) thus run the same compiled modules as the FMUs.

A compiled module that cannot load (built for another Python or another platform, a missing library, a stale
cimported module) gives way to its `.py`, which computes the same numbers more slowly. That is said once per
process: through `logging` here, and through the FMI logger of the first block instantiated afterwards
(`pending_notice`, read by fmus/fmi/slave.py). QUADCOSIM_COMPILED=0 in the environment makes every module load
from its `.py` (and `quadcosim build` leave the compiled modules out of the FMUs).

This module is pure Python and is never compiled itself: it is what loads the others.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import sys
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: "0" in the environment: the `.py` of every module, in FMUs and in this package
VARIABLE = "QUADCOSIM_COMPILED"
#: bump when the way modules are compiled changes what they compute or how they load (part of `source_key`)
SCHEME = "quadcosim-compiled-laws 1"
#: the suffix of this interpreter's extension modules, e.g. .cpython-311-x86_64-linux-gnu.so
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]
#: where `sys` keeps the process-wide records that a fallback has been said: the FMUs' (every FMU has its own copy
#: of this module; the FMUs of one process share one interpreter), and this package's own
_SAID_BY_FMUS = "_quadcosim_compiled_fallback"
_SAID_BY_PACKAGE = "_quadcosim_compiled_fallback_package"
#: the file that marks a cache folder whose modules are all compiled (written last)
COMPLETE = "complete"


def enabled() -> bool:
    """Whether compiled modules may be used (QUADCOSIM_COMPILED is not "0")."""
    return os.environ.get(VARIABLE, "1").strip() != "0"


def compiled_sources(package_dir: Path) -> list[Path]:
    """The `.py` files under `package_dir` that have an augmenting `.pxd` beside them (the compiled modules),
    sorted. A `.pxd` without a `.py` (declarations that others cimport) compiles into nothing itself."""
    return sorted(p.with_suffix(".py") for p in Path(package_dir).rglob("*.pxd") if p.with_suffix(".py").is_file())


def source_key(package_dir: Path) -> str:
    """The hash that names a set of compiled modules: every `.py` that is compiled and every `.pxd` of the package
    (a module's C code depends on the `.pxd` files it cimports), with their paths, the scheme and this
    interpreter's extension suffix."""
    package_dir = Path(package_dir)
    digest = hashlib.sha256(f"{SCHEME}\0{SUFFIX}\0".encode())
    for path in sorted([*compiled_sources(package_dir), *package_dir.rglob("*.pxd")]):
        digest.update(path.relative_to(package_dir).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


def cache_root() -> Path:
    """`<user cache>/quadcosim/compiled`: the compiled modules of this package, one folder per `source_key`."""
    import platformdirs

    return platformdirs.user_cache_path("quadcosim", appauthor=False) / "compiled"


def _say_once(message: str, record: str = _SAID_BY_FMUS) -> None:
    said = sys.__dict__.setdefault(record, [])
    if said:
        return
    said.append(message)
    log.info("%s", message)


def pending_notice() -> str | None:
    """The fallback message once per process for an FMI logger (fmus/fmi/slave.py), or None: no fallback, or
    already logged by a block."""
    said = sys.__dict__.get(_SAID_BY_FMUS)
    if not said or len(said) != 1:
        return None
    said.append("logged")
    return said[0]


class _CompiledOrSource(importlib.machinery.ExtensionFileLoader):
    """Loads the compiled module; if it cannot be created or executed, the `.py` instead (`fallback`)."""

    def __init__(self, name: str, path: str, source: str, record: str) -> None:
        super().__init__(name, path)
        self.source, self.record = source, record

    def create_module(self, spec: Any) -> Any:
        try:
            return super().create_module(spec)
        except Exception as error:  # ImportError, OSError from the dynamic loader: the .py will do
            self._failed = error
            return None  # the import system makes a plain module: exec_module runs the .py into it

    def exec_module(self, module: Any) -> None:
        failed = getattr(self, "_failed", None)
        if failed is None:
            try:
                super().exec_module(module)
                _drop_compiled_alias(module)
                return
            except Exception as error:
                failed = error
        self._fallback(module, failed)

    def _fallback(self, module: Any, error: BaseException) -> None:
        _say_once(f"compiled laws: {Path(self.path).name} cannot load ({type(error).__name__}: "
                  f"{str(error)[:200]}); running the .py modules instead (the same numbers, slower)", self.record)
        spec = importlib.util.spec_from_file_location(self.name, self.source)
        plain = importlib.util.module_from_spec(spec)
        sys.modules[self.name] = plain  # the import system returns what sys.modules holds after exec_module
        spec.loader.exec_module(plain)
        if module is not plain and getattr(module, "__spec__", None) is not None:
            _drop_compiled_alias(module)


def _drop_compiled_alias(module: Any) -> None:
    """A Cython module also enters itself in sys.modules under the name it was compiled as (fmus.core.plant): in
    an FMU's package (qcfmu_....core.plant) that entry would shadow this package's own module of that name."""
    for alias in [k for k, v in list(sys.modules.items()) if v is module and k != module.__name__]:
        del sys.modules[alias]


class CompiledFinder:
    """A meta path finder for the compiled modules of one package: `<package>.<sub>.<module>` is looked up as
    `<folder>/<sub>/<module><SUFFIX>` beside `<source>/<sub>/<module>.py` (folder = the source folder in an FMU,
    the cache folder in this package)."""

    def __init__(self, package: str, source_dir: Path, compiled_dir: Path | None,
                 record: str = _SAID_BY_FMUS) -> None:
        self.package, self.source_dir = package, Path(source_dir)
        self.compiled_dir = Path(compiled_dir) if compiled_dir is not None else None  # None: the .py only
        self._prefix, self.record = package + ".", record

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if not name.startswith(self._prefix):
            return None
        rel = name[len(self._prefix):].split(".")
        source = self.source_dir.joinpath(*rel).with_suffix(".py")
        if not source.is_file():
            return None  # a package (its __init__.py) or not ours: the usual finders
        if self.compiled_dir is None:  # QUADCOSIM_COMPILED=0: the .py, though Python's own finder prefers the .so
            return importlib.util.spec_from_file_location(name, str(source))
        compiled = self.compiled_dir.joinpath(*rel[:-1], rel[-1] + SUFFIX)
        if not compiled.is_file():
            others = sorted(p.name for p in compiled.parent.glob(rel[-1] + ".*.so")) if compiled.parent.is_dir() else []
            if others:  # compiled for another interpreter or platform
                _say_once(f"compiled laws: {others[0]} is not for this Python ({SUFFIX}); running the .py "
                          "modules instead (the same numbers, slower)", self.record)
            return None
        loader = _CompiledOrSource(name, str(compiled), str(source), self.record)
        return importlib.util.spec_from_file_location(name, str(compiled), loader=loader)


def install(package: str, source_dir: str | Path, compiled_dir: str | Path | None = None,
            record: str = _SAID_BY_FMUS) -> CompiledFinder | None:
    """Put a CompiledFinder for `package` (its source folder) first on sys.meta_path, once; returns it, or None when
    the folder is missing. With QUADCOSIM_COMPILED=0 (said once) the finder loads every module's `.py`. `compiled_dir` defaults to the source folder
    (an FMU); for this package it is the cache folder of its current sources."""
    source_dir = Path(source_dir)
    for finder in sys.meta_path:
        if isinstance(finder, CompiledFinder) and finder.package == package:
            return finder
    if not enabled():
        _say_once(f"compiled laws: {VARIABLE}=0, running the .py modules", record)
        folder = None  # a finder all the same: an FMU's compiled modules sit where Python's own finder looks
    else:
        folder = Path(compiled_dir) if compiled_dir is not None else source_dir
        if not folder.is_dir():
            return None
    finder = CompiledFinder(package, source_dir, folder, record)
    sys.meta_path.insert(0, finder)
    return finder


def install_for_package(package: str, package_dir: str | Path) -> CompiledFinder | None:
    """The hook of this package (called by fmus/__init__.py): the cache folder of its current sources, if `quadcosim
    build` has compiled them; otherwise the `.py` modules, said once (through `logging` only)."""
    package_dir = Path(package_dir)
    record = _SAID_BY_PACKAGE
    if not enabled():
        _say_once(f"compiled laws: {VARIABLE}=0, running the .py modules", record)
        return None  # nothing compiled beside this package's .py
    try:
        folder = cache_root() / source_key(package_dir)
    except (ImportError, OSError) as error:  # no platformdirs, an unreadable source: the .py modules
        _say_once(f"compiled laws: not looked up ({error}); running the .py modules", record)
        return None
    if not (folder / COMPLETE).is_file():
        _say_once(f"compiled laws: none for these sources in {folder.parent} (`quadcosim build` compiles them); "
                  "running the .py modules", record)
        return None
    return install(package, package_dir, folder, record)


def describe() -> str:
    """One line on how this package's laws run in this process (for a verb's log)."""
    said = sys.__dict__.get(_SAID_BY_PACKAGE)
    if said:
        return said[0]
    for finder in sys.meta_path:
        if isinstance(finder, CompiledFinder) and finder.record == _SAID_BY_PACKAGE and finder.compiled_dir:
            return f"compiled laws: from {finder.compiled_dir}"
    return "compiled laws: not installed; running the .py modules"
