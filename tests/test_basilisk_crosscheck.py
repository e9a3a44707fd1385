"""Cross-validation of attgym against Basilisk's ``constrainedAttitudeManeuver``.

Basilisk (``pip install bsk``) holds the authors' own C++ implementation of the C0 planner.
On the Basilisk unit test's scenario and on seeded scenarios of ours, these tests check
that attgym builds the same grid (keys, sigma, free flags), that its metric A* path is
never longer, that the same waypoints give the same spline (knots, control points) and
the same C0 (to 1e-9 under Basilisk's quadrature), and they pin down each documented
difference (``docs/basilisk.md``): the shadow-set end rate, two-waypoint paths, start and
goal on one node, least squares on three waypoints and its knot rule, partial paths at the
expansion cap or for an unreachable goal, non-compliant start attitudes, the 1e5 priority
cap of the open-list sort, one-way antipodal links, the boundary-twin tie at the goal, the
continuous-curve check, and one keep-out / keep-in direction per kind.

The whole module is skipped only when Basilisk cannot be imported.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from attgym import MRPGrid, Trajectory, evaluate_path
from attgym.core import bspline
from attgym.core import grid as core_grid
from attgym.core.mrp import (
    B_matrix,
    mrp_distance,
    mrp_switch,
    omega_to_sigma_dot,
    quat_to_mrp,
    sigma_dot_to_omega,
)
from attgym.interop import basilisk as ab
from attgym.interop.basilisk import constraints_from_problem, scenario_from_problem
from attgym.model.constraints import is_compliant

pytestmark = [
    pytest.mark.basilisk,
    # plan() warns when the continuous curve leaves a cone between compliant waypoints
    pytest.mark.filterwarnings("ignore:the planned trajectory violates a constraint"),
]

FloatArray = NDArray[np.float64]

#: Paper's hub inertia (kg m^2), docs/design.md §5.
I_PAPER = ((1700.0, 0.0, 0.0), (0.0, 1700.0, 0.0), (0.0, 0.0, 1800.0))

#: Seeded scenarios: name -> (seed, N, keep-in constraint, nonzero start/goal rates).
SEEDED: dict[str, tuple[int, int, bool, bool]] = {
    "seed0-N5": (0, 5, False, False),
    "seed1-N5-keepin-rates": (1, 5, True, True),
    "seed2-N6-rates": (2, 6, False, True),
    "seed3-N6-keepin": (3, 6, True, False),
    "seed4-N7": (4, 7, False, False),
    "seed5-N7-keepin-rates": (5, 7, True, True),
    "seed6-N8-rates": (6, 8, False, True),
    "seed7-N8-keepin": (7, 8, True, False),
}

#: The Basilisk unit test's own scenario (``test_ConstrainedAttitudeManeuver.py``).
UNIT: dict[str, int] = {"unit-N5": 5, "unit-N6": 6}

CASES = [*UNIT, *SEEDED]


@pytest.fixture(scope="module", autouse=True)
def bsk() -> Any:
    """Skip the module when Basilisk cannot be imported (and only then)."""
    return pytest.importorskip("Basilisk", exc_type=ImportError)


# --------------------------------------------------------------------------- helpers


def _plan() -> Callable[..., Any]:
    """``attgym.plan`` with the paper's waypoint rule, as Basilisk checks (docs/design.md 6.5)."""
    mod = importlib.import_module("attgym")
    fn = getattr(mod, "plan", None)
    if fn is None:
        fn = importlib.import_module("attgym.planning").plan
    return functools.partial(fn, feasibility="waypoints")


def _planning() -> Any:
    return importlib.import_module("attgym.planning")


def path_length(waypoints: FloatArray) -> float:
    """``sum d(sigma_k, sigma_k+1)`` with the shadow-aware distance of docs/design.md §3."""
    w = np.asarray(waypoints, dtype=np.float64)
    return float(np.sum(mrp_distance(w[:-1], w[1:])))


def shadow_end(res: ab.BasiliskResult) -> bool:
    """Whether the last waypoint was fitted as a shadow set."""
    return not np.array_equal(res.spline_waypoints[-1], res.path[-1])


def basilisk_lsq_knots(uk: FloatArray, n_ctrl: int, p: int = 4) -> FloatArray:
    """Least-squares knots as Basilisk 2.12's ``approximate`` builds them.

    Piegl & Tiller eqs. 9.68-9.69 without a clamp: ``d = (q + 1) / (n - p + 1)``,
    ``U[p + j] = (1 - alpha) u_{i-1} + alpha u_i`` with ``i = int(j d)``,
    ``alpha = j d - i``. Same signature as :func:`attgym.core.bspline.lsq_knots`.
    """
    q, n = uk.shape[0] - 1, n_ctrl - 1
    d = (q + 1) / (n - p + 1)
    U = np.concatenate([np.zeros(n + 1), np.ones(p + 1)])
    for j in range(1, n - p + 1):
        i = int(j * d)
        alpha = j * d - i
        U[p + j] = (1.0 - alpha) * uk[i - 1] + alpha * uk[i]
    return U


