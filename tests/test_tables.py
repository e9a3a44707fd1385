"""Plain-text tables (attgym/tables.py)."""

from __future__ import annotations

import pytest

from attgym.tables import text_table


def test_numbers_right_text_left_and_a_rule_under_the_header() -> None:
    out = text_table([("a", 1.5, "x"), ("bbb", 20, "yy")], ["name", "value", "t"])
    assert out.splitlines() == [
        "name  value  t",
        "----  -----  --",
        "a       1.5  x",
        "bbb      20  yy",
    ]


def test_floats_with_six_digits_and_ragged_rows() -> None:
    assert text_table([(1 / 3,), ("long text", 2)]) == "0.333333\nlong text  2"


def test_explicit_alignment() -> None:
    out = text_table([("1", "x")], ["h", "hh"], align="lr")
    assert out.splitlines() == ["h  hh", "-  --", "1   x"]
    with pytest.raises(ValueError, match="one 'l' or 'r' for each of the 2 columns"):
        text_table([("1", "x")], align="l")
    with pytest.raises(ValueError, match="align="):
        text_table([("1", "x")], align="lc")


def test_empty() -> None:
    assert text_table([]) == ""
    assert text_table([], ["a", "bb"]) == "a  bb\n-  --"
