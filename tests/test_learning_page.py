"""docs/learning.md quotes its tables from the curves that training.curves wrote."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "learning.md"
CURVES = sorted((ROOT / "docs" / "results" / "learning").rglob("curves.md"))
HEADER = "| group | seeds | steps | feasible success (last) |"


def _groups() -> dict[str, str]:
    """Group name -> its table row, over every curves.md (learned groups, not baselines)."""
    rows: dict[str, str] = {}
    for f in CURVES:
        for line in f.read_text().splitlines():
            m = re.match(r"\| ([^|]+) \| (\d+) \|", line)
            if m:
                rows.setdefault(m.group(1), line)
    return rows


def test_every_learned_row_of_the_page_is_a_row_of_its_curves():
    groups = _groups()
    text = PAGE.read_text()
    quoted = 0
    for table in text.split(HEADER)[1:]:
        for line in table.splitlines()[2:]:
            if not line.startswith("| "):
                break
            m = re.match(r"\| ([^|]+) \| (\d+) \|", line)
            if m:  # a learned group (seeds counted), not a fixed baseline
                assert m.group(1) in groups, f"docs/learning.md row {m.group(1)!r} has no curves"
                assert line == groups[m.group(1)], f"docs/learning.md row differs: {line}"
                quoted += 1
    assert quoted >= 4
