"""The README's Layout table matches the tree.

Every path the table names (in backticks, in its first column or in its text: folders
such as ``attgym/envs/`` and files such as ``rollout.py`` inside a named folder) exists,
and every package under ``attgym/`` (a folder with ``__init__.py``) has a row.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def _layout_rows() -> list[tuple[str, str]]:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^## Layout\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert m, "README.md has no '## Layout' section"
    rows = []
    for line in m.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 2 or set(cells[0]) <= {"-", ":"} or cells[0] == "folder":
            continue
        rows.append((cells[0], cells[1]))
    return rows


def test_the_layout_table_is_there():
    rows = _layout_rows()
    assert len(rows) >= 8
    assert all(re.fullmatch(r"`[\w./-]+/`", folder) for folder, _ in rows), rows


def test_every_folder_and_file_the_layout_names_exists():
    missing = []
    for folder_cell, what in _layout_rows():
        folder = ROOT / folder_cell.strip("`")
        if not folder.is_dir():
            missing.append(folder_cell)
            continue
        for name in re.findall(r"`([\w/-]+\.(?:py|md))`", what):
            if not (folder / name).exists() and not (ROOT / name).exists():
                missing.append(f"{folder_cell} {name}")
        for name in re.findall(r"`([\w-]+/)`", what):
            if not (folder / name).is_dir():
                missing.append(f"{folder_cell} {name}")
    assert not missing, f"the README's Layout names paths that do not exist: {missing}"


def test_every_attgym_package_has_a_row():
    named = {folder.strip("`").rstrip("/") for folder, _ in _layout_rows()}
    packages = {
        str(p.parent.relative_to(ROOT))
        for p in (ROOT / "attgym").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert packages - named == set(), f"attgym packages missing from the Layout: {packages - named}"
