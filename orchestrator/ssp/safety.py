"""Untrusted input: XML without entities or network, and zip archives that cannot escape or explode.

Every XML document the orchestrator reads (.ssd, .ssv, modelDescription.xml) goes through
`parse_xml`; every archive (.ssp, .fmu) through `safe_extract`.
"""

from __future__ import annotations

import os
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from lxml import etree

from ..errors import SspError, UnsafeArchiveError

#: Default limits for one archive; QUADCOSIM_MAX_UNPACKED_BYTES / QUADCOSIM_MAX_ENTRIES override them.
MAX_UNPACKED_BYTES = 512 * 1024 * 1024
MAX_ENTRIES = 10000
MAX_XML_BYTES = 64 * 1024 * 1024


def _limit(variable: str, default: int) -> int:
    """A limit from the environment, read at each call so that a run's environment applies."""
    text = os.environ.get(variable)
    if text is None or not text.strip():
        return default
    try:
        value = int(text)
    except ValueError:
        raise UnsafeArchiveError(f"{variable}={text!r} is not a whole number of bytes or entries") from None
    if value <= 0:
        raise UnsafeArchiveError(f"{variable}={text!r} must be positive")
    return value

_PARSER = etree.XMLParser(
    resolve_entities=False,  # no entity expansion (billion laughs) and no external entities (XXE)
    no_network=True,
    load_dtd=False,
    dtd_validation=False,
    huge_tree=False,
    remove_blank_text=False,
)


_CODECS = ("utf-8", "utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")


def parse_xml(source: Path | bytes, *, name: str | os.PathLike | None = None) -> etree._ElementTree:
    """Parse an XML file or bytes; refuse DTDs, entity declarations and malformed XML with a clear message."""
    label = str(name if name is not None else source)
    if isinstance(source, (bytes, bytearray)):
        data = bytes(source)
    else:
        path = Path(source)
        try:
            if path.stat().st_size > MAX_XML_BYTES:
                raise UnsafeArchiveError(f"XML file is larger than {MAX_XML_BYTES} bytes", file=label)
            data = path.read_bytes()
        except OSError as error:
            raise SspError(f"cannot read the file: {error.strerror or error}", file=label) from None
    lowered = data.lower()  # the test below also runs on the parsed tree, for encodings not listed here
    if any(word.encode(codec) in lowered for word in ("<!doctype", "<!entity") for codec in _CODECS):
        raise UnsafeArchiveError("DOCTYPE/ENTITY declarations are not allowed (external entities, entity expansion)",
                                 file=label)
    try:
        root = etree.fromstring(data, _PARSER, base_url=None)
    except etree.XMLSyntaxError as error:
        line = error.lineno if error.lineno else None
        raise SspError(f"malformed XML: {error.msg}", file=label, line=line) from None
    except ValueError as error:  # e.g. an encoding lxml does not know
        raise SspError(f"malformed XML: {error}", file=label) from None
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:  # the byte test misses UTF-16 and the like
        raise UnsafeArchiveError("DOCTYPE/ENTITY declarations are not allowed (external entities, entity expansion)",
                                 file=label)
    return tree


def _check_member(info: zipfile.ZipInfo, archive: str) -> PurePosixPath:
    name = info.filename
    if "\\" in name:
        raise UnsafeArchiveError(f"entry {name!r} uses backslashes", file=archive)
    path = PurePosixPath(name)
    if path.is_absolute() or (path.parts and ":" in path.parts[0]):
        raise UnsafeArchiveError(f"entry {name!r} has an absolute path", file=archive)
    if ".." in path.parts:
        raise UnsafeArchiveError(f"entry {name!r} climbs out of the archive with '..' (zip slip)", file=archive)
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise UnsafeArchiveError(f"entry {name!r} is a symbolic link", file=archive)
    if stat.S_IFMT(mode) and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):  # no type bits: a plain file
        raise UnsafeArchiveError(f"entry {name!r} is not a regular file or folder", file=archive)
    return path


def safe_extract(archive: Path, dest: Path, *, max_bytes: int | None = None, max_entries: int | None = None) -> Path:
    """Extract `archive` into the new or empty folder `dest`, refusing zip slip, links and zip bombs."""
    archive = Path(archive)
    label = str(archive)
    max_bytes = _limit("QUADCOSIM_MAX_UNPACKED_BYTES", MAX_UNPACKED_BYTES) if max_bytes is None else max_bytes
    max_entries = _limit("QUADCOSIM_MAX_ENTRIES", MAX_ENTRIES) if max_entries is None else max_entries
    try:
        zf = zipfile.ZipFile(archive)
    except FileNotFoundError:
        raise SspError("file not found", file=label) from None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise SspError(f"not a readable zip archive ({error})", file=label) from None
    with zf:
        infos = zf.infolist()
        if len(infos) > max_entries:
            raise UnsafeArchiveError(f"archive has {len(infos)} entries (limit {max_entries})", file=label)
        members = [(info, _check_member(info, label)) for info in infos]
        declared = sum(info.file_size for info in infos)
        if declared > max_bytes:
            raise UnsafeArchiveError(f"archive would unpack to {declared} bytes (limit {max_bytes}; "
                                     "set QUADCOSIM_MAX_UNPACKED_BYTES to raise it)", file=label)
        dest = Path(dest)
        dest.mkdir(parents=True, exist_ok=True)
        root = dest.resolve()
        try:
            _extract_members(zf, members, root, max_bytes, label)
        except (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError, NotImplementedError) as error:
            # a corrupt or lying entry (bad CRC, truncated data), encryption, an unknown compression
            raise UnsafeArchiveError(f"corrupt or unsupported archive entry ({error})", file=label) from None
        except OSError as error:  # e.g. an entry that is a file in one place and a folder in another
            raise UnsafeArchiveError(f"cannot unpack the archive: {error.strerror or error}", file=label) from None
    return dest


def _extract_members(zf: zipfile.ZipFile, members: list[tuple[zipfile.ZipInfo, PurePosixPath]], root: Path,
                     max_bytes: int, label: str) -> None:
    written = 0
    for info, rel in members:
        target = (root / Path(*rel.parts)) if rel.parts else root
        if not target.resolve().is_relative_to(root):
            raise UnsafeArchiveError(f"entry {info.filename!r} resolves outside the extraction folder", file=label)
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            out = open(target, "xb")
        except FileExistsError:
            raise UnsafeArchiveError(f"entry {info.filename!r} appears twice", file=label) from None
        with zf.open(info) as src, out:
            while True:
                chunk = src.read(1 << 20)
                if not chunk:
                    break
                written += len(chunk)
                if written > max_bytes:  # headers can lie: count what is really inflated
                    raise UnsafeArchiveError(f"archive inflates beyond {max_bytes} bytes (zip bomb?); "
                                             "set QUADCOSIM_MAX_UNPACKED_BYTES to raise the limit", file=label)
                out.write(chunk)
