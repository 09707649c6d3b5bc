"""Untrusted .ssp and .fmu archives and XML: zip slip, absolute paths, symbolic links, zip bombs, external
entities and entity expansion are refused with a clear message, and nothing is written anywhere.

Every malicious archive is built here from the project's own .ssp and FMUs plus one bad entry.
"""

from __future__ import annotations

import functools
import stat
import struct
import uuid
import warnings
import zipfile
from pathlib import Path

import pytest

from orchestrator.errors import QuadcosimError, UnsafeArchiveError
from orchestrator.ssp.safety import parse_xml

from .conftest import REPO
from .helpers import SSD, Sandbox, edited_copy

SSD_TEXT = (REPO / "ssp" / "SystemStructure.ssd").read_text()


def entry(name: str, mode: int = stat.S_IFREG | 0o644) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.create_system = 3  # unix: the mode bits below are meant as such
    info.external_attr = mode << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


def copy_with(source: Path, target: Path, extra: list[tuple[zipfile.ZipInfo | str, bytes]],
              replace: dict[str, bytes] | None = None) -> Path:
    """`source` archive with its entries (some replaced) and then the `extra` ones."""
    replace = replace or {}
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info, replace.get(info.filename, src.read(info)))
        for info, data in extra:
            dst.writestr(info, data)
    return target


def escape_targets(box: Sandbox) -> list[Path]:
    """Where zip-slip entries of the tests point: the sandbox root and the system's /tmp."""
    return [box.root / "escaped.txt", Path("/tmp") / f"quadcosim-escaped-{uuid.uuid4().hex}.txt"]


@pytest.fixture(scope="module")
def ssp(built) -> Path:
    return built / "quadrotor.ssp"


SLIPS = {  # the entry's name, given the absolute target; the relative ones climb from TMPDIR/<work>/ssp to the root
    "dot-dot": lambda absolute: "../../../escaped.txt",
    "dot-dot-inside": lambda absolute: "resources/../../../../escaped.txt",
    "absolute": lambda absolute: str(absolute),
    "backslashes": lambda absolute: "..\\..\\..\\escaped.txt",
}
SLIP_MESSAGES = {"dot-dot": "climbs out of the archive with '..' (zip slip)",
                 "dot-dot-inside": "climbs out of the archive with '..' (zip slip)",
                 "absolute": "has an absolute path", "backslashes": "uses backslashes"}


@pytest.mark.parametrize("kind", SLIPS)
def test_zip_slip_in_an_ssp_is_refused_and_writes_nothing(ssp, tmp_path, capsys, monkeypatch, kind):
    box = Sandbox(tmp_path)
    targets = escape_targets(box)
    name = SLIPS[kind](targets[1])
    evil = copy_with(ssp, tmp_path / "evil.ssp", [(entry(name), b"pwned")])
    message = f"{evil}: entry {name!r} {SLIP_MESSAGES[kind]}"
    box.main("validate", str(evil), capsys=capsys, monkeypatch=monkeypatch).refused(2, message)
    assert not any(t.exists() for t in targets)
    if kind == "dot-dot":
        box.run("run", str(evil), "--stop-time", "0.01", "--out", "out", "--quiet").refused(2, message)
        assert not any(t.exists() for t in targets)
        assert not box.out.exists()


def test_zip_slip_in_an_fmu_named_by_an_ssd_is_refused(built, tmp_path):
    box = Sandbox(tmp_path)
    target = escape_targets(box)[0]
    evil = copy_with(built / "fmus" / "QuadrotorPlant.fmu", tmp_path / "Plant.fmu",
                     [(entry("resources/../../../../escaped.txt"), b"pwned")])
    path = edited_copy(tmp_path, lambda r: next(c for c in r.iter(f"{SSD}Component")
                                                if c.get("name") == "Plant").set("source", str(evil)))
    box.run("run", str(path), "--out", "out", "--quiet").refused(
        2, f"component 'Plant': {evil}: entry 'resources/../../../../escaped.txt' climbs out")
    assert not target.exists()


