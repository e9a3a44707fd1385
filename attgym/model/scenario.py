"""`Scenario`: one maneuver instance, frozen and JSON round-trippable (docs/design.md §9)."""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from attgym.core.mrp import mrp_switch
from attgym.io import load_json
from attgym.model.constraints import KeepIn, KeepOut, constraint_from_dict, require_compliant
from attgym.model.limits import (
    N_CTRL_MAX,
    N_CTRL_MIN,
    N_MAX,
    N_MIN,
    OMEGA_AVG_MAX,
    OMEGA_AVG_MIN,
    OMEGA_BODY_MAX,
    OMEGA_WHEEL_MAX,
    SAMPLES_MAX,
    SAMPLES_MIN,
    integer_in,
    is_integer,
    real_array,
    real_in,
    short_repr,
)
from attgym.model.spacecraft import Spacecraft
from attgym.records import field_names, from_fields, key_problems, record_dict

#: Version of the JSON schema written by :meth:`Scenario.to_dict`.
SCHEMA_VERSION = 1

Vec3 = tuple[float, float, float]
Constraint = KeepOut | KeepIn


def _vec3(name: str, v: Any) -> Vec3:
    a = real_array(name, v, (3,))  # + 0.0 inside: -0.0 becomes 0.0 (stable hashes)
    return (float(a[0]), float(a[1]), float(a[2]))


def _short_set(v: np.ndarray) -> np.ndarray:
    """The short MRP set of ``v``, without overflow for any finite ``v``."""
    m = float(np.max(np.abs(v)))
    if m <= 1e150:
        return mrp_switch(v)
    y = v / m  # |y| in [1, sqrt(3)]: the shadow set -v / |v|^2 without squaring m
    return -y / (float(y @ y) * m)


def _rate3(name: str, v: Any) -> Vec3:
    """A body rate in rad/s, norm at most :data:`~attgym.model.limits.OMEGA_BODY_MAX`."""
    w = _vec3(name, v)
    norm = math.hypot(*w)
    if norm > OMEGA_BODY_MAX:
        raise ValueError(
            f"{name} must have a norm of at most {OMEGA_BODY_MAX:g} rad/s, got {list(w)} "
            f"(norm {norm:.6g} rad/s)"
        )
    return w


