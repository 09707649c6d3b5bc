"""The one owner of temporary work folders: every verb and run makes its folders here and removes them.

A folder is `quadcosim-<purpose>-*` under TMPDIR (tempfile's choice), removed when its owner closes it,
also after a failure or Ctrl-C, so that every command leaves the temporary directory as it found it.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path


class WorkFolder:
    """A fresh temporary folder, removed with everything in it by `close()` (or at the end of a `with`)."""

    def __init__(self, purpose: str = "work", parent: Path | None = None) -> None:
        """`parent`: make the folder inside this one (e.g. a pool's folder that outlives killed workers)."""
        self.path = Path(tempfile.mkdtemp(prefix=f"quadcosim-{purpose}-", dir=parent))

    def sub(self, name: str) -> Path:
        """The path of `name` inside the folder (not created: extraction creates it)."""
        return self.path / name

    def close(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> "WorkFolder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __fspath__(self) -> str:
        return str(self.path)