def _unit(rng: np.random.Generator, n: int = 3) -> tuple[float, ...]:
    v = rng.normal(size=n)
    return tuple(float(x) for x in v / np.linalg.norm(v))


def _usable(p: ab.BasiliskProblem, res: ab.BasiliskResult) -> bool:
    """Basilisk ran to the goal, without its known defects, on a path that lsq can fit."""
    return (
        res.reached_goal
        and np.isfinite(res.path_cost)
        and res.path.shape[0] >= 4
        and not (shadow_end(res) and any(p.omega_BN_B_goal))
    )


@functools.cache
def seeded_problem(seed: int, N: int, keep_in: bool, rates: bool) -> ab.BasiliskProblem:
    """A random instance that Basilisk can solve, redrawn until it can.

    One keep-out body (Basilisk takes one direction per kind) seen by 1-3 random
    boresights with half angles of 10-30 deg; optionally one keep-in body with 1-2
    boresights sharing a 60-85 deg half angle; start and goal uniform over SO(3) (short
    MRP sets); rest to rest, or 0.01 rad/s-sized random end rates; the paper's inertia.
    Redrawn while start or goal violates a constraint, or while Basilisk's metric or
    effort A* hits one of its known defects: start and goal on the same or on adjacent
    nodes (NaN cost), a partial path (expansion cap), NaN in shadow mode, fewer than 4
    waypoints (least squares needs 4), a shadow-set end with a nonzero goal rate
    (Basilisk's end-rate bug, tested on its own in :func:`test_shadow_set_end_rate`), or
    start or goal on the far one of two boundary twins (:func:`test_boundary_twin_tie_at_goal`).
    """
    rng = np.random.default_rng(seed)
    for _ in range(500):
        n_out = int(rng.integers(1, 4))
        out_b = tuple(_unit(rng) for _ in range(n_out))
        out_a = tuple(float(np.deg2rad(rng.uniform(10.0, 30.0))) for _ in range(n_out))
        out_d = _unit(rng)
        in_b: tuple[tuple[float, ...], ...] = ()
        in_a: tuple[float, ...] = ()
        in_d = None
        if keep_in:
            n_in = int(rng.integers(1, 3))
            half = float(np.deg2rad(rng.uniform(60.0, 85.0)))
            in_b, in_a, in_d = tuple(_unit(rng) for _ in range(n_in)), (half,) * n_in, _unit(rng)
        s0 = mrp_switch(quat_to_mrp(np.array(_unit(rng, 4))))
        s1 = mrp_switch(quat_to_mrp(np.array(_unit(rng, 4))))
        w0 = tuple(0.01 * rng.normal(size=3)) if rates else (0.0, 0.0, 0.0)
        w1 = tuple(0.01 * rng.normal(size=3)) if rates else (0.0, 0.0, 0.0)
        p = ab.BasiliskProblem(
            N, I_PAPER, tuple(s0), w0, tuple(s1), w1, 0.03, out_d, out_b, out_a, in_d, in_b, in_a
        )
        cons = constraints_from_problem(p)
        if not (is_compliant(cons, s0) and is_compliant(cons, s1)):
            continue
        runs = [ab.run_basilisk(dataclasses.replace(p, effort=e)) for e in (False, True)]
        if not all(_usable(p, r) for r in runs):
            continue
        grid = MRPGrid(N, cons)
        keys = (tuple(grid.keys[grid.nearest_free(s)].tolist()) for s in (s0, s1))
        if tuple(keys) == (runs[0].key_start, runs[0].key_goal):  # no boundary-twin tie
            return p
    raise RuntimeError(f"no usable instance for seed {seed}")  # pragma: no cover


def problem(case: str, *, effort: bool = False, lsq: bool = False) -> ab.BasiliskProblem:
    """The Basilisk problem of a named case, with the search and fit chosen."""
    base = ab.unit_test_problem(UNIT[case]) if case in UNIT else seeded_problem(*SEEDED[case])
    return dataclasses.replace(base, effort=effort, lsq=lsq)


@functools.cache
def basilisk(case: str, effort: bool = False, lsq: bool = False) -> ab.BasiliskResult:
    """Basilisk's result on a named case (cached: the module is deterministic)."""
    return ab.run_basilisk(problem(case, effort=effort, lsq=lsq))


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


