"""Plain-text tables with aligned columns, for the console.

:func:`text_table` lays out the tables that ``attgym plan`` prints and the summary table
of :func:`attgym.benchmark.format_table`. This module imports nothing from attgym.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["text_table"]


def text_table(
    rows: Sequence[Sequence[Any]],
    headers: Sequence[str] | None = None,
    *,
    align: str | None = None,
) -> str:
    """Plain-text table with aligned columns (numbers right-aligned).

    Parameters
    ----------
    rows : sequence of sequences
        Cells; floats are printed with 6 significant digits, anything else with ``str``.
        Rows may be of different lengths.
    headers : sequence of str, optional
        A header row, followed by a rule of dashes.
    align : str, optional
        One letter a column, ``"l"`` (left) or ``"r"`` (right). Default: a column whose
        cells (below the header) all read as numbers is right-aligned, any other left.

    Returns
    -------
    str
        The lines joined by newlines, trailing spaces removed; ``""`` without rows or
        headers.
    """

    def cell(x: Any) -> str:
        if isinstance(x, float):
            return f"{x:.6g}"
        return str(x)

    table = [[cell(x) for x in r] for r in rows]
    if headers is not None:
        table.insert(0, list(headers))
    if not table:
        return ""
    widths = [
        max(len(r[c]) for r in table if c < len(r)) for c in range(max(len(r) for r in table))
    ]
    if align is None:
        right = [
            all(_looks_numeric(r[c]) for r in table[1 if headers else 0 :] if c < len(r))
            for c in range(len(widths))
        ]
    else:
        if len(align) != len(widths) or set(align) - {"l", "r"}:
            raise ValueError(
                f"align={align!r} must have one 'l' or 'r' for each of the {len(widths)} columns"
            )
        right = [a == "r" for a in align]
    lines = []
    for n, r in enumerate(table):
        parts = [(v.rjust(widths[c]) if right[c] else v.ljust(widths[c])) for c, v in enumerate(r)]
        lines.append("  ".join(parts).rstrip())
        if n == 0 and headers is not None:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _looks_numeric(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
