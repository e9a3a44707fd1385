"""Feasibility of the continuous curve: certified margins and cone margins (docs/design.md 5.7).

A trajectory is *feasible* with margin ``mu`` when every point of its continuous curve
keeps a signed margin of at least ``mu`` from every constraint (keep-out: the boresight
at least ``beta + mu`` from the object; keep-in: some boresight within ``beta - mu``).

:func:`certified_margin` brackets the worst margin of a curve between a sampled value
and a rigorous lower bound (:mod:`attgym.core.feasibility`): it cannot miss a violation
deeper than ``tol_deg`` (:data:`DEFAULT_TOL_DEG`). :func:`pack_constraints` turns
constraints into the kernels' arrays; :func:`inflated` widens keep-out cones and narrows
keep-in cones by a margin (the grid of a planning call with ``margin_deg > 0``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from attgym.constants import FEASIBILITY_RULES
from attgym.core import feasibility as fk
from attgym.core.bspline import to_pp
from attgym.core.feasibility import PackedCones
from attgym.core.paths import PathParams
from attgym.model.constraints import Constraint, KeepIn, KeepOut, as_constraints

FloatArray = NDArray[np.float64]

#: Feasibility rules of the planners and the environment: ``"continuous"`` (the whole
#: curve keeps the margin) or ``"waypoints"`` (the paper's rule: only the waypoints);
#: validated by :class:`attgym.model.objective.Objective`.
FEASIBILITY = FEASIBILITY_RULES

#: Tolerance of the certified check, deg: a violation deeper than this cannot be missed.
DEFAULT_TOL_DEG = 1e-3


def inflated(constraints: Sequence[Constraint], margin_deg: float) -> tuple[Constraint, ...]:
    """Constraints that hold exactly where the originals hold with ``margin_deg`` to spare.

    A keep-out half-angle grows by the margin, a keep-in half-angle shrinks by it.

    Parameters
    ----------
    constraints : sequence of KeepOut / KeepIn
    margin_deg : float
        Margin, deg, finite and >= 0 (trusted: :class:`attgym.model.objective.Objective`
        validates it).

    Returns
    -------
    tuple of KeepOut / KeepIn
        The same objects when ``margin_deg == 0``.

    Raises
    ------
    ValueError
        If a cone cannot keep the margin (keep-out ``beta + margin >= 180`` deg, keep-in
        ``beta - margin <= 0``), naming the constraint.
    """
    cs = as_constraints(constraints)
    m = float(margin_deg)
    if m == 0.0:
        return cs
    out: list[Constraint] = []
    for n, c in enumerate(cs):
        beta = c.half_angle_deg + m if isinstance(c, KeepOut) else c.half_angle_deg - m
        if not 0.0 < beta < 180.0:
            raise ValueError(
                f"margin_deg={m!r} cannot be kept from constraints[{n}] = {c.describe()}: "
                f"the cone with the margin would have a half-angle of {beta:.6g} deg, "
                "outside (0, 180) deg; use a smaller margin"
            )
        if isinstance(c, KeepOut):
            out.append(KeepOut(c.boresight_B, c.direction_N, beta))
        else:
            out.append(KeepIn(c.boresights_B, c.direction_N, beta))
    return tuple(out)


def pack_constraints(constraints: Sequence[Constraint]) -> PackedCones:
    """Constraints as the arrays of :mod:`attgym.core.feasibility`.

    Returns
    -------
    PackedCones
        A named tuple of:
    dirs : ndarray, shape (n, 3)
        Unit object directions in N.
    beta : ndarray, shape (n,)
        Half-angles, rad.
    keep_in : ndarray of int64, shape (n,)
        1 for a keep-in cone.
    bores : ndarray, shape (nb, 3)
        Unit boresights in B, constraint after constraint.
    bstart : ndarray of int64, shape (n + 1,)
        Offsets of each constraint's boresights in ``bores``.
    """
    cs = as_constraints(constraints)
    dirs = np.array([c.direction_N for c in cs], dtype=np.float64).reshape(-1, 3)
    beta = np.array([c.half_angle for c in cs], dtype=np.float64)
    keep_in = np.array([1 if isinstance(c, KeepIn) else 0 for c in cs], dtype=np.int64)
    bl = [b for c in cs for b in c.boresights_B]
    bores = np.array(bl, dtype=np.float64).reshape(-1, 3)
    bstart = np.concatenate([[0], np.cumsum([len(c.boresights_B) for c in cs])]).astype(np.int64)
    return PackedCones(dirs, beta, keep_in, bores, bstart)


@dataclass(frozen=True)
class MarginCheck:
    """The worst margin of a continuous curve, bracketed.

    Attributes
    ----------
    margin_deg : float
        Worst sampled margin, deg: the curve reaches it (``inf`` without constraints).
    lower_deg : float
        Certified lower bound, deg: no point of the curve has a smaller margin.
        ``margin_deg - lower_deg <= tol_deg``, unless the check stopped at a threshold.
    t_worst : float
        Time of ``margin_deg``, s.
    which : int
        Index of the constraint attaining it (-1 without constraints).
    evaluations : int
        Margin evaluations the check made.
    tol_deg : float
        The check's tolerance, deg.
    """

    margin_deg: float
    lower_deg: float
    t_worst: float
    which: int
    evaluations: int
    tol_deg: float

    def certain(self, threshold_deg: float = 0.0) -> bool | None:
        """Whether the curve keeps more than ``threshold_deg`` everywhere: True, False, None.

        None when the bracket straddles the threshold (the true worst margin is then
        within ``tol_deg`` of it); :func:`keeps_margin` decides those.
        """
        if self.lower_deg > threshold_deg:
            return True
        if self.margin_deg <= threshold_deg:
            return False
        return None


def _pp(knots: FloatArray, ctrl: FloatArray, degree: int) -> tuple[FloatArray, FloatArray]:
    return to_pp(
        np.ascontiguousarray(knots, dtype=np.float64),
        np.ascontiguousarray(ctrl, dtype=np.float64),
        int(degree),
    )


def keeps_margin(
    knots: FloatArray,
    ctrl: FloatArray,
    degree: int,
    constraints: Sequence[Constraint],
    margin_deg: float = 0.0,
    tol_deg: float = DEFAULT_TOL_DEG,
) -> bool:
    """Certified decision: whether every point of the curve keeps more than ``margin_deg``.

    True only when the rigorous lower bound of the margin exceeds ``margin_deg``
    (a violating curve never passes); False otherwise, which includes curves whose
    true worst margin lies within ``tol_deg`` above ``margin_deg`` (finite and >= 0,
    trusted).
    """
    cs = as_constraints(constraints)
    if not cs:
        return True
    brk, coef = _pp(knots, ctrl, degree)
    res = np.empty(5)
    mu = math.radians(float(margin_deg))
    fk.curve_margin(
        brk, coef, int(degree), 1.0, pack_constraints(cs), mu, math.radians(tol_deg), 1, res
    )
    return bool(res[fk.RES_HI] > mu and res[fk.RES_LO] > mu)


def certified_margin(
    knots: FloatArray,
    ctrl: FloatArray,
    degree: int,
    T: float,
    constraints: Sequence[Constraint],
    tol_deg: float = DEFAULT_TOL_DEG,
    cones: PackedCones | None = None,
) -> MarginCheck:
    """Bracket the worst constraint margin of a B-spline curve to ``tol_deg``.

    Parameters
    ----------
    knots, ctrl, degree
        The spline ``sigma(u)``, ``u = t / T`` (:class:`attgym.model.trajectory.Trajectory`).
    T : float
        Duration, s.
    constraints : sequence of KeepOut / KeepIn
    tol_deg : float
        Positive tolerance, deg.
    cones : PackedCones, optional
        :func:`pack_constraints` of ``constraints``, if known (a
        :attr:`CurveChecker.cones`).

    Returns
    -------
    MarginCheck
    """
    if not (isinstance(tol_deg, numbers.Real) and math.isfinite(tol_deg) and tol_deg > 0.0):
        raise ValueError(f"tol_deg={tol_deg!r} must be a positive finite number of degrees")
    cs = as_constraints(constraints)
    if not cs:
        return MarginCheck(math.inf, math.inf, 0.0, -1, 0, float(tol_deg))
    brk, coef = _pp(knots, ctrl, degree)
    res = np.empty(5)
    packed = pack_constraints(cs) if cones is None else cones
    fk.curve_margin(brk, coef, int(degree), 1.0, packed, math.inf, math.radians(tol_deg), 0, res)
    return MarginCheck(
        margin_deg=math.degrees(res[fk.RES_HI]),
        lower_deg=math.degrees(res[fk.RES_LO]),
        t_worst=float(res[fk.RES_U]) * T,
        which=int(res[fk.RES_WHICH]),
        evaluations=int(res[fk.RES_EVALS]),
        tol_deg=float(tol_deg),
    )


class CurveChecker:
    """Certified feasibility decisions for the planners' candidate paths (compiled).

    Parameters
    ----------
    omega_0, omega_q : ndarray, shape (3,)
        End rates in B, rad/s.
    par : PathParams
        The kernels' settings (:attr:`attgym.model.costs.CostModel.par`).
    constraints : sequence of KeepOut / KeepIn
        The scenario's own (not inflated) constraints.
    margin_deg : float
        Margin that the whole curve must keep, deg, finite and >= 0 (trusted:
        :class:`attgym.model.objective.Objective` validates it, and
        :meth:`attgym.model.objective.Objective.curve_checker` builds the checker).
    tol_deg : float
        Tolerance of the check, deg: a curve whose true worst margin is within ``tol_deg``
        of ``margin_deg`` may be rejected; a curve below ``margin_deg`` never passes.
    """

    def __init__(
        self,
        omega_0: FloatArray,
        omega_q: FloatArray,
        par: PathParams,
        constraints: Sequence[Constraint],
        margin_deg: float = 0.0,
        tol_deg: float = DEFAULT_TOL_DEG,
    ) -> None:
        self._w0 = np.ascontiguousarray(omega_0, dtype=np.float64)
        self._wq = np.ascontiguousarray(omega_q, dtype=np.float64)
        self._par = par
        self.cones = pack_constraints(constraints)
        self.n_constraints = int(self.cones.beta.size)
        self.margin_deg = float(margin_deg)
        #: Threshold in rad.
        self.mu = math.radians(self.margin_deg)
        self.tol = math.radians(tol_deg)
        self.checks = 0

    @property
    def par(self) -> PathParams:
        """The kernels' settings of the fitted curves (those of the cost model)."""
        return self._par

    @property
    def kernel_args(
        self,
    ) -> tuple[FloatArray, FloatArray, PathParams, PackedCones, float, float]:
        """``(omega_0, omega_q, par, cones, mu, tol)``: the compiled checks' arguments.

        As :func:`attgym.core.feasibility.extension_margins` takes them (end rates in B,
        rad/s, shape (3,); the fit settings; the packed cones; the margin and the
        tolerance, rad).
        """
        return self._w0, self._wq, self._par, self.cones, self.mu, self.tol

    def extension_margins(
        self,
        prefix: FloatArray,
        cands: FloatArray,
        goal: FloatArray,
        cand_is_goal: NDArray[np.bool_],
        check: NDArray[np.bool_],
        prefix_only: bool = True,
    ) -> FloatArray:
        """Decision margins (rad) of ``prefix + [cand] + [goal]`` where ``check``, else inf.

        A value ``> self.mu`` certifies the curve (the goal candidates' whole curve, the
        others' curve up to their waypoint when ``prefix_only``).
        """
        out = np.empty(cands.shape[0])
        if self.n_constraints == 0:
            out[:] = np.inf
            return out
        self.checks += int(np.count_nonzero(check))
        fk.extension_margins(
            prefix, cands, goal, cand_is_goal, check, 1 if prefix_only else 0,
            self._w0, self._wq, self._par, self.cones, self.mu, self.tol, out,
        )  # fmt: skip
        return out

    def completion_margin(
        self,
        prefix: FloatArray,
        cand: int,
        sigma: FloatArray,
        next_hop: NDArray[np.integer],
        goal: int,
    ) -> float:
        """Decision margin (rad) of ``prefix + [cand]`` completed along ``next_hop``.

        Parameters
        ----------
        prefix : ndarray, shape (L, 3), float64, C-contiguous
            Waypoints from the start to the current node.
        cand : int
            Node index into ``sigma`` of the next waypoint.
        sigma : ndarray, shape (K, 3), float64, C-contiguous
            Grid nodes (MRPs).
        next_hop : ndarray, shape (K,), int64
            Next node towards ``goal`` from each node (a shortest-path tree).
        goal : int
            Goal node index.

        Returns
        -------
        float
            ``> self.mu`` exactly when the whole curve is certified to keep the margin
            (:meth:`path_margin` of the completed path).
        """
        if self.n_constraints == 0:
            return math.inf
        self.checks += 1
        args = (self._w0, self._wq, self._par, self.cones, self.mu, self.tol)
        return float(fk.completion_margin(prefix, int(cand), sigma, next_hop, int(goal), *args))

    def path_margin(self, waypoints: FloatArray) -> float:
        """Decision margin (rad) of a whole path: ``> self.mu`` certifies it."""
        if self.n_constraints == 0:
            return math.inf
        res = np.empty(5)
        self.checks += 1
        fk.path_margin(
            np.ascontiguousarray(waypoints, dtype=np.float64), self._w0, self._wq, self._par,
            -1, self.cones, self.mu, self.tol, 1, res,
        )  # fmt: skip
        return float(res[fk.RES_LO] if res[fk.RES_HI] > self.mu else res[fk.RES_HI])

    def reported_margin_deg(self, waypoints: FloatArray) -> float:
        """:func:`reported_margin_deg` of a path's curve, on the compiled fit (deg)."""
        if self.n_constraints == 0:
            return math.inf
        wp = np.ascontiguousarray(waypoints, dtype=np.float64)
        res = np.empty(5)
        args = (self._w0, self._wq, self._par, -1, self.cones)
        fk.path_margin(wp, *args, math.inf, self.tol, 0, res)
        hi, lo = float(res[fk.RES_HI]), float(res[fk.RES_LO])
        if lo <= 0.0 < hi:  # straddles 0: decide at 0
            fk.path_margin(wp, *args, 0.0, self.tol, 1, res)
            if res[fk.RES_HI] > 0.0 and res[fk.RES_LO] > 0.0:
                return math.degrees(hi)
        return math.degrees(lo)


def reported_margin_deg(
    knots: FloatArray,
    ctrl: FloatArray,
    degree: int,
    T: float,
    constraints: Sequence[Constraint],
    tol_deg: float = DEFAULT_TOL_DEG,
    check: MarginCheck | None = None,
) -> float:
    """The worst margin attgym reports for a curve, deg: positive exactly when feasible.

    The certified lower bound (no point of the curve is below it, and it is within
    ``tol_deg`` of the true worst margin), except when the bracket straddles 0: then the
    certified decision at margin 0 settles the sign, and the sampled worst margin (which
    the curve reaches) is reported if the curve keeps every constraint. So
    ``reported > 0`` if and only if the curve is certified to keep every constraint,
    and a violation is never reported as compliant. ``inf`` without constraints.
    ``check``, if given, is this curve's :func:`certified_margin` at ``tol_deg`` (it is
    not computed again).
    """
    if check is None:
        check = certified_margin(knots, ctrl, degree, T, constraints, tol_deg)
    known = check.certain(0.0)
    if known is None and keeps_margin(knots, ctrl, degree, constraints, 0.0, tol_deg):
        return check.margin_deg
    return check.lower_deg
