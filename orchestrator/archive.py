"""Byte-reproducible zip archives (.fmu, .ssp): the ground floor that the SSP writer, the container FMU and the
FMU builder share. Standard library only."""

from __future__ import annotations

import os
import stat
import tempfile
import zipfile
from pathlib import Path

#: the time stamp of every entry: the earliest a zip can hold, so that equal contents give equal bytes
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def write_zip(path: Path, files: dict[str, bytes]) -> Path:
    """Write a zip with sorted entries and fixed time stamps (byte-reproducible), atomically.

    Parameters:
        path: the archive to write (its folder is created); an existing file is replaced.
        files: archive name -> content.
    Returns: `path`.
    Raises: OSError when the folder cannot be written.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    # a unique temporary name: concurrent builds of the same file each replace it atomically
    fd, tmp_name = tempfile.mkstemp(prefix=path.name + ".", suffix=".part", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with zipfile.ZipFile(tmp, "w") as zf:
            for arc in sorted(files):
                info = zipfile.ZipInfo(arc, date_time=ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (stat.S_IFREG | 0o644) << 16
                info.create_system = 3  # unix, so the permissions above are read the same everywhere
                zf.writestr(info, files[arc], compresslevel=9)
        tmp.chmod(0o644)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
