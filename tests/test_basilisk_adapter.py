"""Tests of the adapter to Basilisk's constrainedAttitudeManeuver (skipped without bsk)."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from attgym.interop import basilisk as ab

pytestmark = pytest.mark.basilisk

# docs/design.md §3: node counts (all / on |sigma| = 1).
SPEC_COUNTS = {5: (437, 186), 6: (763, 278), 7: (1309, 414), 8: (1911, 546), 9: (2817, 714)}

I_PAPER = ((1700.0, 0.0, 0.0), (0.0, 1700.0, 0.0), (0.0, 0.0, 1800.0))


@pytest.fixture
def bsk():
    return pytest.importorskip("Basilisk")


def _b_matrix(s):
    s = np.asarray(s, dtype=float)
    sk = np.array([[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]])
    return (1.0 - s @ s) * np.eye(3) + 2.0 * sk + 2.0 * np.outer(s, s)


def _free_problem(N, start, goal, **kw):
    return ab.BasiliskProblem(
        N, I_PAPER, start, (0.0, 0.0, 0.0), goal, (0.0, 0.0, 0.0), 0.03, None, **kw
    )


def test_missing_basilisk_raises_helpful_import_error(monkeypatch):
    for name in [m for m in sys.modules if m == "Basilisk" or m.startswith("Basilisk.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, "Basilisk", None)
    with pytest.raises(ImportError, match=r"pip install attgym\[basilisk\]"):
        ab.run_basilisk(ab.unit_test_problem())
    with pytest.raises(ImportError, match=r"pip install attgym\[basilisk\]"):
        ab.basilisk_spline(np.zeros((3, 3)), [0.0, 1.0, 2.0], [0, 0, 0], [0, 0, 0])


@pytest.mark.parametrize("N", sorted(SPEC_COUNTS))
def test_node_counts_match_spec(bsk, N):
    res = ab.run_basilisk(ab.unit_test_problem(N))
    total, boundary = SPEC_COUNTS[N]
    assert res.node_count == total
    n_boundary = sum(abs(np.linalg.norm(s) - 1.0) < 1e-5 for s, _ in res.nodes.values())
    assert n_boundary == boundary == res.boundary_node_count
    assert all(max(map(abs, key)) <= N - 1 for key in res.nodes)


@pytest.mark.parametrize("N", [5, 6])
@pytest.mark.parametrize("effort", [False, True])
def test_unit_test_problem_path(bsk, N, effort):
    prob = ab.unit_test_problem(N, effort=effort)
    res = ab.run_basilisk(prob)
    assert res.reached_goal
    np.testing.assert_array_equal(res.path[0], prob.sigma_BN_start)
    np.testing.assert_array_equal(res.path[-1], prob.sigma_BN_goal)
    assert res.path.shape[1] == 3 and res.path.shape[0] >= 3
    assert np.isfinite(res.path_cost) and res.path_cost > 0.0
    assert res.wall_time_s > 0.0
    assert res.start_free and res.goal_free
    # start and goal replaced the nodes at keyS / keyG, exactly
    np.testing.assert_array_equal(res.nodes[res.key_start][0], prob.sigma_BN_start)
    np.testing.assert_array_equal(res.nodes[res.key_goal][0], prob.sigma_BN_goal)
    # every waypoint is a free node of the map
    node_sigmas = np.array([s for s, free in res.nodes.values() if free])
    for w in res.path:
        assert np.min(np.abs(node_sigmas - w).max(axis=1)) == 0.0


def test_grid_nodes_on_the_lattice(bsk):
    N = 6
    prob = ab.unit_test_problem(N)
    res = ab.run_basilisk(prob)
    for key, (sigma, _) in res.nodes.items():
        if key in (res.key_start, res.key_goal):
            continue
        lattice = np.array(key) / (N - 1)
        if np.linalg.norm(lattice) <= 1.0:
            np.testing.assert_allclose(sigma, lattice, rtol=0, atol=1e-15)
        else:  # boundary completion: on the unit sphere, signs of the key
            assert abs(np.linalg.norm(sigma) - 1.0) < 1e-12
            assert np.all(np.sign(sigma) == np.sign(key))
    assert 0 < res.free_node_count < res.node_count


@pytest.mark.parametrize("effort", [False, True])
def test_spline_read_back(bsk, effort):
    prob = ab.unit_test_problem(5, effort=effort)
    res = ab.run_basilisk(prob)
    q = res.path.shape[0] - 1
    assert res.degree == 4
    assert res.control_points is not None and res.knots is not None
    assert res.control_points.shape == (q + 3, 3)
    assert res.knots.shape == (q + 3 + 4 + 1,)
    np.testing.assert_array_equal(res.knots[:5], 0.0)
    np.testing.assert_array_equal(res.knots[-5:], 1.0)
    # no boundary crossing here: the spline waypoints are the path
    np.testing.assert_array_equal(res.spline_waypoints, res.path)
    # chord time law: t_k = (4 / omega_avg) * cumulative distance
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(res.path, axis=0), axis=1))])
    np.testing.assert_allclose(res.waypoint_times, 4.0 * chord / prob.omega_avg, rtol=1e-12)
    # clamped curve through start and goal, samples uniform over [0, T]
    assert res.sample_sigma.shape == (100, 3)
    np.testing.assert_allclose(res.sample_sigma[0], prob.sigma_BN_start, atol=1e-12)
    np.testing.assert_allclose(res.sample_sigma[-1], prob.sigma_BN_goal, atol=1e-12)
    np.testing.assert_allclose(res.sample_t, np.linspace(0.0, res.duration_s, 100), atol=1e-9)
    np.testing.assert_allclose(res.sample_sigma_dot[[0, -1]], 0.0, atol=1e-15)  # rest to rest


def test_basilisk_spline_reproduces_module(bsk):
    # nonzero end rates: the module imposes dMRP(sigma, omega) = B(sigma) omega / 4
    w0, wq = (0.0, 0.0, 0.01), (0.005, 0.0, 0.0)
    prob = dataclasses.replace(ab.unit_test_problem(6, effort=True), omega_BN_B_start=w0)
    prob = dataclasses.replace(prob, omega_BN_B_goal=wq)
    res = ab.run_basilisk(prob)
    sd0 = _b_matrix(prob.sigma_BN_start) @ np.array(w0) / 4.0
    sdq = _b_matrix(prob.sigma_BN_goal) @ np.array(wq) / 4.0
    knots, ctrl = ab.basilisk_spline(res.spline_waypoints, res.waypoint_times, sd0, sdq)
    assert res.knots is not None and res.control_points is not None
    np.testing.assert_allclose(knots, res.knots, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ctrl, res.control_points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.sample_sigma_dot[0], sd0, atol=1e-12)
    np.testing.assert_allclose(res.sample_sigma_dot[-1], sdq, atol=1e-12)


def test_least_squares(bsk):
    prob = _free_problem(7, (0.0, 0.0, 0.0), (0.1, 0.3, 0.6), lsq=True)
    res = ab.run_basilisk(prob)
    q = res.path.shape[0] - 1
    assert q >= 3 and res.reached_goal
    assert res.control_points is not None and res.control_points.shape == (q + 2, 3)
    assert np.isfinite(res.path_cost) and res.path_cost > 0.0
    knots, ctrl = ab.basilisk_spline(
        res.spline_waypoints, res.waypoint_times, [0, 0, 0], [0, 0, 0], lsq=True
    )
    np.testing.assert_allclose(ctrl, res.control_points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(knots, res.knots, rtol=0, atol=1e-15)


def test_boundary_crossing_stores_shadow_sets_with_non_shadow_end_rate(bsk):
    w_goal = (0.0, 0.0, 0.01)
    prob = ab.BasiliskProblem(
        9, I_PAPER, (0.9, 0.1, 0.0), (0, 0, 0), (-0.9, 0.0, 0.1), w_goal, 0.03, None
    )
    res = ab.run_basilisk(prob)
    assert res.reached_goal
    goal = np.array(prob.sigma_BN_goal)
    np.testing.assert_allclose(res.spline_waypoints[-1], -goal / (goal @ goal), rtol=1e-15)
    # Basilisk imposes the rate of the non-shadow goal on the shadow-set end point
    np.testing.assert_allclose(
        res.sample_sigma_dot[-1], _b_matrix(goal) @ np.array(w_goal) / 4.0, atol=1e-12
    )


def test_unreachable_goal_gives_partial_path(bsk):
    # keep-in: b_y or b_z within 20 deg of N_y -- two disjoint attitude sets
    half = np.deg2rad(20.0)
    prob = _free_problem(
        5,
        (0.0, 0.0, 0.0),
        (np.tan(-np.pi / 8), 0.0, 0.0),
        keep_in_dir_N=(0.0, 1.0, 0.0),
        keep_in_boresights_B=((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        keep_in_half_angles_rad=(half, half),
    )
    res = ab.run_basilisk(prob)
    assert res.start_free and res.goal_free
    assert not res.reached_goal


def test_adjacent_start_goal_cannot_be_fitted(bsk):
    res = ab.run_basilisk(_free_problem(5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.25)))
    assert res.reached_goal and res.path.shape == (2, 3)
    assert not np.isfinite(res.path_cost)


def test_deterministic_and_fresh_module_per_call(bsk):
    prob = ab.unit_test_problem(6, effort=True)
    a, b = ab.run_basilisk(prob), ab.run_basilisk(prob)
    np.testing.assert_array_equal(a.path, b.path)
    assert a.path_cost == b.path_cost
    assert a.nodes.keys() == b.nodes.keys()


def test_quiet_redirects_fd1(bsk, capfd):
    prob = _free_problem(5, (0.0, 0.0, 0.0), (0.0, 0.3, 0.4))
    ab.run_basilisk(prob, quiet=True)
    print("python still prints")
    out = capfd.readouterr().out
    assert "BSK_WARNING" not in out and "python still prints" in out
    ab.run_basilisk(prob, quiet=False)
    assert "no celBodyMsgs" in capfd.readouterr().out


def test_problem_validation():
    good = ab.unit_test_problem()
    with pytest.raises(ValueError, match="N must be"):
        dataclasses.replace(good, N=21)
    with pytest.raises(ValueError, match="symmetric positive definite"):
        dataclasses.replace(good, I_B=((1, 0, 0), (0, -1, 0), (0, 0, 1)))
    with pytest.raises(ValueError, match="omega_avg"):
        dataclasses.replace(good, omega_avg=0.0)
    with pytest.raises(ValueError, match="half angles"):
        dataclasses.replace(good, keep_out_half_angles_rad=())
    with pytest.raises(ValueError, match="at most 10"):
        dataclasses.replace(
            good, keep_out_boresights_B=((1, 0, 0),) * 11, keep_out_half_angles_rad=(0.1,) * 11
        )
    with pytest.raises(ValueError, match="dir_N is None"):
        dataclasses.replace(good, keep_in_dir_N=None)
    p = ab.BasiliskProblem(
        5, np.eye(3), [0, 0, 0], [0, 0, 0], [0, 0, 0.5], [0, 0, 0], 0.03, [2, 0, 0]
    )
    assert p.keep_out_dir_N == (1.0, 0.0, 0.0)
    assert p.I_B == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    hash(p)
