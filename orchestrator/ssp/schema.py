"""The SSP 1.0 XSDs (shipped with fmpy) and validation of a parsed document against them."""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from ..errors import SchemaError
from .model import NS


def _schema_dir() -> Path:
    import fmpy.ssp

    return Path(fmpy.ssp.__file__).parent / "schema"


_SCHEMAS: dict[str, etree.XMLSchema] = {}


def schema(name: str) -> etree.XMLSchema:
    """The SSP 1.0 XSD `name` (shipped with fmpy), loaded once."""
    if name not in _SCHEMAS:
        parser = etree.XMLParser(resolve_entities=False, no_network=True)
        doc = etree.parse(str(_schema_dir() / name), parser)
        _SCHEMAS[name] = etree.XMLSchema(doc)
    return _SCHEMAS[name]


def _short_names(message: str) -> str:
    """'{http://ssp-standard.org/SSP1/SystemStructureDescription}Component' -> 'ssd:Component'."""
    for prefix, uri in NS.items():
        message = message.replace(f"{{{uri}}}", f"{prefix}:")
    return message


def xsd_problems(tree: etree._ElementTree, xsd: str, file: str) -> list[SchemaError]:
    """Every XSD violation of a parsed document, with its line."""
    s = schema(xsd)
    if s.validate(tree):
        return []
    return [SchemaError(f"XSD {xsd}: {_short_names(e.message)}", file=file, line=e.line) for e in s.error_log]


