"""The user-facing pages: the README's length, links, wording, snippets and numbers.

The pages are ``README.md``, ``docs/*.md`` and the READMEs of ``training/``,
``baselines/`` and ``attgym/data/policies/``. Their relative links must point to files
(and headings) that exist, their prose is written for users (no tracker or notebook
vocabulary), the README's Python snippets run, and the results tables of the README
and ``docs/results.md`` carry the numbers of the generated reports in ``docs/results/``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [
    README,
    *sorted((ROOT / "docs").glob("*.md")),
    ROOT / "training" / "README.md",
    ROOT / "baselines" / "README.md",
    ROOT / "attgym" / "data" / "policies" / "README.md",
]
#: Pages other maintainers own; their links are checked, their wording is not.
WORDING_EXEMPT = {ROOT / "docs" / "design.md", ROOT / "docs" / "limits.md"}

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")
#: Words of an issue tracker or a lab notebook, not of a user's guide.
DENY = re.compile(
    r"\bissues?\b|\bnot met\b|\bblocked on\b|\bsessions?\b|\bquiet machine\b"
    r"|\bearlier runs? gave\b|\bhonest(ly)?\b|\bbefore this (change|commit)\b"
    r"|\bsince fixed\b|\bthe lead\b|\bnext piece of work\b",
    re.I,
)


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def _slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading."""
    text = CODE_SPAN.sub(lambda m: m.group(0).strip("`"), heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    return {_slug(h) for h in re.findall(r"^#{1,6} (.+)$", text, re.M)}


def _prose(path: Path) -> str:
    """The page without its code blocks and inline code."""
    return CODE_SPAN.sub("", FENCE.sub("", path.read_text(encoding="utf-8")))


def test_the_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= 160, f"README.md has {n} lines; move material to docs/"


def test_the_readme_links_the_docs_pages():
    linked = {m.group(1) for m in LINK.finditer(README.read_text(encoding="utf-8"))}
    for page in ("results", "usage", "learning", "performance"):
        assert f"docs/{page}.md" in linked, page


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_every_relative_link_points_to_an_existing_file(page):
    broken = []
    for target in LINK.findall(FENCE.sub("", page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        dest = (page.parent / file).resolve() if file else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(target)
    assert not broken, f"{_rel(page)} links to missing files or headings: {broken}"


@pytest.mark.parametrize("page", [p for p in PAGES if p not in WORDING_EXEMPT], ids=_rel)
def test_pages_are_written_for_users(page):
    text = _prose(page)
    hits = [
        f"line {text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}" for m in DENY.finditer(text)
    ]
    assert not hits, f"{_rel(page)} reads like a tracker or a notebook: {hits}"


@pytest.mark.parametrize("page", [README, ROOT / "docs" / "usage.md"], ids=_rel)
def test_the_python_snippets_run(page):
    text = page.read_text(encoding="utf-8")
    snippets = re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)
    assert snippets
    for code in snippets:
        exec(compile(code, _rel(page), "exec"), {"__name__": "__snippet__"})


# -- the results tables against the generated reports ---------------------------------------

NUMBER = re.compile(r"[-+]?\d+(?:,\d{3})*(?:\.\d+)?")


def _table_rows(text: str) -> list[list[str]]:
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) > 2 and not set(cells[0]) <= {"-", ":"}:
            rows.append(cells)
    return rows


def _report_rows(suite: str) -> dict[str, list[str]]:
    text = (ROOT / "docs" / "results" / suite / "report.md").read_text(encoding="utf-8")
    table = text.split("\n## ")[0]
    rows = _table_rows(table)[1:]  # after the header
    return {row[0].removesuffix(" (reference)"): row for row in rows}


def _check_table(text: str, suite: str) -> int:
    """Every number of each solver row is in the report's row of that solver."""
    report, checked = _report_rows(suite), 0
    for row in _table_rows(text):
        names = re.findall(r"`([\w-]+)`", row[0])
        if not names or names[0] not in report:
            continue
        expected = set(NUMBER.findall(" ".join(report[names[0]][1:])))
        for cell in row[1:]:
            missing = set(NUMBER.findall(cell)) - expected
            assert not missing, f"{suite} {names[0]}: {cell!r} not in the report ({missing})"
        checked += 1
    return checked


def test_the_readme_results_table_matches_the_test_report():
    text = README.read_text(encoding="utf-8")
    section = text.split("## Results", 1)[1].split("\n## ", 1)[0]
    assert _check_table(section, "test") >= 5


def test_the_results_page_matches_the_reports():
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    test_part = text.split("## `test`", 1)[1].split("\n## ", 1)[0]
    hard_part = text.split("## `hard`", 1)[1].split("\n## ", 1)[0]
    assert _check_table(test_part, "test") == len(_report_rows("test"))
    assert _check_table(hard_part, "hard") == len(_report_rows("hard"))