# --------------------------------------------------------------------------- the grid


@pytest.mark.parametrize("case", CASES)
def test_node_sets_agree(case: str) -> None:
    p, res = problem(case), basilisk(case)
    base = MRPGrid(p.N, constraints_from_problem(p))
    grid, i0, i1 = base.with_endpoints(p.sigma_BN_start, p.sigma_BN_goal)
    keys = [tuple(k) for k in grid.keys.tolist()]
    assert set(keys) == set(res.nodes)
    # the same nodes carry the exact start and goal attitudes
    assert keys[i0] == res.key_start and keys[i1] == res.key_goal
    sigma = np.array([res.nodes[k][0] for k in keys])
    free = np.array([res.nodes[k][1] for k in keys])
    np.testing.assert_allclose(sigma, grid.sigma, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(free, grid.free)
    # and the grid before the endpoints are put in, start and goal keys left out
    rest = np.ones(len(base), dtype=bool)
    rest[[i0, i1]] = False
    np.testing.assert_allclose(sigma[rest], base.sigma[rest], rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(free[rest], base.free[rest])
    assert 0 < int(base.free.sum()) < len(base)


# --------------------------------------------------------------------------- the search


@pytest.mark.parametrize("case", CASES)
def test_metric_astar_never_longer(case: str) -> None:
    p, res = problem(case), basilisk(case)
    ours = _plan()(scenario_from_problem(p), method="metric")
    np.testing.assert_array_equal(ours.waypoints[0], p.sigma_BN_start)
    np.testing.assert_array_equal(ours.waypoints[-1], p.sigma_BN_goal)
    length = path_length(ours.waypoints)
    assert length == pytest.approx(ours.path_length, rel=1e-12)
    assert length <= path_length(res.path) + 1e-12


@pytest.mark.parametrize("case", list(UNIT))
def test_effort_astar_same_path_on_unit_test_problem(case: str) -> None:
    p, res = problem(case, effort=True), basilisk(case, effort=True)
    ours = _plan()(scenario_from_problem(p), method="effort", cost="C0")
    assert ours.waypoints.shape == res.path.shape
    np.testing.assert_allclose(ours.waypoints, res.path, rtol=0.0, atol=1e-12)


# --------------------------------------------------------------------------- the spline


#: (case, effort, lsq) runs whose splines are compared. Basilisk's least squares needs 4
#: waypoints; the unit test's metric paths have 3 (see :func:`test_lsq_three_waypoints`).
SPLINE_RUNS = [
    (c, e, lsq)
    for c in CASES
    for e, lsq in ((False, False), (False, True), (True, False))
    if not (c in UNIT and lsq and not e)
]
RUN_IDS = [
    f"{c}-{'effort' if e else 'metric'}-{'lsq' if q else 'interp'}" for c, e, q in SPLINE_RUNS
]


@pytest.mark.parametrize(
    ("case", "effort", "lsq"),
    SPLINE_RUNS,
    ids=RUN_IDS,
)
def test_same_waypoints_same_spline(case: str, effort: bool, lsq: bool) -> None:
    """Basilisk's waypoints fitted by attgym give Basilisk's knots and control points.

    Least squares: Basilisk 2.12 places the interior knots by Piegl & Tiller eqs. 9.68-9.69
    as they stand (:func:`basilisk_lsq_knots`), and so does attgym.
    """
    p, res = problem(case, effort=effort, lsq=lsq), basilisk(case, effort, lsq)
    if lsq and not effort:  # the metric search does not depend on the fit
        np.testing.assert_array_equal(res.path, basilisk(case).path)
    assert not (shadow_end(res) and any(p.omega_BN_B_goal))  # the end-rate bug is not hit
    assert res.knots is not None and res.control_points is not None

    def fit() -> Trajectory:
        return Trajectory.fit(
            res.path,
            p.omega_BN_B_start,
            p.omega_BN_B_goal,
            p.omega_avg,
            time_law="chord",
            mode="lsq" if lsq else "interp",
        )

    traj = fit()
    assert traj.degree == res.degree == 4
    np.testing.assert_allclose(traj.stored, res.spline_waypoints, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(traj.t_waypoints, res.waypoint_times, rtol=1e-12, atol=1e-9)
    assert traj.knots.shape == res.knots.shape
    assert traj.ctrl.shape == res.control_points.shape
    if lsq:
        uk = traj.t_waypoints / traj.T
        n = traj.ctrl.shape[0] - 1
        np.testing.assert_allclose(basilisk_lsq_knots(uk, n + 1), res.knots, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.knots, res.knots, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(traj.ctrl, res.control_points, rtol=0.0, atol=1e-9)
    # and the same curve (sigma, sigma', sigma'' in u) at Basilisk's 100 samples
    s, sd, sdd, _, _ = traj.states(res.sample_t)
    T = traj.T
    np.testing.assert_allclose(s, res.sample_sigma, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(sd * T, res.sample_sigma_dot * T, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(sdd * T**2, res.sample_sigma_ddot * T**2, rtol=0.0, atol=1e-9)


def test_shadow_set_end_rate() -> None:
    """A path ending after a boundary crossing, with a nonzero goal rate (docs/design.md §4).

    The last waypoint is stored as a shadow set. Basilisk imposes the MRP rate of the
    non-shadow goal, ``B(sigma_goal) omega / 4``, on that end point, so its curve ends at
    the wrong body rate; attgym uses ``B(sigma_goal^S)`` and ends at the goal rate. With
    Basilisk's end rate, attgym's fit reproduces Basilisk's control points: the end rate
    is the only difference.
    """
    w_goal = np.array([0.0, 0.0, 0.01])
    p = ab.BasiliskProblem(
        9, I_PAPER, (0.9, 0.1, 0.0), (0, 0, 0), (-0.9, 0.0, 0.1), tuple(w_goal), 0.03, None
    )
    res = ab.run_basilisk(p)
    assert res.reached_goal and shadow_end(res)
    goal = np.array(p.sigma_BN_goal)
    traj = Trajectory.fit(res.path, p.omega_BN_B_start, w_goal, p.omega_avg)
    np.testing.assert_allclose(traj.stored, res.spline_waypoints, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(traj.stored[-1], -goal / (goal @ goal), rtol=1e-15)
    assert res.knots is not None and res.control_points is not None
    np.testing.assert_allclose(traj.knots, res.knots, rtol=0.0, atol=1e-9)

    # attgym: omega(T) is the goal rate; Basilisk: it is not
    np.testing.assert_allclose(traj.omega([traj.T])[0], w_goal, rtol=0.0, atol=1e-12)
    w_end_bsk = sigma_dot_to_omega(res.sample_sigma[-1], res.sample_sigma_dot[-1])
    assert np.linalg.norm(w_end_bsk - w_goal) > 0.1 * np.linalg.norm(w_goal)
    assert not np.allclose(traj.ctrl, res.control_points, rtol=0.0, atol=1e-6)

    # Basilisk's end rate: dMRP with the non-shadow goal, put on the shadow-set end point
    sdq_bsk = B_matrix(goal) @ w_goal / 4.0
    np.testing.assert_allclose(res.sample_sigma_dot[-1], sdq_bsk, rtol=0.0, atol=1e-12)
    sd0 = omega_to_sigma_dot(traj.stored[0], np.array(p.omega_BN_B_start))
    knots, ctrl, _ = bspline.fit_control_points(
        traj.stored, traj.t_waypoints, sd0, sdq_bsk, "interp", None
    )
    np.testing.assert_allclose(knots, res.knots, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(ctrl, res.control_points, rtol=0.0, atol=1e-9)


def test_lsq_three_waypoints() -> None:
    """Least squares on a 3-waypoint path: Basilisk gives NaN, attgym interpolates.

    Basilisk's ``approximate`` asks for ``q + 2 = 4`` control points, too few for degree
    4, and returns NaN control points and a NaN cost. attgym falls back to interpolation
    when there are fewer than 4 waypoints (``q + 3 = 5`` control points).
    """
    p = problem("unit-N5", lsq=True)
    res = ab.run_basilisk(p)
    assert res.path.shape == (3, 3) and res.reached_goal
    assert not np.isfinite(res.path_cost)
    assert res.control_points is not None and np.isnan(res.control_points).any()
    sc = scenario_from_problem(p)
    assert sc.fit == "lsq"
    ev = evaluate_path(sc, res.path)
    interp = Trajectory.fit(res.path, p.omega_BN_B_start, p.omega_BN_B_goal, p.omega_avg)
    np.testing.assert_array_equal(ev.trajectory.ctrl, interp.ctrl)
    assert np.isfinite(ev.costs["C0"])
    c0_interp = basilisk("unit-N5").path_cost
    assert (
        _rel(evaluate_path(sc, res.path, samples=100, wheel_method="rk4").costs["C0"], c0_interp)
        < 1e-9
    )


# --------------------------------------------------------------------------- the cost


@pytest.mark.parametrize(
    ("case", "effort", "lsq"),
    SPLINE_RUNS,
    ids=RUN_IDS,
)
def test_c0_matches(case: str, effort: bool, lsq: bool) -> None:
    """C0 of the same waypoints: 0.5 % with attgym's default, 1e-9 with Basilisk's rule.

    Basilisk integrates C0 by the trapezoid rule over 100 uniform spline samples; attgym's
    default is knot-span Gauss-Legendre. ``wheel_method="rk4"`` uses the trapezoid rule
    over ``samples = 100`` uniform samples, which pins the convention exactly.
    """
    p, res = problem(case, effort=effort, lsq=lsq), basilisk(case, effort, lsq)
    sc = scenario_from_problem(p)
    c0 = evaluate_path(sc, res.path).costs["C0"]
    c0_trap = evaluate_path(sc, res.path, samples=100, wheel_method="rk4").costs["C0"]
    assert _rel(c0, res.path_cost) < 5e-3
    assert _rel(c0_trap, res.path_cost) < 1e-9


# --------------------------------------------------------------------------- differences


def _free_problem(N: int, start: tuple, goal: tuple, **kw: Any) -> ab.BasiliskProblem:
    return ab.BasiliskProblem(
        N, I_PAPER, start, (0.0, 0.0, 0.0), goal, (0.0, 0.0, 0.0), 0.03, None, **kw
    )


@pytest.mark.parametrize("method", ["metric", "effort"])
def test_two_waypoint_path(method: str) -> None:
    """Start and goal on adjacent nodes: Basilisk cannot fit 2 waypoints, attgym can.

    Metric A*: Basilisk returns the direct path with a NaN cost. Effort A*: the direct
    candidate gets a NaN priority, which the open-list sort never picks, so Basilisk
    returns a detour. attgym fits a cubic Hermite segment (degree 3) through the two
    waypoints with both end rates, and effort A* takes the direct path, which is cheaper
    than Basilisk's detour.
    """
    p = _free_problem(5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.25), effort=method == "effort")
    res = ab.run_basilisk(p)
    ours = _plan()(scenario_from_problem(p), method=method, cost="C0")
    assert ours.waypoints.shape == (2, 3)
    assert ours.trajectory.degree == 3
    assert np.isfinite(ours.costs["C0"]) and ours.costs["C0"] > 0.0
    np.testing.assert_allclose(ours.trajectory.omega([0.0, ours.trajectory.T]), 0.0, atol=1e-15)
    if method == "metric":
        assert res.path.shape == (2, 3) and not np.isfinite(res.path_cost)
    else:
        assert res.reached_goal and res.path.shape[0] > 2 and np.isfinite(res.path_cost)
        assert ours.costs["C0"] < evaluate_path(scenario_from_problem(p), res.path).costs["C0"]


def test_start_and_goal_on_one_node() -> None:
    """Basilisk's goal overwrites its start (path = the goal alone); attgym raises."""
    p = _free_problem(5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.05))
    res = ab.run_basilisk(p)
    assert res.key_start == res.key_goal and res.path.shape == (1, 3)
    assert not np.isfinite(res.path_cost)
    with pytest.raises(ValueError, match="same grid node"):
        _plan()(scenario_from_problem(p), method="metric")


def test_unreachable_goal_raises_instead_of_partial_path() -> None:
    """Keep-in cones that split the free set: Basilisk returns a partial path silently."""
    half = np.deg2rad(20.0)
    p = _free_problem(
        5,
        (0.0, 0.0, 0.0),
        (float(np.tan(-np.pi / 8)), 0.0, 0.0),
        keep_in_dir_N=(0.0, 1.0, 0.0),
        keep_in_boresights_B=((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        keep_in_half_angles_rad=(half, half),
    )
    for effort in (False, True):
        res = ab.run_basilisk(dataclasses.replace(p, effort=effort))
        assert res.start_free and res.goal_free
        assert not res.reached_goal and np.isfinite(res.path_cost)
    pl = _planning()
    for method in ("metric", "effort"):
        with pytest.raises(pl.UnreachableGoalError, match="cannot be reached"):
            _plan()(scenario_from_problem(p), method=method)


#: A random N = 7 instance (rest to rest, one keep-out boresight) on which Basilisk's
#: effort A* hits its cap of 100 expansions; attgym's needs 125.
CAPPED = ab.BasiliskProblem(
    N=7,
    I_B=I_PAPER,
    sigma_BN_start=(-0.05353603443423013, 0.6489395285024294, 0.3930586975594245),
    omega_BN_B_start=(0.0, 0.0, 0.0),
    sigma_BN_goal=(-0.25351525333344016, -0.2130780180385871, -0.06590004316034559),
    omega_BN_B_goal=(0.0, 0.0, 0.0),
    omega_avg=0.03,
    keep_out_dir_N=(-0.7704060269850094, -0.6289104096003877, -0.10462432929986094),
    keep_out_boresights_B=((-0.3817153736240891, 0.9142350252655561, 0.13589588704854247),),
    keep_out_half_angles_rad=(0.44959171447531987,),
    effort=True,
)


def test_expansion_cap_raises_instead_of_partial_path() -> None:
    """At its cap Basilisk returns the path to the best open node, with a finite cost.

    attgym raises ExpansionLimitError at the same cap (100), and reaches the goal with
    its default cap.
    """
    res = ab.run_basilisk(CAPPED)
    assert not res.reached_goal and np.isfinite(res.path_cost)
    pl = _planning()
    sc = scenario_from_problem(CAPPED)
    with pytest.raises(pl.ExpansionLimitError, match="max_expansions=100"):
        _plan()(sc, method="effort", cost="C0", max_expansions=100)
    ours = _plan()(sc, method="effort", cost="C0")
    assert ours.expansions > 100
    np.testing.assert_array_equal(ours.waypoints[-1], CAPPED.sigma_BN_goal)
    # Basilisk's partial "cost" is that of a trajectory that does not end at the goal
    assert res.path_cost < ours.costs["C0"]


def test_noncompliant_start_is_an_error() -> None:
    """Basilisk only warns about a start inside a keep-out cone and plans anyway."""
    p = dataclasses.replace(ab.unit_test_problem(5), sigma_BN_start=(0.0, 0.0, 0.0))
    res = ab.run_basilisk(p)  # b_x points at the body: inside the 20 deg keep-out cone
    assert res.start_free is False and res.path.shape[0] >= 2
    with pytest.raises(ValueError, match="start attitude"):
        scenario_from_problem(p)


def test_effort_priority_above_1e5() -> None:
    """Basilisk's open-list sort starts from a minimum of 1e5; attgym has no such cap.

    Scaling the inertia scales C0 and leaves the effort-optimal path unchanged. attgym
    returns the same path; Basilisk, whose priorities now exceed 1e5, loses the goal.
    """
    p = problem("unit-N6", effort=True)
    big = dataclasses.replace(p, I_B=tuple(tuple(1e9 * x for x in row) for row in p.I_B))
    res, res_big = basilisk("unit-N6", effort=True), ab.run_basilisk(big)
    assert res.reached_goal and res.path_cost < 1e5
    assert not res_big.reached_goal
    plan = _plan()
    ours = plan(scenario_from_problem(p), method="effort", cost="C0")
    ours_big = plan(scenario_from_problem(big), method="effort", cost="C0")
    np.testing.assert_array_equal(ours_big.node_path, ours.node_path)
    assert ours_big.costs["C0"] == pytest.approx(1e9 * ours.costs["C0"], rel=1e-9)


def test_many_bright_objects() -> None:
    """Any number of KeepOut / KeepIn objects, each with its own direction.

    Basilisk takes one keep-out and one keep-in direction. With two keep-out bodies and
    two keep-in bodies, a node of attgym's grid is free exactly when it is free in each of
    the four single-body Basilisk runs.
    """
    base = _free_problem(6, (0.0, 0.0, 0.0), (0.0, 0.0, 0.5))
    out_b = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    out_a = (float(np.deg2rad(20.0)), float(np.deg2rad(30.0)))
    in_a = (float(np.deg2rad(100.0)),)
    runs = [
        dataclasses.replace(
            base, keep_out_dir_N=d, keep_out_boresights_B=out_b, keep_out_half_angles_rad=out_a
        )
        for d in ((1.0, 0.0, 0.0), (0.0, -0.6, 0.8))
    ] + [
        dataclasses.replace(
            base,
            keep_in_dir_N=d,
            keep_in_boresights_B=((0.0, 1.0, 0.0),),
            keep_in_half_angles_rad=in_a,
        )
        for d in ((0.0, 1.0, 0.0), (0.6, 0.0, -0.8))
    ]
    cons = [c for r in runs for c in constraints_from_problem(r)]
    assert len({c.direction_N for c in cons}) == 4
    grid = MRPGrid(6, cons)
    keys = [tuple(k) for k in grid.keys.tolist()]
    lattice = np.ones(len(keys), dtype=bool)  # start and goal keys hold exact attitudes
    free_bsk = np.ones(len(keys), dtype=bool)
    n_free_single = []
    for r in runs:
        res = ab.run_basilisk(r)
        lattice &= np.array([k not in (res.key_start, res.key_goal) for k in keys])
        free_bsk &= np.array([res.nodes[k][1] for k in keys])
        n_free_single.append(sum(free for _, free in res.nodes.values()))
    np.testing.assert_array_equal(grid.free[lattice], free_bsk[lattice])
    assert 0 < int(grid.free.sum()) < min(n_free_single)


def test_links_are_undirected_where_basilisks_are_one_way() -> None:
    """Basilisk links a boundary node to its antipode's neighbours, but not back.

    Rebuild Basilisk's two link passes on attgym's keys (26 lattice offsets between free
    nodes, then each free boundary node to the neighbours of its antipodal key) and
    compare: every such link is in attgym's graph in both directions, and the lattice
    links alone are already symmetric, so the one-way links are exactly the antipodal
    ones that are not lattice links.
    """
    p = problem("unit-N6")
    grid = MRPGrid(p.N, constraints_from_problem(p))
    keys = [tuple(k) for k in grid.keys.tolist()]
    index = {k: i for i, k in enumerate(keys)}
    offsets = [tuple(o) for o in np.asarray(core_grid.OFFSETS).tolist()]
    lattice: dict[int, set[int]] = {i: set() for i in range(len(keys))}
    for i, k in enumerate(keys):
        if not grid.free[i]:
            continue
        for o in offsets:
            j = index.get((k[0] + o[0], k[1] + o[1], k[2] + o[2]))
            if j is not None and grid.free[j]:
                lattice[i].add(j)
    bsk_links = {i: set(v) for i, v in lattice.items()}
    for i, k in enumerate(keys):
        if grid.free[i] and grid.boundary[i]:
            anti = index[(-k[0], -k[1], -k[2])]
            bsk_links[i] |= lattice[anti]
    one_way = [(i, j) for i, js in bsk_links.items() for j in js if i not in bsk_links[j]]
    assert one_way, "the scenario should have antipodal links"
    adj = grid.adjacency()
    assert (adj != adj.T).nnz == 0
    ours = {i: set(grid.neighbors(i).tolist()) for i in range(len(keys))}
    for i, js in bsk_links.items():
        assert js <= ours[i]
    for i, j in one_way:
        assert i in ours[j]


def _random_n7(start: tuple, goal: tuple, out: tuple, into: tuple) -> ab.BasiliskProblem:
    """An N = 7 rest-to-rest instance with 3 keep-out boresights and a 2-boresight keep-in."""
    return ab.BasiliskProblem(
        N=7,
        I_B=I_PAPER,
        sigma_BN_start=start,
        omega_BN_B_start=(0.0, 0.0, 0.0),
        sigma_BN_goal=goal,
        omega_BN_B_goal=(0.0, 0.0, 0.0),
        omega_avg=0.03,
        keep_out_dir_N=out[0],
        keep_out_boresights_B=out[1],
        keep_out_half_angles_rad=out[2],
        keep_in_dir_N=into[0],
        keep_in_boresights_B=into[1],
        keep_in_half_angles_rad=(into[2], into[2]),
    )


#: Goal next to the unit sphere, reached through the reverse of an antipodal link.
ONE_WAY = _random_n7(
    (0.4713099126444053, 0.022784265297432247, -0.13016061331591985),
    (-0.9105399701694267, -0.02354976341527978, -0.32524776588481846),
    (
        (-0.43158802920565675, -0.002958269121356305, -0.9020659741339226),
        (
            (-0.6807818631515921, -0.42101780637794595, -0.5993997510147543),
            (0.3023389765684153, 0.2290381479079704, -0.9252743755505444),
            (0.14892271465079254, -0.2905000990405112, -0.9452151699578736),
        ),
        (0.223454864931453, 0.406255689883763, 0.4769661904727928),
    ),
    (
        (-0.5966098282517714, -0.7282110974877039, 0.3372911358591356),
        (
            (0.017214090026592053, 0.972421855141412, -0.23259280029246573),
            (-0.241572331277909, -0.8979031861673935, 0.36798461521020076),
        ),
        1.4261638205338436,
    ),
)

#: Goal whose nearest free nodes are two antipodal boundary twins (a tie in d).
TWIN_TIE = _random_n7(
    (0.19408746927576556, -0.5530241002490349, -0.013578201534515005),
    (0.289906150212284, -0.9026854453779296, -0.04174778312136575),
    (
        (0.3602413117794183, 0.9193357233548218, -0.1582656786896974),
        (
            (0.7715195077220673, 0.5998610622154431, -0.21195366295975948),
            (0.6613190573446056, 0.1793225230983925, -0.7283546780947238),
            (-0.05015494064585544, 0.42076987155665224, -0.9057798833706836),
        ),
        (0.3881110955760432, 0.4904775879623624, 0.5157740613973252),
    ),
    (
        (0.8514842287428339, -0.29143123703538554, 0.43593857627221544),
        (
            (-0.44070647773865707, -0.34579981165093415, -0.8283720726469265),
            (0.34722456281353425, -0.6403874706485868, 0.6850831996299832),
        ),
        1.2493459109760725,
    ),
)


def _compare_both_searches(p: ab.BasiliskProblem) -> tuple[Any, ab.BasiliskResult]:
    """Metric and effort A* of both: attgym's path is shorter and its C0 lower."""
    sc = scenario_from_problem(p)
    plan = _plan()
    metric = plan(sc, method="metric")
    res = ab.run_basilisk(p)
    assert res.reached_goal
    assert path_length(metric.waypoints) < 0.9 * path_length(res.path)
    effort = plan(sc, method="effort", cost="C0")
    res_e = ab.run_basilisk(dataclasses.replace(p, effort=True))
    assert res_e.reached_goal
    assert effort.costs["C0"] < 0.9 * evaluate_path(sc, res_e.path).costs["C0"]
    return metric, res


def test_one_way_links_lengthen_basilisk_paths() -> None:
    """Basilisk cannot step from a node to a boundary node through an antipodal link.

    Both planners put the goal on the same boundary node. attgym's shortest path ends
    with the link from an interior node to that boundary node by way of its antipodal
    key (slot >= 26), the reverse of a link Basilisk makes one way only. Basilisk detours
    through another boundary node: a 14 % longer path, and its effort A* a 41 % higher C0.
    """
    metric, res = _compare_both_searches(ONE_WAY)
    grid = MRPGrid(ONE_WAY.N, constraints_from_problem(ONE_WAY))
    a, b = (int(i) for i in metric.node_path[-2:])
    assert tuple(grid.keys[b]) == res.key_goal and grid.boundary[b] and not grid.boundary[a]
    slot = grid.neighbor_slots(a)[grid.neighbors(a) == b]
    assert slot.size == 1 and slot[0] >= 26
    # Basilisk: the same node, then a boundary node, then the goal
    np.testing.assert_allclose(res.path[-3], metric.waypoints[-2], rtol=0.0, atol=1e-15)
    assert abs(np.linalg.norm(res.path[-2]) - 1.0) < 1e-12


def test_boundary_twin_tie_at_goal() -> None:
    """Two antipodal boundary nodes are the same attitude, so their distances tie.

    Basilisk keeps the first in key order and puts the goal on the twin across the ball,
    whose lattice neighbours lie on the other side; attgym breaks the tie by the
    Euclidean distance to the goal's short set. Basilisk's path is 37 % longer.
    """
    _compare_both_searches(TWIN_TIE)
    res = ab.run_basilisk(TWIN_TIE)
    grid = MRPGrid(TWIN_TIE.N, constraints_from_problem(TWIN_TIE))
    _, _, i_goal = grid.with_endpoints(TWIN_TIE.sigma_BN_start, TWIN_TIE.sigma_BN_goal)
    ours = tuple(grid.keys[i_goal].tolist())
    assert res.key_goal == tuple(-k for k in ours) != ours
    goal = np.array(TWIN_TIE.sigma_BN_goal)
    twins = grid.sigma[[grid.index_of(ours), grid.index_of(res.key_goal)]]
    d = mrp_distance(twins, goal)
    assert abs(d[0] - d[1]) < 1e-6
    assert np.linalg.norm(twins[0] - goal) < np.linalg.norm(twins[1] - goal)


def test_continuous_curve_is_checked() -> None:
    """Basilisk checks the nodes only; attgym also samples the fitted curve (docs/design.md §5).

    On this instance every waypoint of Basilisk's path is compliant, yet the spline
    through them leaves the keep-in cone; attgym reports a negative margin, and
    :func:`attgym.plan` warns.
    """
    case = "seed1-N5-keepin-rates"
    p, res = problem(case), basilisk(case)
    sc = scenario_from_problem(p)
    assert is_compliant(sc.constraints, res.path).all()
    assert evaluate_path(sc, res.path).min_margin_deg < -1.0
    pl = _planning()
    with pytest.warns(pl.ConstraintViolationWarning, match="violates a constraint"):
        ours = _plan()(sc, method="metric")
    assert not ours.compliant


def test_seeded_instances_are_reproducible() -> None:
    """The same seed gives the same instance (the redraw loop is deterministic)."""
    spec = SEEDED["seed0-N5"]
    a = seeded_problem(*spec)
    seeded_problem.cache_clear()
    assert seeded_problem(*spec) == a
