"""One cached compile for every C artefact of the master (the step loop, the proxy of isolated FMUs).

A C source is compiled on first use with the machine's C compiler ($CC, else cc, else gcc) into
`<user cache>/quadcosim/native/<hash>/`, the hash covering the sources, the headers, the compiler command, the
flags and the platform; the compiler's temporary files stay in that folder.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def cache_folder() -> Path:
    """Where the compiled loop is kept: `<user cache>/quadcosim/native`."""
    import platformdirs

    return platformdirs.user_cache_path("quadcosim", appauthor=False) / "native"


def c_compiler() -> list[str] | None:
    """The C compiler command: $CC, else cc, else gcc; None when there is none."""
    named = os.environ.get("CC")
    if named:
        return named.split()
    for name in ("cc", "gcc"):
        if shutil.which(name):
            return [name]
    return None


def build_cached(compiler: list[str], sources: list[Path], target_name: str, flags: tuple[str, ...],
                 inputs: tuple[Path, ...] = ()) -> Path:
    """`compiler flags -o target sources` into `<cache folder>/<hash>/target_name`, unless it is there already.

    The hash covers the sources and `inputs` (headers), the compiler command, the flags and the platform;
    the compiler's temporary files stay in that folder. Returns: the path of the target.
    Raises: OSError when the compiler fails (its last words in the message)."""
    content = b"".join(Path(p).read_bytes() for p in (*sources, *inputs))
    key = hashlib.sha256(content + repr((compiler, flags, target_name, platform.machine(),
                                         sys.platform)).encode()).hexdigest()[:16]
    folder = cache_folder() / key
    target = folder / target_name
    if target.is_file():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="build-", dir=folder))  # the compiler's own temporary files go here too
    try:
        out = work / target_name
        done = subprocess.run([*compiler, *flags, "-o", str(out), *map(str, sources)], capture_output=True,
                              text=True, env={**os.environ, "TMPDIR": str(work)}, timeout=120)
        if done.returncode != 0:
            raise OSError(f"{compiler[0]} failed on {', '.join(map(str, sources))}: {done.stderr.strip()[-2000:]}")
        os.replace(out, target)  # atomic: a concurrent process sees the whole file or none
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target
