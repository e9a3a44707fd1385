"""Frozen dataclass records to and from JSON-able dicts, field by field.

The records of attgym (scenarios, spacecraft, constraints, plans, benchmark results and
comparisons) serialise to dicts whose keys are their field names, in declaration order.
This module holds the mechanical part of that mapping, so that a record's ``to_dict`` and
``from_dict`` only spell out what is particular to it (a ``"schema"`` or ``"type"`` key,
renamed or grouped keys, validation of the keys on load):

* :func:`to_json_value` - one value in JSON-able form: a record through its own
  ``to_dict`` (or field by field), tuples and lists as lists, NumPy arrays and scalars as
  Python lists and numbers, mappings as new dicts; anything else as it is;
* :func:`record_dict` - a record's fields as a dict (some fields only, in a given order;
  fields that are ``None`` left out on request; a field under another key, or in a
  nested dict);
* :func:`from_fields` - a record from such a dict: each field read and converted;
* :func:`field_names`, :func:`key_problems` - the keys a record's dict may have, and the
  unknown and missing keys of a dict, for the record's own error messages.

Values are passed through unchanged otherwise (a float stays the same float), so the JSON
text of a record is what its fields hold. This module imports nothing from attgym.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Callable, Iterable, Mapping
from typing import Any, TypeVar

import numpy as np

__all__ = [
    "field_names",
    "from_fields",
    "key_problems",
    "record_dict",
    "to_json_value",
]

T = TypeVar("T")

#: Where a field is in the dict: a key, or the path of keys into nested dicts.
Key = str | tuple[str, ...]


def to_json_value(value: Any) -> Any:
    """The JSON-able form of one field's value.

    Parameters
    ----------
    value : Any

    Returns
    -------
    Any
        ``value.to_dict()`` for an object with a ``to_dict`` method, :func:`record_dict`
        for another dataclass instance, a list (entries converted) for a tuple, list or
        NumPy array, the Python number for a NumPy scalar, a new dict (values converted)
        for a mapping, and ``value`` itself otherwise.
    """
    to_dict = getattr(value, "to_dict", None)
    if callable(to_dict) and not isinstance(value, type):
        return to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return record_dict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple | list):
        return [to_json_value(v) for v in value]
    if isinstance(value, Mapping):
        return {k: to_json_value(v) for k, v in value.items()}
    return value


def field_names(cls: Any) -> tuple[str, ...]:
    """The names of a dataclass's fields set by its constructor, in declaration order.

    Parameters
    ----------
    cls : dataclass type or instance

    Returns
    -------
    tuple of str
    """
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def record_dict(
    obj: Any,
    names: Iterable[str] | None = None,
    *,
    omit_none: Iterable[str] = (),
    keys: Mapping[str, Key] | None = None,
) -> dict[str, Any]:
    """A dataclass record's fields as a JSON-able dict, keyed by field name.

    Parameters
    ----------
    obj : dataclass instance
    names : iterable of str, optional
        The fields to write, in this order; default all fields, in declaration order.
    omit_none : iterable of str
        Fields left out of the dict when they are ``None``.
    keys : mapping of str to str or tuple of str, optional
        Field name -> the key it is written under, or the path of keys of a nested dict
        (``("violations", "policy")``: ``d["violations"]["policy"]``, the nested dict
        placed where its first field comes); default the field's name.

    Returns
    -------
    dict
        ``{name: to_json_value(getattr(obj, name))}``.
    """
    fields = tuple(f.name for f in dataclasses.fields(obj)) if names is None else tuple(names)
    skip = frozenset(omit_none)
    where = keys or {}
    out: dict[str, Any] = {}
    for name in fields:
        v = getattr(obj, name)
        if v is None and name in skip:
            continue
        key = where.get(name, name)
        if isinstance(key, str):
            out[key] = to_json_value(v)
        else:
            node = out
            for k in key[:-1]:
                node = node.setdefault(k, {})
            node[key[-1]] = to_json_value(v)
    return out


def from_fields(
    cls: Callable[..., T],
    d: Mapping[str, Any],
    convert: Mapping[str, Callable[[Any], Any]] | None = None,
    *,
    default: Callable[[Any], Any] | None = None,
    keys: Mapping[str, Key] | None = None,
) -> T:
    """A dataclass record built from a dict keyed by field name (:func:`record_dict`'s).

    Fields are read in declaration order with ``d[key]``, each converted as it is read,
    so that an error is the one ``cls(f(d["a"]), g(d["b"]))`` would raise (on a missing
    key, a ``d`` that is not a mapping, a value that breaks a rule). Keys that are not
    fields are not read: a record that refuses them checks them first
    (:func:`key_problems`). The constructor validates the values.

    Parameters
    ----------
    cls : dataclass type
    d : mapping
        ``{field name: JSON value}``.
    convert : mapping of str to callable, optional
        Field name -> function of the JSON value (e.g. a nested record's ``from_dict``).
    default : callable, optional
        Applied to the values of the other fields (default: none, the value as it is).
    keys : mapping of str to str or tuple of str, optional
        Field name -> its key, or path of keys, in ``d`` (as in :func:`record_dict`).

    Returns
    -------
    object
        ``cls(**kwargs)``; a field with a default that ``d`` lacks keeps its default.

    Raises
    ------
    KeyError
        Naming a field without a default that ``d`` lacks.
    """
    conv = convert or {}
    where = keys or {}
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not f.init:
            continue
        key = where.get(f.name, f.name)
        try:
            v = d[key] if isinstance(key, str) else functools.reduce(operator.getitem, key, d)
        except KeyError:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise
            continue
        fn = conv.get(f.name, default)
        kw[f.name] = v if fn is None else fn(v)
    return cls(**kw)


def key_problems(
    d: Mapping[str, Any], known: Iterable[str], required: Iterable[str] = ()
) -> tuple[list[str], list[str]]:
    """The keys of ``d`` that are not known, and the required keys it lacks.

    Parameters
    ----------
    d : mapping
    known : iterable of str
        Every key ``d`` may have.
    required : iterable of str
        The keys ``d`` must have.

    Returns
    -------
    unknown : list of str
        Sorted.
    missing : list of str
        In the order of ``required``.
    """
    unknown = sorted(set(d) - set(known))
    missing = [k for k in required if k not in d]
    return unknown, missing
