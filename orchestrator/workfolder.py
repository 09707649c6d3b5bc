"""The one owner of temporary work folders: every verb and run makes its folders here and removes them.

A folder is `quadcosim-<purpose>-*` under TMPDIR (tempfile's choice), removed when its owner closes it,
also after a failure or Ctrl-C, so that every command leaves the temporary directory as it found it.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


class WorkFolder:
    """A fresh temporary folder, removed with everything in it by `close()` (or at the end of a `with`)."""

    def __init__(self, purpose: str = "work", parent: Path | None = None) -> None:
        """`parent`: make the folder inside this one (e.g. a pool's folder that outlives killed workers)."""
        self.path = Path(tempfile.mkdtemp(prefix=f"quadcosim-{purpose}-", dir=parent))

    def sub(self, name: str) -> Path:
        """The path of `name` inside the folder (not created: extraction creates it)."""
        return self.path / name

    @contextmanager
    def as_temporary_directory(self) -> Iterator[Path]:
        """Make this folder the temporary directory while the block runs, for code that makes its own
        temporary folders and does not always remove them (fmpy's SSP runner after a failed step, ecos
        always): Python's `tempfile` (tempfile.tempdir) and C/C++ code (the TMPDIR variable, which
        std::filesystem::temp_directory_path reads at each call) alike. Both are process-wide: not for
        code that runs in other threads meanwhile."""
        old_env, old_tempdir = os.environ.get("TMPDIR"), tempfile.tempdir
        os.environ["TMPDIR"] = tempfile.tempdir = str(self.path)
        try:
            yield self.path
        finally:
            tempfile.tempdir = old_tempdir
            if old_env is None:
                os.environ.pop("TMPDIR", None)
            else:
                os.environ["TMPDIR"] = old_env

    def close(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> "WorkFolder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __fspath__(self) -> str:
        return str(self.path)