@dataclass(frozen=True)
class Scenario:
    """One constrained slew: spacecraft, constraints, boundary states and settings.

    Every number is checked against a physical range when the scenario is built
    (:mod:`attgym.model.limits`, docs/limits.md); a value outside it, of the wrong type or not
    finite raises, naming the field and the rule.

    Parameters
    ----------
    spacecraft : Spacecraft
        Hub and wheels; default the paper's hub with 3 wheels on the principal axes.
    constraints : tuple of KeepOut / KeepIn
        Attitude constraints; the start and the goal must satisfy all of them.
    sigma_BN_start, sigma_BN_goal : 3-tuple
        Start and goal attitude (MRP of B w.r.t. N), any finite values; stored as the
        short set ``|sigma| <= 1`` (the same attitude).
    omega_BN_B_start, omega_BN_B_goal : 3-tuple
        Body rates at start and goal, in B, rad/s; norm at most 1 rad/s.
    Omega_start : tuple, length M
        Initial wheel speeds relative to the body, rad/s, each in [-1000, 1000]; default
        all zero.
    N : int
        Grid nodes per semi-axis, 2..20 (docs/design.md §3). Default 7 (the paper's).
    omega_avg : float
        Mean body rate of the trajectory time law, rad/s, in [1e-4, 1]. Default 0.03.
    fit : {"interp", "lsq"}
        B-spline interpolation through all waypoints or least squares (docs/design.md §4).
    n_ctrl : int or None
        Control points of the least-squares fit, 5..200 (default q + 2, the authors').
    time_law : {"chord", "rate"}
        Waypoint time law (docs/design.md §4).
    samples : int
        Points at which the trajectory and the wheels are evaluated for the cost
        integrals (default 100, the paper's), 10..10000. Method "exact": the nodes of a
        composite Gauss-Legendre rule, exactly ``max(samples, 3 * panels)`` of them
        (panels: the knot spans, split into equal parts when a span would get more than
        48 nodes); the costs are integrated from them without further evaluations
        (:func:`attgym.core.quadrature.panel_integrals`). Method "rk4": uniform samples, the
        RK4 steps between them and the trapezoid rule.
    wheel_method : {"exact", "rk4"}
        Wheel speeds by momentum conservation with composite Gauss-Legendre quadrature
        that resolves the kinks of ``max(W, 0)`` (default; docs/design.md §5), or
        the paper's RK4 with the trapezoid rule.
    eta : float
        Regeneration efficiency of C2 (eq. 29), 0..1.
    name : str
        Free label, not part of the identity hash; text that encodes as UTF-8 (no lone
        surrogates).

    Raises
    ------
    TypeError
        If ``spacecraft``, a constraint or ``name`` is not of its type.
    ValueError
        On a number of the wrong type (a string or bool for a number, a non-integer
        count), outside its range, not finite, of the wrong shape, a start or goal
        attitude that violates a constraint, or a ``name`` that does not encode as UTF-8.
    """

    spacecraft: Spacecraft = field(default_factory=Spacecraft.three_wheel)
    constraints: tuple[Constraint, ...] = ()
    sigma_BN_start: Vec3 = (0.0, 0.0, 0.0)
    omega_BN_B_start: Vec3 = (0.0, 0.0, 0.0)
    sigma_BN_goal: Vec3 = (0.5, 0.0, 0.0)
    omega_BN_B_goal: Vec3 = (0.0, 0.0, 0.0)
    Omega_start: tuple[float, ...] | None = None
    N: int = 7
    omega_avg: float = 0.03
    fit: Literal["interp", "lsq"] = "interp"
    n_ctrl: int | None = None
    time_law: Literal["chord", "rate"] = "chord"
    samples: int = 100
    wheel_method: Literal["exact", "rk4"] = "exact"
    eta: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.spacecraft, Spacecraft):
            raise TypeError(
                f"spacecraft must be a Spacecraft, got {type(self.spacecraft).__name__}"
            )
        cons = tuple(self.constraints)
        for c in cons:
            if not isinstance(c, KeepOut | KeepIn):
                raise TypeError(f"constraints must be KeepOut or KeepIn objects, got {c!r}")
        set_ = object.__setattr__
        set_(self, "constraints", cons)
        for nm in ("sigma_BN_start", "sigma_BN_goal"):
            v = np.array(_vec3(nm, getattr(self, nm)))
            set_(self, nm, tuple(float(x) + 0.0 for x in _short_set(v)))
        for nm in ("omega_BN_B_start", "omega_BN_B_goal"):
            set_(self, nm, _rate3(nm, getattr(self, nm)))
        M = self.spacecraft.M
        Om = (
            np.zeros(M) if self.Omega_start is None else real_array("Omega_start", self.Omega_start)
        )
        if Om.shape != (M,):
            raise ValueError(
                f"Omega_start must have one speed per wheel (M={M}), got shape {Om.shape}"
            )
        if np.any(np.abs(Om) > OMEGA_WHEEL_MAX):
            raise ValueError(
                f"Omega_start (wheel speeds) must lie in [-{OMEGA_WHEEL_MAX:g}, "
                f"{OMEGA_WHEEL_MAX:g}] rad/s, got {Om.tolist()}"
            )
        set_(self, "Omega_start", tuple(float(x) + 0.0 for x in Om))
        set_(self, "N", integer_in("N (grid nodes per semi-axis)", self.N, N_MIN, N_MAX))
        set_(
            self,
            "omega_avg",
            real_in(
                "omega_avg",
                self.omega_avg,
                OMEGA_AVG_MIN,
                OMEGA_AVG_MAX,
                "rad/s",
                kind="a positive finite rate",
            ),
        )
        if self.fit not in ("interp", "lsq"):
            raise ValueError(f"fit must be 'interp' or 'lsq', got {self.fit!r}")
        if self.time_law not in ("chord", "rate"):
            raise ValueError(f"time_law must be 'chord' or 'rate', got {self.time_law!r}")
        if self.wheel_method not in ("exact", "rk4"):
            raise ValueError(f"wheel_method must be 'exact' or 'rk4', got {self.wheel_method!r}")
        if self.n_ctrl is not None:
            nc = self.n_ctrl
            if not is_integer(nc) or not N_CTRL_MIN <= int(nc) <= N_CTRL_MAX:
                raise ValueError(
                    f"n_ctrl must be None or an integer >= {N_CTRL_MIN} (degree 4 needs 5) and "
                    f"<= {N_CTRL_MAX}, got {short_repr(nc)}"
                )
            set_(self, "n_ctrl", int(nc))
        set_(self, "samples", integer_in("samples", self.samples, SAMPLES_MIN, SAMPLES_MAX))
        set_(self, "eta", real_in("eta (regeneration efficiency)", self.eta, 0.0, 1.0))
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")
        try:  # it is printed and written as UTF-8
            self.name.encode("utf-8")
        except UnicodeEncodeError as exc:
            raise ValueError(
                f"name must be text that encodes as UTF-8, got {short_repr(self.name)} with "
                f"the lone surrogate {self.name[exc.start]!r} at position {exc.start}"
            ) from None
        require_compliant(cons, np.array(self.sigma_BN_start), what="start attitude")
        require_compliant(cons, np.array(self.sigma_BN_goal), what="goal attitude")

    # -- arrays --------------------------------------------------------------------
    @property
    def sigma_start(self) -> np.ndarray:
        """Start MRP, (3,)."""
        return np.array(self.sigma_BN_start)

    @property
    def sigma_goal(self) -> np.ndarray:
        """Goal MRP, (3,)."""
        return np.array(self.sigma_BN_goal)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    # -- serialisation -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (schema version :data:`SCHEMA_VERSION`)."""
        return {"schema": SCHEMA_VERSION, **record_dict(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """Inverse of :meth:`to_dict`; unknown fields are an error naming them."""
        d = dict(d)
        schema = d.pop("schema", SCHEMA_VERSION)
        if schema != SCHEMA_VERSION:
            raise ValueError(
                f"unsupported scenario schema {schema!r}; this attgym reads {SCHEMA_VERSION}"
            )
        names = field_names(cls)
        unknown, _ = key_problems(d, names)
        if unknown:
            raise ValueError(
                f"unknown scenario field(s) {unknown}; valid fields are {sorted(names)}"
            )
        return from_fields(
            cls,
            d,
            {
                "spacecraft": Spacecraft.from_dict,
                "constraints": lambda v: tuple(constraint_from_dict(c) for c in v),
            },
            default=lambda v: tuple(v) if isinstance(v, list) else v,
        )

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(load_json(text))

    @functools.cached_property
    def hash(self) -> str:
        """Stable 16-hex-digit identity of the instance (the ``name`` excluded; computed once)."""
        d = self.to_dict()
        d.pop("name", None)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]
