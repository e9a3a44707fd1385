"""Conical attitude constraints: keep-out and keep-in cones (docs/design.md §3, paper section 2.2).

A constraint pairs body-frame boresights ``b_B`` with an inertial direction ``d_N`` and a
cone half-angle ``beta`` (given in degrees, ``half_angle_deg``). With ``[BN]`` the DCM of
``sigma_BN`` (docs/design.md §2):

* :class:`KeepOut` is violated when ``([BN]^T b_B) . d_N >= cos(beta)``: the boresight
  points into the cone around the object (a sensitive instrument and the Sun);
* :class:`KeepIn` is satisfied when at least one of its boresights has
  ``([BN]^T b_B) . d_N >= cos(beta)`` (e.g. a solar array that must face the Sun).

Both rules are inclusive at the cone edge, as in Basilisk. Margins are signed angles in
degrees, positive when compliant. The computations are in :mod:`attgym.core.cones`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.core import cones
from attgym.core.mrp import mrp_to_dcm
from attgym.model.limits import is_real, short_repr
from attgym.records import field_names, from_fields, key_problems, record_dict

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vector = tuple[float, float, float]

#: A vector whose norm is this close to 1 is stored as given, so that normalising is
#: idempotent and ``from_dict(c.to_dict()) == c`` holds exactly.
_UNIT_TOL = 1e-14


def _unit_vector(value: Any, name: str) -> Vector:
    """Validate a 3-vector (finite, non-zero) and return it normalised as a tuple.

    The norm is computed in Python floats from the vector scaled by its largest
    component, with :func:`math.fsum`: only correctly rounded operations, no BLAS and no
    SIMD reduction, so the stored direction (and so :attr:`Scenario.hash`) is the same
    to the last bit on every machine (docs/design.md §6), and a vector of huge or
    tiny components (``1e200``, ``1e-300``) is normalised without overflow or underflow.
    """
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{name}={short_repr(value)} must be a vector of 3 real numbers") from exc
    if a.shape != (3,):
        raise ValueError(
            f"{name}={short_repr(value)} must be a vector of 3 real numbers, got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}={short_repr(value)} must be finite (no NaN or inf)")
    x = [float(v) for v in a]
    big = max(abs(v) for v in x)
    if big == 0.0:
        raise ValueError(
            f"{name}={short_repr(value)} must be a non-zero vector (it is a direction)"
        )
    n2 = math.fsum(v * v for v in x)
    if math.isfinite(n2) and n2 > 0.0 and abs(math.sqrt(n2) - 1.0) <= _UNIT_TOL:
        return (x[0], x[1], x[2])
    e = math.frexp(big)[1]
    y = [math.ldexp(v, -e) for v in x]  # scaling by a power of two is exact
    n = math.sqrt(math.fsum(v * v for v in y))
    return (y[0] / n, y[1] / n, y[2] / n)


def _half_angle(value: Any) -> float:
    """Validate a cone half-angle in degrees: finite, in (0, 180)."""
    if not is_real(value):
        raise ValueError(f"half_angle_deg={short_repr(value)} must be a real number of degrees")
    try:
        x = float(value)
    except OverflowError:  # an integer too large for a float
        x = math.inf
    if not math.isfinite(x):
        raise ValueError(f"half_angle_deg={short_repr(value)} must be finite")
    if not 0.0 < x < 180.0:
        raise ValueError(
            f"half_angle_deg={short_repr(value)} must lie in the open interval (0, 180) deg"
        )
    return x


def _fmt_vec(v: Sequence[float] | NDArray[np.float64]) -> str:
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"


def _attitudes(sigma_BN: ArrayLike) -> FloatArray:
    s = np.asarray(sigma_BN, dtype=np.float64)
    if s.shape[-1:] != (3,):
        raise ValueError(f"sigma_BN must have shape (..., 3), got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("sigma_BN must be finite (no NaN or inf)")
    return s


@dataclass(frozen=True, init=False)
class KeepOut:
    """Keep-out cone: the boresight must stay outside ``half_angle_deg`` of ``direction_N``.

    Violated when ``([BN]^T b_B) . d_N >= cos(beta)`` (docs/design.md §3), inclusive.

    Parameters
    ----------
    boresight_B : array_like, shape (3,)
        Body-frame boresight, finite and non-zero; stored normalised as a tuple.
    direction_N : array_like, shape (3,)
        Inertial direction of the object, finite and non-zero; stored normalised.
    half_angle_deg : float
        Cone half-angle ``beta``, deg, in ``(0, 180)``.

    Raises
    ------
    ValueError
        On a non-finite value, a zero vector, a wrong shape or a half-angle outside
        ``(0, 180)`` deg.

    Examples
    --------
    >>> KeepOut((1, 0, 0), (0, 1, 0), 20.0).is_satisfied([0.0, 0.0, 0.0])
    array(True)
    """

    boresight_B: Vector
    direction_N: Vector
    half_angle_deg: float

    kind: ClassVar[str] = "keep_out"

    def __init__(self, boresight_B: ArrayLike, direction_N: ArrayLike, half_angle_deg: float):
        object.__setattr__(self, "boresight_B", _unit_vector(boresight_B, "boresight_B"))
        object.__setattr__(self, "direction_N", _unit_vector(direction_N, "direction_N"))
        object.__setattr__(self, "half_angle_deg", _half_angle(half_angle_deg))

    @property
    def half_angle(self) -> float:
        """Half-angle ``beta`` in rad."""
        return math.radians(self.half_angle_deg)

    @property
    def boresights_B(self) -> tuple[Vector]:
        """The boresight as a one-element tuple, shape (1, 3) as an array."""
        return (self.boresight_B,)

    def _cosines(self, C_BN: FloatArray) -> FloatArray:
        return cones.boresight_cosines(
            None, np.asarray(self.boresights_B), self.direction_N, C_BN=C_BN
        )

    def _satisfied(self, C_BN: FloatArray) -> BoolArray:
        return ~cones.keep_out_violated(
            None, self.boresight_B, self.direction_N, self.half_angle, C_BN=C_BN
        )

    def _margin_deg(self, C_BN: FloatArray) -> FloatArray:
        return np.degrees(
            cones.keep_out_margin(
                None, self.boresight_B, self.direction_N, self.half_angle, C_BN=C_BN
            )
        )

    def margin_deg(self, sigma_BN: ArrayLike) -> FloatArray:
        """Signed margin ``angle(b_N, d_N) - beta`` in deg (positive = compliant).

        Parameters
        ----------
        sigma_BN : array_like, shape (..., 3)
            Attitudes (any MRP set).

        Returns
        -------
        ndarray, shape (...)
            Margin in deg, in ``[-beta, 180 - beta]``.
        """
        return self._margin_deg(mrp_to_dcm(_attitudes(sigma_BN)))

    def is_satisfied(self, sigma_BN: ArrayLike) -> BoolArray:
        """Whether the boresight is outside the cone: ``([BN]^T b_B) . d_N < cos(beta)``.

        Parameters
        ----------
        sigma_BN : array_like, shape (..., 3)
            Attitudes (any MRP set).

        Returns
        -------
        ndarray of bool, shape (...)
        """
        return self._satisfied(mrp_to_dcm(_attitudes(sigma_BN)))

    def _violation(self, C_BN: FloatArray) -> str:
        angle = float(np.degrees(cones.cone_angles(self._cosines(C_BN))[..., 0]))
        return (
            f"boresight is {angle:.3g} deg from the object, inside the "
            f"{self.half_angle_deg:.6g} deg cone"
        )

    def describe(self) -> str:
        """Short one-line description (rounded vectors) for messages."""
        return (
            f"KeepOut(boresight_B={_fmt_vec(self.boresight_B)}, "
            f"direction_N={_fmt_vec(self.direction_N)}, half_angle_deg={self.half_angle_deg:.6g})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict ``{"type": "keep_out", "boresight_B", "direction_N", "half_angle_deg"}``.

        Returns
        -------
        dict
            ``from_dict(c.to_dict()) == c`` exactly.
        """
        return {"type": self.kind, **record_dict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> KeepOut:
        """Inverse of :meth:`to_dict` (the ``"type"`` field is optional but checked).

        Parameters
        ----------
        d : mapping
            With keys ``boresight_B``, ``direction_N``, ``half_angle_deg``.

        Returns
        -------
        KeepOut
        """
        _check_fields(d, cls.kind, field_names(cls))
        return from_fields(cls, d)


@dataclass(frozen=True, init=False)
class KeepIn:
    """Keep-in cone: at least one boresight must stay within ``half_angle_deg`` of ``direction_N``.

    Satisfied when some boresight has ``([BN]^T b_B) . d_N >= cos(beta)`` (docs/design.md §3),
    inclusive.

    Parameters
    ----------
    boresights_B : array_like, shape (3,) or (M, 3)
        One body-frame boresight or a sequence of ``M >= 1``, each finite and non-zero;
        stored normalised as a tuple of 3-tuples.
    direction_N : array_like, shape (3,)
        Inertial direction of the object, finite and non-zero; stored normalised.
    half_angle_deg : float
        Cone half-angle ``beta``, deg, in ``(0, 180)``, shared by all boresights.

    Raises
    ------
    ValueError
        On a non-finite value, a zero vector, a wrong shape, no boresight, or a half-angle
        outside ``(0, 180)`` deg.
    """

    boresights_B: tuple[Vector, ...]
    direction_N: Vector
    half_angle_deg: float

    kind: ClassVar[str] = "keep_in"

    def __init__(self, boresights_B: ArrayLike, direction_N: ArrayLike, half_angle_deg: float):
        raw = boresights_B
        try:
            a = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"boresights_B={raw!r} must be one 3-vector or a sequence of 3-vectors"
            ) from exc
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
            raise ValueError(
                f"boresights_B={raw!r} must be one 3-vector or a non-empty sequence of "
                f"3-vectors, got shape {np.shape(a)}"
            )
        vecs = tuple(_unit_vector(v, f"boresights_B[{m}]") for m, v in enumerate(a))
        object.__setattr__(self, "boresights_B", vecs)
        object.__setattr__(self, "direction_N", _unit_vector(direction_N, "direction_N"))
        object.__setattr__(self, "half_angle_deg", _half_angle(half_angle_deg))

    @property
    def half_angle(self) -> float:
        """Half-angle ``beta`` in rad."""
        return math.radians(self.half_angle_deg)

    def _cosines(self, C_BN: FloatArray) -> FloatArray:
        return cones.boresight_cosines(
            None, np.asarray(self.boresights_B), self.direction_N, C_BN=C_BN
        )

    def _satisfied(self, C_BN: FloatArray) -> BoolArray:
        return cones.keep_in_satisfied(
            None, np.asarray(self.boresights_B), self.direction_N, self.half_angle, C_BN=C_BN
        )

    def _margin_deg(self, C_BN: FloatArray) -> FloatArray:
        return np.degrees(
            cones.keep_in_margin(
                None, np.asarray(self.boresights_B), self.direction_N, self.half_angle, C_BN=C_BN
            )
        )

    def margin_deg(self, sigma_BN: ArrayLike) -> FloatArray:
        """Signed margin ``beta - min_m angle(b_N,m, d_N)`` in deg (positive = compliant).

        Parameters
        ----------
        sigma_BN : array_like, shape (..., 3)
            Attitudes (any MRP set).

        Returns
        -------
        ndarray, shape (...)
            Margin in deg, in ``[beta - 180, beta]``.
        """
        return self._margin_deg(mrp_to_dcm(_attitudes(sigma_BN)))

    def is_satisfied(self, sigma_BN: ArrayLike) -> BoolArray:
        """Whether some boresight is inside the cone: ``([BN]^T b_B) . d_N >= cos(beta)``.

        Parameters
        ----------
        sigma_BN : array_like, shape (..., 3)
            Attitudes (any MRP set).

        Returns
        -------
        ndarray of bool, shape (...)
        """
        return self._satisfied(mrp_to_dcm(_attitudes(sigma_BN)))

    def _violation(self, C_BN: FloatArray) -> str:
        angle = float(np.degrees(np.min(cones.cone_angles(self._cosines(C_BN)))))
        which = "the boresight is" if len(self.boresights_B) == 1 else "the closest boresight is"
        return (
            f"{which} {angle:.3g} deg from the target direction, outside the "
            f"{self.half_angle_deg:.6g} deg cone"
        )

    def describe(self) -> str:
        """Short one-line description (rounded vectors) for messages."""
        b = ", ".join(_fmt_vec(v) for v in self.boresights_B)
        return (
            f"KeepIn(boresights_B=({b}), direction_N={_fmt_vec(self.direction_N)}, "
            f"half_angle_deg={self.half_angle_deg:.6g})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict ``{"type": "keep_in", "boresights_B", "direction_N", "half_angle_deg"}``.

        Returns
        -------
        dict
            ``from_dict(c.to_dict()) == c`` exactly.
        """
        return {"type": self.kind, **record_dict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> KeepIn:
        """Inverse of :meth:`to_dict` (the ``"type"`` field is optional but checked).

        Parameters
        ----------
        d : mapping
            With keys ``boresights_B``, ``direction_N``, ``half_angle_deg``.

        Returns
        -------
        KeepIn
        """
        _check_fields(d, cls.kind, field_names(cls))
        return from_fields(cls, d)


#: Any attitude constraint.
Constraint = Union[KeepOut, KeepIn]  # noqa: UP007 - a runtime alias, also used in isinstance

_TYPES: dict[str, type[KeepOut] | type[KeepIn]] = {"keep_out": KeepOut, "keep_in": KeepIn}


def _check_fields(d: Mapping[str, Any], kind: str, fields: tuple[str, ...]) -> None:
    if not isinstance(d, Mapping):
        raise ValueError(f"expected a dict for a {kind} constraint, got {type(d).__name__}")
    t = d.get("type", kind)
    if t != kind:
        raise ValueError(f"dict has type={t!r}, expected {kind!r}")
    extra, missing = key_problems(d, (*fields, "type"), fields)
    if missing:
        raise ValueError(f"{kind} constraint dict lacks the field(s) {missing}; it has {list(d)}")
    if extra:
        raise ValueError(f"{kind} constraint dict has unknown field(s) {extra}")


def constraint_from_dict(d: Mapping[str, Any]) -> Constraint:
    """Constraint from its :meth:`~KeepOut.to_dict` form, dispatched on ``d["type"]``.

    Parameters
    ----------
    d : mapping
        With ``"type"`` in ``{"keep_out", "keep_in"}``.

    Returns
    -------
    KeepOut or KeepIn
    """
    if not isinstance(d, Mapping) or "type" not in d:
        raise ValueError(f"a constraint dict needs a 'type' field ('keep_out' or 'keep_in'): {d!r}")
    cls = _TYPES.get(d["type"])
    if cls is None:
        raise ValueError(f"unknown constraint type {d['type']!r}; expected 'keep_out' or 'keep_in'")
    return cls.from_dict(d)


def as_constraints(constraints: Iterable[Constraint]) -> tuple[Constraint, ...]:
    """Validate a collection of constraints and return it as a tuple.

    Parameters
    ----------
    constraints : iterable of KeepOut or KeepIn

    Returns
    -------
    tuple of KeepOut or KeepIn

    Raises
    ------
    TypeError
        If an element is not a :class:`KeepOut` or :class:`KeepIn`.
    """
    if isinstance(constraints, (KeepOut, KeepIn)):
        return (constraints,)
    out = tuple(constraints)
    for m, c in enumerate(out):
        if not isinstance(c, (KeepOut, KeepIn)):
            raise TypeError(
                f"constraints[{m}]={c!r} is not a KeepOut or KeepIn "
                "(build it with KeepOut(...), KeepIn(...) or constraint_from_dict(d))"
            )
    return out


def margins_deg(constraints: Iterable[Constraint], sigma_BN: ArrayLike) -> FloatArray:
    """Signed margins of several constraints, in deg (positive = compliant).

    Parameters
    ----------
    constraints : iterable of KeepOut or KeepIn, length n
    sigma_BN : array_like, shape (..., 3)
        Attitudes (any MRP set).

    Returns
    -------
    ndarray, shape (..., n)
        ``margins[..., m] = constraints[m].margin_deg(sigma_BN)``; shape ``(..., 0)`` with
        no constraints.
    """
    cs = as_constraints(constraints)
    s = _attitudes(sigma_BN)
    if not cs:
        return np.zeros((*s.shape[:-1], 0))
    C = mrp_to_dcm(s)
    return np.stack([c._margin_deg(C) for c in cs], axis=-1)


def _compliant(constraints: tuple[Constraint, ...], C_BN: FloatArray) -> BoolArray:
    ok = np.ones(C_BN.shape[:-2], dtype=bool)
    for c in constraints:
        ok &= c._satisfied(C_BN)
    return ok


def is_compliant(constraints: Iterable[Constraint], sigma_BN: ArrayLike) -> BoolArray:
    """Whether all constraints hold, by the cosine rules (docs/design.md §3).

    Parameters
    ----------
    constraints : iterable of KeepOut or KeepIn
    sigma_BN : array_like, shape (..., 3)
        Attitudes (any MRP set).

    Returns
    -------
    ndarray of bool, shape (...)
        True where every constraint is satisfied (everywhere with no constraints).
    """
    cs = as_constraints(constraints)
    s = _attitudes(sigma_BN)
    if not cs:
        return np.ones(s.shape[:-1], dtype=bool)
    return _compliant(cs, mrp_to_dcm(s))


@functools.lru_cache(maxsize=64)
def cone_arrays(
    constraints: tuple[Constraint, ...],
) -> tuple[BoolArray, NDArray[np.int64], FloatArray, FloatArray, FloatArray]:
    """The constraints as arrays, for the compiled cone test (:mod:`attgym.core.grid_kernels`).

    Cached by the constraints (64 entries); the arrays are read-only.

    Parameters
    ----------
    constraints : tuple of KeepOut or KeepIn, length n

    Returns
    -------
    keep_in : ndarray of bool, shape (n,)
        True for a keep-in cone.
    bore_ptr : ndarray of int64, shape (n + 1,)
        Constraint ``c`` has the boresights ``boresights_B[bore_ptr[c]:bore_ptr[c + 1]]``.
    boresights_B : ndarray, shape (m, 3)
        Unit boresights in B.
    directions_N : ndarray, shape (n, 3)
        Unit directions in N.
    cos_beta : ndarray, shape (n,)
        ``cos(beta)`` as the cosine rules compute it (``math.cos`` of the half-angle in rad).
    """
    bores = [b for c in constraints for b in c.boresights_B]
    ptr = np.zeros(len(constraints) + 1, dtype=np.int64)
    np.cumsum([len(c.boresights_B) for c in constraints], out=ptr[1:])
    out = (
        np.array([isinstance(c, KeepIn) for c in constraints], dtype=bool),
        ptr,
        np.array(bores, dtype=np.float64).reshape(-1, 3),
        np.array([c.direction_N for c in constraints], dtype=np.float64).reshape(-1, 3),
        np.array([math.cos(c.half_angle) for c in constraints], dtype=np.float64),
    )
    for a in out:
        a.flags.writeable = False
    return out


def require_compliant(
    constraints: Iterable[Constraint], sigma_BN: ArrayLike, what: str = "attitude"
) -> None:
    """Raise if one attitude violates a constraint (docs/design.md §3: an error, not a warning).

    Parameters
    ----------
    constraints : iterable of KeepOut or KeepIn
    sigma_BN : array_like, shape (3,)
        One attitude (any MRP set).
    what : str
        What the attitude is, for the message (e.g. ``"start attitude"``).

    Raises
    ------
    ValueError
        Naming the attitude, every violated constraint and its rule, e.g.
        ``start attitude sigma_BN=[0.1, 0, 0] violates KeepOut(...): boresight is 12.3 deg
        from the object, inside the 20 deg cone; choose a compliant attitude``.
    """
    cs = as_constraints(constraints)
    s = _attitudes(sigma_BN)
    if s.shape != (3,):
        raise ValueError(f"{what} sigma_BN must have shape (3,), got shape {s.shape}")
    C = mrp_to_dcm(s)
    bad = [c for c in cs if not bool(c._satisfied(C))]
    if bad:
        reasons = "; ".join(f"{c.describe()}: {c._violation(C)}" for c in bad)
        raise ValueError(
            f"{what} sigma_BN={_fmt_vec(s)} violates {reasons}; choose a compliant attitude"
        )
