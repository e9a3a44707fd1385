"""The type checks of attgym.model.limits: a bool is never a number, nor a number a bool."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np
import pytest

from attgym.model.limits import check_bool, is_bool, is_finite_real, is_integer, is_real

BOOLS = [True, False, np.bool_(True), np.bool_(False)]
INTS = [0, -3, 10**40, np.int64(5), np.uint8(2)]
FLOATS = [0.5, -1e300, np.float32(2.5), np.float64(1.0), Fraction(1, 3)]
NON_FINITE = [float("nan"), float("inf"), -np.inf, 10**400]
OTHER = [None, "1", b"1", [1], (1.0,), np.array(1), np.array([1.0]), 1j, object()]


@pytest.mark.parametrize("v", BOOLS)
def test_bools_are_bools_and_not_numbers(v: Any) -> None:
    assert is_bool(v)
    assert check_bool("flag", v) is bool(v)
    assert not is_integer(v) and not is_integer(v, numpy=False)
    assert not is_real(v) and not is_finite_real(v)


@pytest.mark.parametrize("v", INTS)
def test_integers(v: Any) -> None:
    assert is_integer(v) and is_real(v) and not is_bool(v)
    assert is_finite_real(v)
    assert is_integer(v, numpy=False) == isinstance(v, int)
    with pytest.raises(ValueError, match=r"^flag=.* must be a bool$"):
        check_bool("flag", v)


@pytest.mark.parametrize("v", FLOATS)
def test_reals(v: Any) -> None:
    assert is_real(v) and is_finite_real(v)
    assert not is_integer(v) and not is_bool(v)


@pytest.mark.parametrize("v", NON_FINITE)
def test_non_finite_reals(v: Any) -> None:
    assert is_real(v)
    assert not is_finite_real(v)  # an integer too large for a float too


@pytest.mark.parametrize("v", OTHER)
def test_other_values_are_none_of_them(v: Any) -> None:
    assert not is_bool(v) and not is_integer(v) and not is_real(v) and not is_finite_real(v)
    with pytest.raises(ValueError, match="must be a bool"):
        check_bool("flag", v)
