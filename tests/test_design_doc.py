"""docs/design.md ships with the code, and every citation of it points to a section."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "design.md"
OLD = "SPEC " + "section"  # the old citation form (split so that this file passes)
CITE = re.compile(r"docs/design\.md §(\d+(?:\.\d+)?)|design §(\d+(?:\.\d+)?)")


def _sections() -> set[str]:
    heads = re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", DOC.read_text(encoding="utf-8"), re.M)
    return set(heads)


def _sources() -> list[Path]:
    out = []
    for folder in ("attgym", "baselines", "training", "bench", "tests"):
        out += sorted((ROOT / folder).rglob("*.py"))
    return [*out, ROOT / "README.md"]


def test_the_design_document_has_the_numbered_sections():
    sections = _sections()
    assert {str(n) for n in range(1, 11)} <= sections
    assert {"5.5", "6.4", "8.5"} <= sections  # quadrature, reproducibility, timing


def test_every_citation_points_to_a_section_of_the_design_document():
    sections = _sections()
    cited: dict[str, list[str]] = {}
    for path in _sources():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for m in CITE.finditer(line):
                cited.setdefault(m.group(1) or m.group(2), []).append(f"{path.name}:{n}")
            assert OLD not in line, f"{path}:{n} cites the old SPEC"
    assert sum(len(v) for v in cited.values()) > 80  # the code does cite it
    missing = {k: v[:3] for k, v in cited.items() if k not in sections}
    assert not missing, f"citations of sections that docs/design.md lacks: {missing}"