def test_an_fmu_inside_an_ssp_is_checked_as_well(ssp, built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    plant = copy_with(built / "fmus" / "QuadrotorPlant.fmu", tmp_path / "Plant.fmu",
                      [(entry("link", stat.S_IFLNK | 0o777), b"/etc/passwd")])
    evil = copy_with(ssp, tmp_path / "nested.ssp", [], replace={"resources/QuadrotorPlant.fmu": plant.read_bytes()})
    box.main("validate", str(evil), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, "component 'Plant':", "resources/QuadrotorPlant.fmu: entry 'link' is a symbolic link")


@pytest.mark.parametrize("mode, message", [(stat.S_IFLNK | 0o777, "is a symbolic link"),
                                           (stat.S_IFIFO | 0o644, "is not a regular file or folder"),
                                           (stat.S_IFCHR | 0o644, "is not a regular file or folder")],
                         ids=["symlink", "fifo", "device"])
def test_links_and_special_files_are_refused(ssp, tmp_path, capsys, monkeypatch, mode, message):
    box = Sandbox(tmp_path)
    evil = copy_with(ssp, tmp_path / "links.ssp", [(entry("resources/shadow", mode), b"/etc/shadow")])
    box.main("run", str(evil), "--out", "out", "--quiet", capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{evil}: entry 'resources/shadow' {message}")


def test_zip_bomb_is_refused_before_inflating(ssp, built, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    bomb = copy_with(ssp, tmp_path / "bomb.ssp", [(entry("resources/zeros.bin"), bytes(8 * 1024 * 1024))])
    assert bomb.stat().st_size < ssp.stat().st_size + 64 * 1024  # 8 MiB of zeros deflate to a few kB

    def unpacked(archive) -> int:
        with zipfile.ZipFile(archive) as zf:
            return sum(i.file_size for i in zf.infolist())

    limit = str(2 * max(unpacked(ssp), unpacked(built / "fmus" / "QuadrotorPlant.fmu")))  # room for the real content
    assert unpacked(bomb) > int(limit)
    box.main("validate", str(ssp), capsys=capsys, monkeypatch=monkeypatch,
             env={"QUADCOSIM_MAX_UNPACKED_BYTES": limit}).refused(0, "no problems found")
    box.run("run", str(bomb), "--out", "out", "--quiet", env={"QUADCOSIM_MAX_UNPACKED_BYTES": limit}).refused(
        2, f"{bomb}: archive would unpack to", f"bytes (limit {limit}; set QUADCOSIM_MAX_UNPACKED_BYTES to raise it)")


def _lie_about_size(archive: Path, name: str, size: int) -> None:
    """Patch the uncompressed size of entry `name` in both headers, as a crafted bomb would."""
    data = bytearray(archive.read_bytes())
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo(name)
    local = info.header_offset
    assert data[local:local + 4] == b"PK\x03\x04"
    struct.pack_into("<I", data, local + 22, size)
    central = data.find(b"PK\x01\x02")
    while central != -1:  # the central directory record of that entry
        if data[central + 46:central + 46 + len(name)] == name.encode():
            struct.pack_into("<I", data, central + 24, size)
            break
        central = data.find(b"PK\x01\x02", central + 4)
    archive.write_bytes(bytes(data))
    with zipfile.ZipFile(archive) as zf:
        assert zf.getinfo(name).file_size == size


def test_a_bomb_whose_headers_lie_is_stopped_while_inflating(ssp, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    liar = copy_with(ssp, tmp_path / "liar.ssp", [(entry("resources/zeros.bin"), bytes(8 * 1024 * 1024))])
    _lie_about_size(liar, "resources/zeros.bin", 100)
    box.main("validate", str(liar), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{liar}: corrupt or unsupported archive entry", "Bad CRC-32 for file 'resources/zeros.bin'")


def test_an_archive_with_too_many_entries_is_refused(ssp, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    many = copy_with(ssp, tmp_path / "many.ssp", [(entry(f"resources/f{i}.txt"), b"") for i in range(50)])
    with zipfile.ZipFile(many) as zf:
        count = len(zf.infolist())
    box.main("validate", str(many), capsys=capsys, monkeypatch=monkeypatch, env={"QUADCOSIM_MAX_ENTRIES": "40"}).refused(
        2, f"{many}: archive has {count} entries (limit 40)")


def test_a_bad_limit_in_the_environment_is_reported(ssp, tmp_path, capsys, monkeypatch):
    Sandbox(tmp_path).main("validate", str(ssp), capsys=capsys, monkeypatch=monkeypatch,
                           env={"QUADCOSIM_MAX_UNPACKED_BYTES": "lots"}).refused(
        2, "QUADCOSIM_MAX_UNPACKED_BYTES='lots' is not a whole number")


def test_corrupt_archives_are_refused(ssp, tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    validate = functools.partial(box.main, "validate", capsys=capsys, monkeypatch=monkeypatch)
    truncated = tmp_path / "truncated.ssp"
    truncated.write_bytes(ssp.read_bytes()[: ssp.stat().st_size // 2])
    validate(str(truncated)).refused(2, f"{truncated}: not a readable zip archive")
    clash = copy_with(ssp, tmp_path / "clash.ssp", [(entry("resources/Plant.ssv/inner.txt"), b"x")])
    validate(str(clash)).refused(2, f"{clash}: cannot unpack the archive")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile warns about the duplicate name it writes
        twice = copy_with(ssp, tmp_path / "twice.ssp", [(entry("resources/Plant.ssv"), b"<x/>")])
    validate(str(twice)).refused(2, f"{twice}: entry 'resources/Plant.ssv' appears twice")


# ---- XML: external entities (XXE) and entity expansion ---------------------------------------------------
def xxe_ssd(secret: Path) -> str:
    head, rest = SSD_TEXT.split("\n", 1)
    return (f'{head}\n<!DOCTYPE ssd:SystemStructureDescription [<!ENTITY leak SYSTEM "file://{secret}">]>\n'
            + rest.replace('description="Fig. 3:', 'description="&leak; Fig. 3:', 1))


def billion_laughs(root_line: str) -> str:
    lol = ['<!ENTITY lol0 "lol">'] + [f'<!ENTITY lol{i} "{("&lol%d;" % (i - 1)) * 10}">' for i in range(1, 10)]
    return f"<!DOCTYPE lolz [{''.join(lol)}]>\n{root_line}"


@pytest.fixture
def secret(tmp_path) -> Path:
    path = tmp_path / "secret.txt"
    path.write_text("TOP-SECRET-42")
    return path


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16"])
def test_xxe_in_an_ssd_is_refused(built, tmp_path, capsys, monkeypatch, secret, encoding):
    box = Sandbox(tmp_path)
    path = tmp_path / "xxe.ssd"
    path.write_bytes(xxe_ssd(secret).replace("encoding='UTF-8'", f"encoding='{encoding.upper()}'").encode(encoding))
    for verb in (("validate", str(path)), ("run", str(path), "--out", "out", "--quiet")):
        done = box.main(*verb, capsys=capsys, monkeypatch=monkeypatch).refused(
            2, f"{path}: DOCTYPE/ENTITY declarations are not allowed")
        assert "TOP-SECRET" not in done.text


def test_billion_laughs_in_an_ssv_is_refused(built, tmp_path):
    box = Sandbox(tmp_path)
    ssv_text = (REPO / "ssp" / "parameters" / "Plant.ssv").read_text()
    head, rest = ssv_text.split("\n", 1)
    ssv = tmp_path / "Plant.ssv"
    ssv.write_text(head + "\n" + billion_laughs(rest.replace('description="Table 1', 'description="&lol9; Table 1')))
    path = edited_copy(tmp_path, lambda r: next(c for c in r.iter(f"{SSD}Component") if c.get("name") == "Plant")
                       .find(f"{SSD}ParameterBindings/{SSD}ParameterBinding").set("source", str(ssv)))
    box.run("run", str(path), "--out", "out", "--quiet").refused(
        2, f"{ssv}: DOCTYPE/ENTITY declarations are not allowed")


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16"])
def test_xxe_in_a_model_description_is_refused(built, tmp_path, capsys, monkeypatch, secret, encoding):
    box = Sandbox(tmp_path)
    source = built / "fmus" / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(source) as zf:
        md = zf.read("modelDescription.xml").decode("utf-8")
    head, rest = md.split("\n", 1)
    head = head.replace("encoding='UTF-8'", f"encoding='{encoding.upper()}'")
    evil_md = (f'{head}\n<!DOCTYPE fmiModelDescription [<!ENTITY leak SYSTEM "file://{secret}">]>\n'
               + rest.replace('description="', 'description="&leak; ', 1))
    evil = copy_with(source, tmp_path / "Plant.fmu", [], replace={"modelDescription.xml": evil_md.encode(encoding)})
    path = edited_copy(tmp_path, lambda r: next(c for c in r.iter(f"{SSD}Component")
                                                if c.get("name") == "Plant").set("source", str(evil)))
    done = box.main("run", str(path), "--out", "out", "--quiet", capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{evil}!/modelDescription.xml: DOCTYPE/ENTITY declarations are not allowed")
    assert "TOP-SECRET" not in done.text


def test_the_parser_itself_neither_expands_nor_fetches(tmp_path, secret):
    """Below the DOCTYPE refusal: a document that got past it would still not pull in anything."""
    from orchestrator.ssp import safety

    hidden = f'<!DOCTYPE r [<!ENTITY leak SYSTEM "file://{secret}">]><r>&leak;</r>'.encode("utf-16")
    with pytest.raises(UnsafeArchiveError):
        parse_xml(hidden, name="hidden.xml")
    from lxml import etree

    root = etree.fromstring(hidden, safety._PARSER)
    assert "TOP-SECRET" not in etree.tostring(root, encoding="unicode")
    laughs = billion_laughs("<r>&lol9;</r>").encode()
    try:
        root = etree.fromstring(laughs, safety._PARSER)
    except etree.XMLSyntaxError as error:  # libxml2's own guard may refuse it outright
        assert "amplification" in str(error) or "entity" in str(error).lower()
    else:
        assert len(etree.tostring(root)) < 1000  # 10^9 'lol's unexpanded
    for bad in (b"<r>&undeclared;</r>", b"\xff\xfe\x00garbage"):
        with pytest.raises(QuadcosimError):
            parse_xml(bad, name="bad.xml")
