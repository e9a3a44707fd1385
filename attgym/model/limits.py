"""Physical ranges of the inputs, and the checks that enforce them (docs/limits.md).

Every number of a :class:`attgym.Scenario` and a :class:`attgym.Spacecraft` is checked
against a range when the object is built, so that no later step (planning, the cost
integrals, the environment's rewards and observations) can overflow, divide by zero or
return NaN. The ranges are wide, well beyond any real spacecraft's values, and each is
tested at its ends (tests/test_limits.py fuzzes inside and outside them).

================================  ======================  ==============================
quantity                          range                   unit
================================  ======================  ==============================
``sigma_BN_start``, ``_goal``     any finite 3-vector     - (stored as the short set)
``omega_BN_B_start``, ``_goal``   ``|omega| <= 1``        rad/s (norm)
``Omega_start`` (each wheel)      ``|Omega| <= 1000``     rad/s (about 9550 rpm)
``omega_avg``                     ``[1e-4, 1]``           rad/s
``N``                             integer ``[2, 20]``     grid nodes per semi-axis
``samples``                       integer ``[10, 10000]`` cost samples
``n_ctrl``                        integer ``[5, 200]``    control points (or omitted)
``eta``                           ``[0, 1]``              -
``I_B`` eigenvalues               ``[1e-5, 1e9]``         kg m^2
``I_ws``, ``I_wt``                ``[1e-9, 1e3]``         kg m^2
cone ``half_angle_deg``           open ``(0, 180)``       deg
boresights, directions            finite, non-zero        - (stored normalised)
================================  ======================  ==============================

The type checks of attgym's other arguments are here too: :func:`is_bool`,
:func:`is_integer`, :func:`is_real` and :func:`is_finite_real` (a bool is never taken for
a number, nor a number for a bool), and :func:`check_bool` for flags.

This module imports nothing from attgym.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "I_B_EIG_MAX",
    "I_B_EIG_MIN",
    "I_W_MAX",
    "I_W_MIN",
    "N_CTRL_MAX",
    "N_CTRL_MIN",
    "N_MAX",
    "N_MIN",
    "OMEGA_AVG_MAX",
    "OMEGA_AVG_MIN",
    "OMEGA_BODY_MAX",
    "OMEGA_WHEEL_MAX",
    "SAMPLES_MAX",
    "SAMPLES_MIN",
    "check_bool",
    "integer_in",
    "is_bool",
    "is_finite_real",
    "is_integer",
    "is_real",
    "real_array",
    "real_in",
    "short_repr",
]

#: Body rate at start and goal, rad/s (norm of ``omega_BN_B``).
OMEGA_BODY_MAX = 1.0
#: Wheel speed relative to the body, rad/s (each wheel).
OMEGA_WHEEL_MAX = 1000.0
#: Mean body rate of the time law, rad/s.
OMEGA_AVG_MIN, OMEGA_AVG_MAX = 1e-4, 1.0
#: Grid nodes per semi-axis (docs/design.md §3).
N_MIN, N_MAX = 2, 20
#: Cost samples per integral.
SAMPLES_MIN, SAMPLES_MAX = 10, 10000
#: Control points of the least-squares fit (degree 4 needs 5).
N_CTRL_MIN, N_CTRL_MAX = 5, 200
#: Principal moments of the hub inertia, kg m^2.
I_B_EIG_MIN, I_B_EIG_MAX = 1e-5, 1e9
#: Wheel inertias about the spin and a transverse axis, kg m^2.
I_W_MIN, I_W_MAX = 1e-9, 1e3


def is_bool(value: Any) -> bool:
    """Whether ``value`` is a bool (Python or NumPy).

    Parameters
    ----------
    value : Any

    Returns
    -------
    bool
    """
    return isinstance(value, bool | np.bool_)


def is_integer(value: Any, *, numpy: bool = True) -> TypeGuard[int]:
    """Whether ``value`` is an integer, not a bool.

    Parameters
    ----------
    value : Any
    numpy : bool
        Also NumPy integers (any :class:`numbers.Integral`); ``False``: Python ints only.

    Returns
    -------
    bool
        (For type checkers, a NumPy integer counts as an ``int``.)
    """
    if is_bool(value):
        return False
    return isinstance(value, numbers.Integral if numpy else int)


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (Python or NumPy, integers too), not a bool.

    Parameters
    ----------
    value : Any

    Returns
    -------
    bool
        Strings and bools are not; NaN and infinities are (see :func:`is_finite_real`).
    """
    return isinstance(value, numbers.Real) and not is_bool(value)


