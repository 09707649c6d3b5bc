"""python -m orchestrator.project [ssp_dir]: regenerate ssp/ from the blocks' declarations."""

import sys
from pathlib import Path

from .files import write_project_files

for p in write_project_files(Path(sys.argv[1] if len(sys.argv) > 1 else "ssp")):
    print(p)  # noqa: T201 (a maintainer's script)
