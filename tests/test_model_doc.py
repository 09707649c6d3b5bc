"""docs/model.md is the model the code cites: every section the repository cites is a heading of it, its
links resolve, and no file points a user at material that a clone of the repository does not have."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

from .conftest import REPO

MODEL = REPO / "docs" / "model.md"
#: where the code, the tests, the docs and the systems cite the model's sections
CITING = ("fmus", "orchestrator", "tests", "docs", "ssp", "benchmarks", "README.md", "pyproject.toml")
#: a citation "model §7" (or, before the rename, "SPEC §7"), with what follows it: "§14-§17", "§2, §7, §8",
#: "§7/§13", "§12 and §19"; a line break may sit between the word and the section
CITATION = re.compile(r"\b(?:SPEC|model)\s+§(\d+)((?:\s*(?:-|–|/|,|and)\s*§\d+)*)")
FOLLOWING = re.compile(r"(-|–|/|,|and)\s*§(\d+)")
SECTION = re.compile(r"^## (\d+)\. \S.*$", re.M)
#: what a clone does not have: the CI's shared folder and the specification the model was first written from
ABSENT = ("../shared", "SPEC.md", "SPEC §")  # the citations say "model §n" now
#: tests/conftest.py reaches the CI-only resources beside the repository (the Reference FMUs' sources)
MAY_NAME_SHARED = {Path("tests/conftest.py"), Path(__file__).relative_to(REPO)}
SKIPPED_DIRS = {".git", ".venv", "build", "results", "dist", "__pycache__", ".pytest_cache", ".hypothesis"}
BINARY = {".png", ".fmu", ".ssp", ".so", ".zip", ".parquet", ".pyc", ".o"}
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)


def text_files(*roots: str) -> list[Path]:
    """The repository's text files under `roots` (files or folders; all of it when none), not build outputs."""
    found = []
    for root in (REPO / r for r in roots) if roots else [REPO]:
        paths = [root] if root.is_file() else sorted(root.rglob("*"))
        for path in paths:
            rel = path.relative_to(REPO)
            if (path.is_file() and path.suffix not in BINARY and not SKIPPED_DIRS & set(rel.parts)
                    and not any(part.endswith(".egg-info") for part in rel.parts)):
                found.append(path)
    return found


def read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def cited_sections(text: str) -> set[int]:
    """Every section number a text cites, ranges expanded ("§14-§17" is 14, 15, 16, 17)."""
    cited = set()
    for match in CITATION.finditer(text):
        previous = int(match.group(1))
        cited.add(previous)
        for joint, number in FOLLOWING.findall(match.group(2)):
            n = int(number)
            cited.update(range(previous, n + 1) if joint in "-–" else (n,))
            previous = n
    return cited


def slug(heading: str) -> str:
    """The anchor MkDocs (Python-Markdown's toc) gives a heading: ASCII, lower case, punctuation dropped,
    spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading)
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings (headings inside fenced code are not headings)."""
    text = FENCE.sub("", read(path))
    return {slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+?)\s*#*$", text, re.M)}


def model_sections() -> list[int]:
    return [int(n) for n in SECTION.findall(read(MODEL))]


def test_the_model_has_sections_1_to_22_once_each_in_order():
    assert model_sections() == list(range(1, 23))


def test_every_cited_section_is_a_heading_of_the_model():
    sections = set(model_sections())
    cited: dict[int, list[str]] = {}
    for path in text_files(*CITING):
        for n in cited_sections(read(path)):
            cited.setdefault(n, []).append(str(path.relative_to(REPO)))
    assert len(cited) >= 15, "the code cites the model's sections: the pattern no longer finds them"
    missing = {n: files[:3] for n, files in cited.items() if n not in sections}
    assert not missing, f"cited sections that docs/model.md does not have: {missing}"


def test_the_citation_pattern_reads_ranges_and_lists():
    assert cited_sections("(model §14-§17), SPEC §2, §7, §8 and model §7/§13; model\n§19") == \
        {14, 15, 16, 17, 2, 7, 8, 13, 19}
    assert cited_sections("FMI 2.0 §2.1.3, SSP 1.0 §5.3.3") == set()  # other documents' sections


def test_the_model_refers_only_to_its_own_sections():
    text = FENCE.sub("", read(MODEL))
    referred = {int(n) for n in re.findall(r"§(\d+)", text)}
    assert referred and referred <= set(model_sections())


def test_no_file_points_at_what_a_clone_does_not_have():
    offenders = {str(path.relative_to(REPO)): [absent for absent in ABSENT if absent in read(path)]
                 for path in text_files() if path.relative_to(REPO) not in MAY_NAME_SHARED}
    offenders = {name: found for name, found in offenders.items() if found}
    assert not offenders, f"files that refer to what a clone does not have (cite docs/model.md): {offenders}"


def test_the_model_and_every_link_to_it_resolve():
    """What MkDocs --strict would refuse: a relative link to a missing file, or to a missing anchor."""
    sources = [MODEL] + [p for p in text_files("docs", "README.md") if p.suffix == ".md" and p != MODEL]
    checked = 0
    for source in sources:
        for target in LINK.findall(FENCE.sub("", read(source))):
            if re.match(r"[a-z]+:", target):
                continue  # an external address
            file_part, _, anchor = target.partition("#")
            resolved = (source.parent / file_part).resolve() if file_part else source
            if source != MODEL and resolved != MODEL:
                continue  # other pages' links are their own tests' business
            assert resolved.exists(), f"{source.relative_to(REPO)}: link to a missing file: {target}"
            if anchor and resolved.suffix == ".md":
                assert anchor in anchors(resolved), f"{source.relative_to(REPO)}: no heading for #{anchor}"
            checked += 1
    assert checked >= 5
