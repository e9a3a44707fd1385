"""The field-by-field mapping of records to and from JSON-able dicts (attgym/records.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest

from attgym.records import field_names, from_fields, key_problems, record_dict, to_json_value


@dataclass(frozen=True)
class Inner:
    a: float
    b: tuple[float, ...] = ()


@dataclass(frozen=True)
class Custom:
    x: int

    def to_dict(self) -> dict[str, Any]:
        return {"renamed": self.x}


@dataclass(frozen=True)
class Outer:
    name: str
    inner: Inner
    items: tuple[Inner, ...]
    custom: Custom
    table: dict[str, Any] = field(default_factory=dict)
    note: str | None = None


def _outer() -> Outer:
    return Outer(
        "o",
        Inner(0.1, (1.0, 2.0)),
        (Inner(1.5), Inner(2.5, (3.0,))),
        Custom(7),
        {"k": (1, 2), "arr": np.arange(3)},
    )


def test_record_dict_is_the_fields_in_order_with_nested_records() -> None:
    d = record_dict(_outer())
    assert list(d) == ["name", "inner", "items", "custom", "table", "note"]
    assert d == {
        "name": "o",
        "inner": {"a": 0.1, "b": [1.0, 2.0]},
        "items": [{"a": 1.5, "b": []}, {"a": 2.5, "b": [3.0]}],
        "custom": {"renamed": 7},  # a record's own to_dict wins
        "table": {"k": [1, 2], "arr": [0, 1, 2]},
        "note": None,
    }
    json.dumps(d, allow_nan=False)  # JSON-able


def test_record_dict_names_and_omit_none() -> None:
    o = _outer()
    assert list(record_dict(o, ("note", "name"))) == ["note", "name"]
    assert "note" not in record_dict(o, omit_none=("note",))
    assert record_dict(replace(o, note="n"), omit_none=("note",))["note"] == "n"


def test_to_json_value_numpy_and_plain_values() -> None:
    assert to_json_value(np.float64(0.1)) == 0.1 and type(to_json_value(np.float64(0.1))) is float
    assert type(to_json_value(np.int64(3))) is int
    assert to_json_value(np.array([[1.0, 2.0]])) == [[1.0, 2.0]]
    assert to_json_value(((1, 2), [3])) == [[1, 2], [3]]
    x = 0.1 + 0.2
    assert to_json_value(x) is x  # floats pass through unchanged
    assert to_json_value(Inner) is Inner  # a class is not a record


def test_from_fields_reads_converts_and_keeps_defaults() -> None:
    o = from_fields(
        Outer,
        {"name": "o", "inner": {"a": 1.0}, "items": [], "custom": 3, "extra": 1},
        {
            "inner": lambda v: from_fields(Inner, v),
            "items": tuple,
            "custom": Custom,
        },
    )
    assert o == Outer("o", Inner(1.0), (), Custom(3))
    assert from_fields(Inner, {"a": 1, "b": [1, 2]}, {"a": float}, default=tuple) == Inner(
        1.0, (1, 2)
    )


def test_from_fields_names_a_missing_field() -> None:
    with pytest.raises(KeyError, match="'a'"):
        from_fields(Inner, {"b": []})


def test_from_fields_converts_in_declaration_order() -> None:
    seen: list[str] = []

    def conv(name: str) -> Any:
        return lambda v: seen.append(name) or v

    from_fields(Inner, {"b": (), "a": 1.0}, {"a": conv("a"), "b": conv("b")})
    assert seen == ["a", "b"]


def test_field_names_and_key_problems() -> None:
    assert field_names(Outer) == ("name", "inner", "items", "custom", "table", "note")
    assert key_problems({"b": 1, "z": 2, "y": 3}, ("a", "b"), ("b", "a")) == (["y", "z"], ["a"])
    assert key_problems({"a": 1}, ("a",)) == ([], [])


@dataclass(frozen=True)
class Grouped:
    name: str
    left: Inner
    right: Inner
    tail: int = 0


KEYS = {"left": ("pair", "left"), "right": ("pair", "right"), "tail": "end"}


def test_keys_rename_and_nest_both_ways() -> None:
    g = Grouped("g", Inner(1.0), Inner(2.0), 3)
    d = record_dict(g, keys=KEYS)
    assert list(d) == ["name", "pair", "end"]
    assert d["pair"] == {"left": {"a": 1.0, "b": []}, "right": {"a": 2.0, "b": []}}
    inner = dict.fromkeys(("left", "right"), lambda v: from_fields(Inner, v, {"b": tuple}))
    assert from_fields(Grouped, d, inner, keys=KEYS) == g
    assert from_fields(Grouped, {k: d[k] for k in ("name", "pair")}, inner, keys=KEYS).tail == 0
    with pytest.raises(KeyError, match="'pair'"):
        from_fields(Grouped, {"name": "g"}, inner, keys=KEYS)


def test_from_fields_errors_are_those_of_indexing() -> None:
    with pytest.raises(TypeError, match="not subscriptable"):
        from_fields(Inner, None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="string indices"):
        from_fields(Inner, "ab")  # type: ignore[arg-type]