def is_finite_real(value: Any) -> bool:
    """Whether ``value`` is a real number (not a bool) that is finite as a float.

    Parameters
    ----------
    value : Any

    Returns
    -------
    bool
        False for NaN, infinities and an integer too large for a float.
    """
    if not is_real(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def check_bool(name: str, value: Any) -> bool:
    """A flag checked to be a bool (Python or NumPy; not an integer).

    Parameters
    ----------
    name : str
        Argument name, for the message.
    value : Any

    Returns
    -------
    bool

    Raises
    ------
    ValueError
        ``"{name}={value!r} must be a bool"``.
    """
    if not is_bool(value):
        raise ValueError(f"{name}={value!r} must be a bool")
    return bool(value)


def real_in(
    name: str,
    value: Any,
    lo: float,
    hi: float,
    unit: str = "",
    *,
    kind: str = "a number",
    open_lo: bool = False,
) -> float:
    """A real number checked to lie in ``[lo, hi]`` (``(lo, hi]`` with ``open_lo``).

    Parameters
    ----------
    name : str
        Field name, for the message.
    value : Any
    lo, hi : float
        Bounds.
    unit : str
        Unit, for the message.
    kind : str
        What the number is, for the message (``"a positive finite rate"``).
    open_lo : bool
        Exclude ``lo``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``value`` is not a real number (bools and strings are not), not finite, too
        large for a float, or outside the range.
    """
    if not is_real(value):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    try:
        x = float(value)
    except OverflowError:
        raise ValueError(f"{name} is too large for a float ({short_repr(value)})") from None
    u = f" {unit}" if unit else ""
    rng = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]{u}"
    if not math.isfinite(x) or x > hi or x < lo or (open_lo and x == lo):
        raise ValueError(f"{name} must be {kind} in {rng}, got {short_repr(value)}")
    return x


def integer_in(name: str, value: Any, lo: int, hi: int) -> int:
    """An integer (Python or NumPy, not bool) checked to lie in ``[lo, hi]``.

    Raises
    ------
    ValueError
        If ``value`` is not an integer or outside the range.
    """
    if not is_integer(value):
        raise ValueError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {short_repr(value)}")
    return v


def real_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> NDArray[np.float64]:
    """A finite float64 array of real numbers (no strings, bools or objects).

    Parameters
    ----------
    name : str
    value : array_like
    shape : tuple of int, optional
        Required shape.

    Returns
    -------
    ndarray
        A new array; ``-0.0`` is turned into ``0.0``.

    Raises
    ------
    ValueError
        On an entry that is not a real number, the wrong shape, a ragged nesting, a
        non-finite entry or one too large for a float.
    """
    try:
        a = np.asarray(value)
    except (ValueError, TypeError, OverflowError, RecursionError):
        raise ValueError(
            f"{name} must be an array of real numbers, got {short_repr(value)}"
        ) from None
    if a.dtype.kind == "b" or (a.dtype.kind in "iu" and _holds_bool(value)):
        raise ValueError(f"{name} must hold real numbers, not bools: {short_repr(value)}")
    if a.dtype == object:
        flat = a.reshape(-1).tolist()
        bad = [x for x in flat if not is_real(x)]
        if bad:
            raise ValueError(f"{name} must hold real numbers, got {short_repr(bad[0])}")
        try:
            a = np.array([float(x) for x in flat], dtype=np.float64).reshape(a.shape)
        except OverflowError:
            raise ValueError(
                f"{name} holds a number too large for a float: {short_repr(value)}"
            ) from None
    elif a.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must hold real numbers, got {a.dtype} entries: {short_repr(value)}"
        )
    a = a.astype(np.float64) + 0.0
    if shape is not None and a.shape != shape:
        what = "be a 3-vector" if shape == (3,) else f"have shape {shape}"
        raise ValueError(f"{name} must {what}, got shape {a.shape}: {short_repr(value)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {short_repr(a.tolist())}")
    return a


def _holds_bool(value: Any) -> bool:
    """Whether a nested list/tuple holds a bool (NumPy would read it as 0 or 1)."""
    if is_bool(value):
        return True
    if isinstance(value, list | tuple):
        return any(_holds_bool(v) for v in value)
    return False


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr`` cut to ``limit`` characters (a 5000-digit number is not echoed whole)."""
    if is_integer(value, numpy=False) and abs(value) > 10**30:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. an int over the str-conversion limit
        return f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."
