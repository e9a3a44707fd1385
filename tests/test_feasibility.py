"""Feasibility of the continuous curve (docs/design.md §5.7 and 6.5).

The certified check is compared with a much finer dense check; the planners with
``feasibility="continuous"`` are checked to return only curves that the fine check
finds compliant, and the bad inputs of ``margin_deg`` to be refused.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from attgym import KeepIn, KeepOut, Trajectory, plan
from attgym.core.mrp import mrp_to_dcm
from attgym.model.certification import (
    DEFAULT_TOL_DEG,
    certified_margin,
    inflated,
    keeps_margin,
    reported_margin_deg,
)
from attgym.model.constraints import margins_deg
from attgym.planning import ConstraintViolationWarning, InfeasibleTrajectoryError
from attgym.scenarios import get_suite

#: Samples of the fine reference check (200 times the old default of 2001).
FINE = 400_001


def fine_min(traj: Trajectory, constraints: object) -> float:
    """Worst margin on FINE uniform samples, deg (chunked to bound memory)."""
    tt = np.linspace(0.0, traj.T, FINE)
    return float(
        min(margins_deg(constraints, traj.sigma(c)).min() for c in np.array_split(tt, 20))  # type: ignore[arg-type]
    )


def _paths() -> list[tuple[Trajectory, tuple[object, ...]]]:
    suite = get_suite("test")
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConstraintViolationWarning)
        for i in (1, 3, 20, 63, 75):
            sc = suite[i]
            p = plan(sc, method="effort", cost="C1", feasibility="waypoints")
            out.append((p.trajectory, sc.constraints))
    return out


@pytest.fixture(scope="module")
def paths() -> list[tuple[Trajectory, tuple[object, ...]]]:
    return _paths()


def test_certified_margin_brackets_a_much_finer_check(
    paths: list[tuple[Trajectory, tuple[object, ...]]],
) -> None:
    for traj, cons in paths:
        mc = traj.certified_margin(cons)  # type: ignore[arg-type]
        fine = fine_min(traj, cons)
        # the certified lower bound is never above the fine minimum ...
        assert mc.lower_deg <= fine + 1e-9
        # ... and the bracket is within the stated tolerance
        assert mc.margin_deg - mc.lower_deg <= DEFAULT_TOL_DEG + 1e-12
        # the fine check itself errs by less than |omega| dt / 2 (< 1e-4 deg here)
        assert fine <= mc.margin_deg + 1e-4


def test_old_sampled_check_misses_what_the_certified_one_finds() -> None:
    # test[63]: 2001 samples miss the depth of the keep-in violation by 0.006 deg
    sc = get_suite("test")[63]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConstraintViolationWarning)
        traj = plan(sc, method="effort", cost="C1", feasibility="waypoints").trajectory
    sampled = traj.worst_margin(sc.constraints, 2001)[0]
    mc = traj.certified_margin(sc.constraints)
    assert sampled - mc.margin_deg > 5 * DEFAULT_TOL_DEG


@pytest.mark.parametrize("frac", [0.31, 0.5, 0.77])
def test_a_narrow_cone_between_samples_is_found(
    paths: list[tuple[Trajectory, tuple[object, ...]]], frac: float
) -> None:
    """A keep-out cone centred on the boresight at a time between two of 2001 samples."""
    traj = paths[4][0]
    tt = traj.uniform_times(2001)
    k = int(frac * 2000)
    t_star = 0.5 * (tt[k] + tt[k + 1])
    b_B = np.array([0.0, 0.0, 1.0])
    b_N = mrp_to_dcm(traj.sigma([t_star])[0]).T @ b_B
    rate_deg = math.degrees(np.linalg.norm(traj.omega([t_star])[0])) * (tt[1] - tt[0])
    beta = 0.25 * rate_deg  # far narrower than the boresight moves between two samples
    cone = (KeepOut(b_B, b_N, beta),)
    assert traj.worst_margin(cone, 2001)[0] > 0.0  # the sampled check misses it
    mc = traj.certified_margin(cone)
    assert mc.margin_deg < 0.0
    assert mc.margin_deg <= -beta + 1e-6 + DEFAULT_TOL_DEG
    assert not keeps_margin(traj.knots, traj.ctrl, traj.degree, cone)
    assert reported_margin_deg(traj.knots, traj.ctrl, traj.degree, traj.T, cone) < 0.0


def test_keep_in_cone_and_no_constraints(
    paths: list[tuple[Trajectory, tuple[object, ...]]],
) -> None:
    traj = paths[0][0]
    b_B = np.array([1.0, 0.0, 0.0])
    b_N = mrp_to_dcm(traj.sigma([0.0])[0]).T @ b_B
    cone = (KeepIn([b_B, [0.0, 1.0, 0.0]], b_N, 30.0),)
    mc = traj.certified_margin(cone)
    assert mc.lower_deg <= fine_min(traj, cone) + 1e-9 <= mc.margin_deg + 1e-4
    none = certified_margin(traj.knots, traj.ctrl, traj.degree, traj.T, ())
    assert none.margin_deg == math.inf and none.which == -1


SUITE = get_suite("test")


@pytest.mark.parametrize("method,cost", [("effort", "C1"), ("effort", "C0"), ("metric", "C0")])
@pytest.mark.parametrize("i", [1, 20, 75])
def test_continuous_plans_keep_every_constraint(method: str, cost: str, i: int) -> None:
    sc = SUITE[i]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConstraintViolationWarning)
        paper = plan(sc, method=method, cost=cost, feasibility="waypoints")
    if method == "effort":
        assert not paper.compliant  # these instances violate under the paper's rule
    p = plan(sc, method=method, cost=cost)
    assert p.feasibility == "continuous" and p.feasible and p.compliant
    assert p.min_margin_deg > 0.0
    assert fine_min(p.trajectory, sc.constraints) > 0.0


@pytest.mark.parametrize("method", ["effort", "metric"])
def test_a_feasible_paper_path_is_kept_node_for_node(method: str) -> None:
    seen = 0
    for i in range(12):
        sc = SUITE[i]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            a = plan(sc, method=method, cost="C1", feasibility="waypoints")
        if not a.compliant:
            continue
        seen += 1
        b = plan(sc, method=method, cost="C1")
        assert b.node_path.tolist() == a.node_path.tolist()
        assert b.costs == a.costs
    assert seen >= 6


def test_waypoint_rule_warns_and_reports_the_violation() -> None:
    with pytest.warns(ConstraintViolationWarning, match="feasibility='continuous'"):
        p = plan(SUITE[75], method="effort", cost="C1", feasibility="waypoints")
    assert not p.feasible and p.min_margin_deg < -19.0


def test_margin_deg_is_kept_by_the_whole_curve() -> None:
    sc = SUITE[75]
    p = plan(sc, method="effort", cost="C1", margin_deg=3.0)
    assert p.margin_deg == 3.0 and p.feasible
    assert fine_min(p.trajectory, sc.constraints) > 3.0


def test_no_feasible_trajectory_is_an_error_not_a_path() -> None:
    # test[52]: the start lies 1.7 deg from a keep-in cone's edge, turning out of it
    with pytest.raises(InfeasibleTrajectoryError, match="continuous curve keeps") as exc:
        plan(SUITE[52], method="effort", cost="C1")
    assert exc.value.best_margin_deg < 0.0 and exc.value.margin_deg == 0.0
    with pytest.raises(InfeasibleTrajectoryError, match="feasibility='waypoints'"):
        plan(SUITE[52], method="metric")


@pytest.mark.parametrize("bad", [-1.0, -1e-12, math.nan, math.inf, True, "1", None])
def test_bad_margin_is_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="margin_deg"):
        plan(SUITE[0], margin_deg=bad)  # type: ignore[arg-type]


def test_margin_that_the_start_does_not_keep_names_the_constraint() -> None:
    sc = SUITE[52]  # start 1.73 deg inside the edge of constraints[3], a KeepIn
    with pytest.raises(ValueError, match=r"margin_deg=2 is not kept by the start.*KeepIn"):
        plan(sc, method="effort", cost="C1", margin_deg=2.0)


def test_margin_that_a_cone_cannot_keep_is_refused() -> None:
    with pytest.raises(ValueError, match=r"cannot be kept from constraints\[0\]"):
        inflated((KeepIn((1, 0, 0), (1, 0, 0), 10.0),), 10.0)
    with pytest.raises(ValueError, match="feasibility"):
        plan(SUITE[0], feasibility="curve")


def test_stored_references_have_no_violating_success() -> None:
    """Feasible by default: 0 violating trajectories among the references' successes."""
    from attgym.benchmark.references import REFERENCE_SOLVERS, load_reference

    for name in ("test", "hard", "paper", "val"):
        suite = get_suite(name)
        for solver in REFERENCE_SOLVERS:
            run = load_reference(suite, solver)
            bad = [
                r.index
                for r in run.results
                if r.success and r.min_margin_deg is not None and not r.min_margin_deg > 0.0
            ]
            assert bad == [], (name, solver, bad[:5])
            assert sum(r.success for r in run.results) >= 0.9 * len(run.results)
