"""`Trajectory`: the degree-4 B-spline reference through a waypoint path (docs/design.md §4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.core import bspline
from attgym.core.mrp import (
    mrp_distance,
    mrp_switch,
    omega_to_sigma_dot,
    sigma_ddot_to_omega_dot,
    sigma_dot_to_omega,
)
from attgym.model.certification import DEFAULT_TOL_DEG, MarginCheck, certified_margin
from attgym.model.constraints import Constraint, margins_deg
from attgym.model.limits import is_integer

if TYPE_CHECKING:
    from attgym.model.scenario import Scenario

FloatArray = NDArray[np.float64]


def _n_ctrl_of(scenario: Scenario, waypoints: ArrayLike) -> int | None:
    """The scenario's ``n_ctrl`` for a path: at most ``k + 1``, None below 4 waypoints."""
    k = np.shape(waypoints)[0] if np.ndim(waypoints) == 2 else 0
    n = scenario.n_ctrl
    return None if n is None or k < 4 else min(n, k + 1)  # k < 4: interpolated


@dataclass(frozen=True)
class Trajectory:
    """A fitted reference trajectory ``sigma(t)``, ``t`` in ``[0, T]``.

    Build it with :meth:`fit`. The curve runs through the *stored* waypoints (shadow
    sets after a boundary crossing, docs/design.md §4), so it is continuous in R^3 and may
    leave the unit sphere; :meth:`sigma` returns those values, :meth:`sigma_short` the
    short sets.

    Attributes
    ----------
    waypoints : ndarray, shape (q+1, 3)
        Waypoints as given (``|sigma| <= 1``).
    stored : ndarray, shape (q+1, 3)
        Waypoints as fitted.
    t_waypoints : ndarray, shape (q+1,)
        Time tags, s.
    knots : ndarray
        Clamped knot vector in ``u = t/T``.
    ctrl : ndarray, shape (n+1, 3)
        Control points.
    degree : int
        4, or 3 for a two-waypoint path.
    """

    waypoints: FloatArray
    stored: FloatArray
    t_waypoints: FloatArray
    knots: FloatArray
    ctrl: FloatArray
    degree: int

    @classmethod
    def fit(
        cls,
        waypoints: ArrayLike,
        omega_BN_B_start: ArrayLike,
        omega_BN_B_goal: ArrayLike,
        omega_avg: float,
        time_law: bspline.TimeLaw = "chord",
        mode: bspline.FitMode = "interp",
        n_ctrl: int | None = None,
    ) -> Trajectory:
        """Fit the trajectory (eqs. 13-14) through waypoints with both end rates.

        Parameters
        ----------
        waypoints : array_like, shape (q+1, 3)
            MRP waypoints, ``q >= 1``; consecutive waypoints must be distinct attitudes.
        omega_BN_B_start, omega_BN_B_goal : array_like, shape (3,)
            Body rates at both ends, rad/s. The MRP rate at an end uses ``B`` of the set
            stored there (docs/design.md §4.4: shadow-set ends get the shadow-set rate).
        omega_avg : float
            Mean rate of the time law, rad/s.
        time_law, mode, n_ctrl
            See :func:`attgym.core.bspline.waypoint_times` and
            :func:`attgym.core.bspline.fit_control_points`.
        """
        wp = np.asarray(waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 3:
            raise ValueError(f"waypoints must have shape (k, 3), got {wp.shape}")
        if wp.shape[0] < 2:
            raise ValueError(f"a trajectory needs at least two waypoints, got {wp.shape[0]}")
        if not np.all(np.isfinite(wp)):
            raise ValueError("waypoints must be finite (found NaN or inf)")
        w0 = np.asarray(omega_BN_B_start, dtype=np.float64)
        wq = np.asarray(omega_BN_B_goal, dtype=np.float64)
        if (
            w0.shape != (3,)
            or wq.shape != (3,)
            or not (np.all(np.isfinite(w0)) and np.all(np.isfinite(wq)))
        ):
            raise ValueError("end rates must be finite 3-vectors in rad/s")
        if not np.isfinite(omega_avg) or omega_avg <= 0.0:
            raise ValueError(f"omega_avg must be a positive rate in rad/s, got {omega_avg!r}")
        if mode == "lsq" and n_ctrl is not None and not 5 <= n_ctrl <= wp.shape[0] + 1:
            raise ValueError(
                f"n_ctrl={n_ctrl} is outside [5, q + 2] = [5, {wp.shape[0] + 1}] "
                f"for {wp.shape[0]} waypoints"
            )
        wp = mrp_switch(wp)
        steps = mrp_distance(wp[:-1], wp[1:])
        if np.any(steps <= 1e-12):
            k = int(np.argmin(steps))
            raise ValueError(
                f"waypoints {k} and {k + 1} are the same attitude; "
                "consecutive waypoints must differ"
            )
        return cls._fit_trusted(wp, w0, wq, float(omega_avg), time_law, mode, n_ctrl)

    @classmethod
    def _fit_trusted(
        cls,
        waypoints: FloatArray,
        omega_BN_B_start: FloatArray,
        omega_BN_B_goal: FloatArray,
        omega_avg: float,
        time_law: bspline.TimeLaw,
        mode: bspline.FitMode,
        n_ctrl: int | None,
    ) -> Trajectory:
        """:meth:`fit` after its checks, for inputs known to pass them.

        ``waypoints`` (q+1, 3) float64, short sets (:func:`attgym.core.mrp.mrp_switch`),
        finite, consecutive waypoints distinct attitudes; end rates (3,) float64 in
        rad/s, finite; ``omega_avg`` > 0 rad/s; ``n_ctrl`` in range.
        """
        wp = waypoints
        stored = bspline.store_waypoints(wp)
        t = bspline.waypoint_times(stored, omega_avg, time_law)
        sd0 = omega_to_sigma_dot(stored[0], omega_BN_B_start)
        sdq = omega_to_sigma_dot(stored[-1], omega_BN_B_goal)
        U, ctrl, p = bspline.fit_control_points(stored, t, sd0, sdq, mode, n_ctrl)
        for a in (wp, stored, t, U, ctrl):
            a.setflags(write=False)
        return cls(wp, stored, t, U, ctrl, p)

    @classmethod
    def for_scenario(cls, scenario: Scenario, waypoints: ArrayLike) -> Trajectory:
        """:meth:`fit` with a scenario's end rates, ``omega_avg``, time law and fit mode.

        The scenario's ``n_ctrl`` is a most: a path of ``k`` waypoints gets at most
        ``k + 1`` (``q + 2``) control points, as in the compiled evaluator (and paths of
        fewer than 4 waypoints are interpolated).
        """
        s = scenario
        return cls.fit(
            waypoints, s.omega_BN_B_start, s.omega_BN_B_goal, s.omega_avg,
            s.time_law, s.fit, _n_ctrl_of(s, waypoints),
        )  # fmt: skip

    @classmethod
    def for_grid_path(cls, scenario: Scenario, waypoints: FloatArray) -> Trajectory:
        """:meth:`for_scenario` of a path of grid nodes, without :meth:`fit`'s checks.

        For the planners' own paths (:func:`attgym.planning.plan`): the nodes of a path
        on the grid, from the exact start to the exact goal attitude, are finite and
        distinct, and a scenario's end rates and settings were validated when it was
        built. The same bits as :meth:`for_scenario`.

        Parameters
        ----------
        scenario : Scenario
        waypoints : ndarray, shape (k, 3), float64
            MRPs ``sigma_BN`` of the path's nodes.

        Returns
        -------
        Trajectory
        """
        s = scenario
        return cls._fit_trusted(
            mrp_switch(np.asarray(waypoints, dtype=np.float64)),
            np.asarray(s.omega_BN_B_start, dtype=np.float64),
            np.asarray(s.omega_BN_B_goal, dtype=np.float64),
            float(s.omega_avg),
            s.time_law,
            s.fit,
            _n_ctrl_of(s, waypoints),
        )

    @property
    def T(self) -> float:
        """Duration, s."""
        return float(self.t_waypoints[-1])

    def states(
        self, t: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``sigma, sigma_dot, sigma_ddot, omega, omega_dot`` at times ``t``.

        Parameters
        ----------
        t : array_like, shape (S,)
            Times in ``[0, T]``, s (clipped to it).

        Returns
        -------
        tuple of ndarray, each shape (S, 3)
            MRP (stored sets), 1/s, 1/s^2, rad/s (eq. 4), rad/s^2 (eq. 8).
        """
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        s, sd, sdd = bspline.evaluate_spline(self.knots, self.ctrl, self.degree, self.T, tt)
        w = sigma_dot_to_omega(s, sd)
        wd = sigma_ddot_to_omega_dot(s, sd, sdd)
        return s, sd, sdd, w, wd

    def sigma(self, t: ArrayLike) -> FloatArray:
        """MRP on the curve (stored sets, possibly ``|sigma| > 1``), shape (S, 3)."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        u = np.clip(tt / self.T, 0.0, 1.0)
        return np.asarray(bspline.spline_of(self.knots, self.ctrl, self.degree)(u))

    def sigma_short(self, t: ArrayLike) -> FloatArray:
        """MRP switched to the short set ``|sigma| <= 1``, shape (S, 3)."""
        return mrp_switch(self.sigma(t))

    def omega(self, t: ArrayLike) -> FloatArray:
        """Body rate in B, rad/s, shape (S, 3) (eq. 4)."""
        return self.states(t)[3]

    def omega_dot(self, t: ArrayLike) -> FloatArray:
        """Body acceleration in B, rad/s^2, shape (S, 3) (eq. 8)."""
        return self.states(t)[4]

    def uniform_times(self, samples: int) -> FloatArray:
        """``samples`` equally spaced times from 0 to T, s."""
        return np.linspace(0.0, self.T, samples)

    def worst_margin(
        self, constraints: Sequence[Constraint], samples: int = 2001
    ) -> tuple[float, float, int]:
        """Worst constraint margin along the continuous curve (docs/design.md §5).

        Parameters
        ----------
        constraints : sequence of KeepOut / KeepIn
        samples : int
            Dense uniform samples in time.

        Returns
        -------
        margin_deg : float
            Smallest signed margin over time and constraints, deg (positive = compliant);
            ``inf`` without constraints.
        t_worst : float
            Time of the worst margin, s.
        which : int
            Index of the constraint attaining it (-1 without constraints).
        """
        if not is_integer(samples):
            raise TypeError(f"samples must be an integer, got {samples!r}")
        if samples < 2:
            raise ValueError(f"samples={samples} must be >= 2 (the curve's two ends at least)")
        if len(constraints) == 0:
            return float("inf"), 0.0, -1
        tt = self.uniform_times(int(samples))
        m = margins_deg(constraints, self.sigma(tt))  # (S, n)
        flat = int(np.argmin(m))
        i, j = np.unravel_index(flat, m.shape)
        return float(m[i, j]), float(tt[i]), int(j)

    def certified_margin(
        self, constraints: Sequence[Constraint], tol_deg: float = DEFAULT_TOL_DEG
    ) -> MarginCheck:
        """Worst constraint margin of the continuous curve, certified to ``tol_deg``.

        Unlike :meth:`worst_margin`, which samples, this bounds the margin between its
        samples by the body rate (docs/design.md §5.7,
        :mod:`attgym.core.feasibility`): no point of the curve has a margin below
        ``lower_deg``, and ``margin_deg`` is reached.

        Parameters
        ----------
        constraints : sequence of KeepOut / KeepIn
        tol_deg : float
            Tolerance, deg (default :data:`attgym.model.certification.DEFAULT_TOL_DEG`).

        Returns
        -------
        attgym.model.certification.MarginCheck
        """
        return certified_margin(self.knots, self.ctrl, self.degree, self.T, constraints, tol_deg)
