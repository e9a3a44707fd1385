"""Wheel dynamics and costs: docs/design.md §5's invariants and the compiled hot path."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse.csgraph
from scipy.integrate import simpson, solve_ivp
from scipy.optimize import brentq

from attgym.core import dynamics as dyn
from attgym.core.quadrature import (
    FINE_SUB,
    GL_MAX,
    GL_X,
    N_FINE_ROWS,
    _panel_integrals,
    panel_integrals,
    quadrature_nodes,
    quadrature_panels,
)
from attgym.model.costs import COST_NAMES, CostModel, evaluate_path
from attgym.model.mrp_grid import MRPGrid
from attgym.model.objective import Objective
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft
from attgym.model.trajectory import Trajectory
from tests.paths import crossing, origin_flip, walk

RNG = np.random.default_rng(11)
PATH10 = walk(RNG, 10)


def scenario_for(wp: np.ndarray, sc: Spacecraft, rest: bool = False, **kw) -> Scenario:
    rng = np.random.default_rng(3)
    return Scenario(
        spacecraft=sc,
        sigma_BN_start=tuple(wp[0]),
        sigma_BN_goal=tuple(wp[-1]),
        omega_BN_B_start=(0.0, 0.0, 0.0) if rest else (0.0, 0.0, 0.03),
        omega_BN_B_goal=(0.0, 0.0, 0.0) if rest else (0.01, 0.0, -0.01),
        Omega_start=tuple(np.zeros(sc.M) if rest else rng.uniform(-400, 400, sc.M)),
        **kw,
    )


SPACECRAFT = {"3w": Spacecraft.three_wheel(), "4w": Spacecraft.four_wheel()}


@pytest.mark.parametrize("sc", sorted(SPACECRAFT))
def test_momentum_conserved(sc: str) -> None:
    s = scenario_for(PATH10, SPACECRAFT[sc])
    ev = evaluate_path(s, PATH10, samples=400)
    craft = s.spacecraft
    H = dyn.total_momentum_N(
        ev.trajectory.sigma(ev.t), ev.omega, ev.Omega, craft.I_RW, craft.Gs_B_array, craft.I_ws
    )
    assert np.abs(H - H[0]).max() <= 1e-9 * np.linalg.norm(H[0])
    evr = evaluate_path(s, PATH10, samples=400, wheel_method="rk4")
    Hr = dyn.total_momentum_N(
        evr.trajectory.sigma(evr.t), evr.omega, evr.Omega, craft.I_RW, craft.Gs_B_array, craft.I_ws
    )
    assert np.abs(Hr - Hr[0]).max() <= 1e-5 * np.linalg.norm(Hr[0])  # RK4: approximate


@pytest.mark.parametrize("sc", sorted(SPACECRAFT))
def test_exact_wheel_speeds_match_independent_ode_solution(sc: str) -> None:
    """Integrate eq. 22 with scipy's DOP853 at tight tolerance: it must meet "exact"."""
    s = scenario_for(PATH10, SPACECRAFT[sc])
    craft = s.spacecraft
    ev = evaluate_path(s, PATH10, samples=50)
    tr = ev.trajectory

    def f(t: float, Om: np.ndarray) -> np.ndarray:
        _, _, _, w, wd = tr.states(np.array([t]))
        return dyn.wheel_speed_rate(
            w[0], wd[0], Om, craft.I_RW, craft.Gs_B_array, craft.Gs_pinv, craft.I_ws
        )

    sol = solve_ivp(
        f, (0.0, tr.T), np.array(s.Omega_start), method="DOP853", rtol=1e-11, atol=1e-9, t_eval=ev.t
    )
    np.testing.assert_allclose(sol.y.T, ev.Omega, atol=1e-6)


@pytest.mark.parametrize("sc", sorted(SPACECRAFT))
@pytest.mark.parametrize("name", ["walk", "crossing", "origin_flip"])
def test_work_energy_identity(sc: str, name: str) -> None:
    wp = {"walk": PATH10, "crossing": crossing(True), "origin_flip": origin_flip()}[name]
    s = scenario_for(wp, SPACECRAFT[sc])
    ev = evaluate_path(s, wp)  # default sampling (100)
    assert abs(ev.W_net - (ev.KT - ev.K0)) <= 1e-6 * ev.E_plus
    # the paper's RK4 + trapezoid at 100 samples is far less accurate; keep it honest
    evr = evaluate_path(s, wp, wheel_method="rk4")
    assert abs(evr.W_net - (evr.KT - evr.K0)) <= 5e-2 * evr.E_plus


@pytest.mark.parametrize("method", ["exact", "rk4"])
def test_three_wheels_rest_to_rest_end_at_rest(method: str) -> None:
    s = scenario_for(PATH10, SPACECRAFT["3w"], rest=True)
    ev = evaluate_path(s, PATH10, wheel_method=method)
    peak = np.abs(ev.Omega).max()
    assert peak > 1.0  # the wheels did spin
    if method == "exact":
        assert np.abs(ev.Omega[-1]).max() <= 1e-8
    else:  # the paper's integrator: 1e-4 of the peak speed at best on this fast slew
        assert np.abs(ev.Omega[-1]).max() <= 1e-4 * peak


def test_c2_identity_and_eta_ranking() -> None:
    rng = np.random.default_rng(5)
    for sc in SPACECRAFT.values():
        paths = []
        while len(paths) < 4:
            p = walk(rng, 7)
            p[0] = PATH10[0]
            p[-1] = PATH10[-1]
            if np.all(np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9):
                paths.append(p)
        evs = [evaluate_path(scenario_for(PATH10, sc), p) for p in paths]
        # K(T) is fixed by the end states (docs/design.md §5), for 3 wheels and for 4
        KT = np.array([e.KT for e in evs])
        np.testing.assert_allclose(KT, KT[0], rtol=1e-9)
        for eta in (0.0, 0.3, 0.5, 0.9, 1.0):
            for e in evs:
                expected = (1 - eta) * e.E_plus + eta * (e.KT - e.K0)
                assert e.c2(eta) == pytest.approx(expected, rel=1e-6, abs=1e-6 * e.E_plus)
        rank = [np.argsort([e.c2(eta) for e in evs]).tolist() for eta in (0.0, 0.5, 0.9)]
        assert rank[0] == rank[1] == rank[2]


def _dense_parts(s: Scenario, wp: np.ndarray, n_piece: int = 2001) -> np.ndarray:
    """``[C0, C1, E_plus, W_net]`` independent of the quadrature under test: Simpson's
    rule on ``n_piece`` points between consecutive knots and sign changes of the motor
    powers (located by ``brentq`` on the powers themselves), so that every piece is smooth.
    """
    craft = s.spacecraft
    traj = Trajectory.for_scenario(s, wp)
    s0, _, _, w0, _ = traj.states(np.zeros(1))
    args = (craft.I_RW, craft.Gs_B_array, craft.Gs_pinv, craft.I_ws)

    def series(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sg, _, _, w, wd = traj.states(t)
        Om = dyn.wheel_speeds_exact(sg, w, s0[0], w0[0], np.array(s.Omega_start), *args)
        u = dyn.wheel_torques(w, wd, Om, *args)
        L0 = dyn.euler_torque(craft.I_B_array, w, wd)
        return np.linalg.norm(L0, axis=1), np.linalg.norm(u @ craft.Gs_B_array.T, axis=1), u * Om

    ts = np.linspace(0.0, traj.T, 4000)
    W = series(ts)[2]
    cuts = set((np.unique(traj.knots) * traj.T).tolist())
    for i in range(W.shape[1]):
        for j in np.nonzero((W[:-1, i] > 0) != (W[1:, i] > 0))[0]:
            cuts.add(brentq(lambda t, i=i: series(np.array([t]))[2][0, i], ts[j], ts[j + 1]))
    out = np.zeros(4)
    for a, b in itertools.pairwise(sorted(cuts)):
        t = np.linspace(a, b, n_piece)
        f0, f1, Wt = series(t)
        out += [simpson(y, x=t) for y in (f0, f1, np.maximum(Wt, 0.0).sum(1), Wt.sum(1))]
    return out


def _grid_paths(n_paths: int, seed: int) -> list[np.ndarray]:
    """Random self-avoiding walks on the N = 7 grid graph (3..12 waypoints, some across
    ``|sigma| = 1``): the kind of path the planners and the environment evaluate."""
    grid = MRPGrid(7)
    rng = np.random.default_rng(seed)
    paths: list[np.ndarray] = []
    while len(paths) < n_paths:
        n = int(rng.integers(3, 13))
        path = [int(rng.integers(len(grid)))]
        while len(path) < n:
            nxt = [j for j in grid.neighbors(path[-1]).tolist() if j not in path]
            if not nxt:
                break
            path.append(int(rng.choice(nxt)))
        if len(path) == n:
            paths.append(grid.sigma[path])
    return paths


def _random_scenario(wp: np.ndarray, k: int, rng: np.random.Generator) -> Scenario:
    craft = SPACECRAFT["3w"] if k % 2 else SPACECRAFT["4w"]
    rest = k % 3 == 0
    return Scenario(
        spacecraft=craft,
        sigma_BN_start=tuple(wp[0]),
        sigma_BN_goal=tuple(wp[-1]),
        omega_BN_B_start=(0.0, 0.0, 0.0) if rest else tuple(rng.uniform(-0.02, 0.02, 3)),
        omega_BN_B_goal=(0.0, 0.0, 0.0) if rest else tuple(rng.uniform(-0.02, 0.02, 3)),
        Omega_start=tuple(np.zeros(craft.M) if rest else rng.uniform(-300, 300, craft.M)),
        eta=float(rng.uniform(0.0, 1.0)),
    )


def test_costs_match_dense_reference_on_random_grid_paths() -> None:
    """At the default settings C0, C1 and C2 are within 1e-4 of a dense
    independent integral (the old knot-span rule missed C2 by up to 0.7% here, and C0,
    C1 by up to 0.15%: max(W, 0) has kinks and |L| near-kinks). Compiled kernel too."""
    rng = np.random.default_rng(2)
    worst = np.zeros(3)
    for k, wp in enumerate(_grid_paths(16, seed=7)):
        s = _random_scenario(wp, k, rng)
        ref = _dense_parts(s, wp)
        ref_c2 = dyn.c2_from_parts(ref[2], ref[3], s.eta)
        ev = evaluate_path(s, wp)
        got = np.array([ev.costs["C0"], ev.costs["C1"], ev.costs["C2"]])
        err = np.abs(got - [ref[0], ref[1], ref_c2]) / np.array([ref[0], ref[1], ref[2]])
        worst = np.maximum(worst, err)
        assert abs(ev.E_plus - ref[2]) <= 1e-4 * ref[2]
        kc = CostModel(s).costs(np.ascontiguousarray(wp))
        for c in COST_NAMES:
            assert kc[c] == pytest.approx(ev.costs[c], rel=1e-12, abs=1e-12 * ref[2])
    assert np.all(worst <= 1e-4), worst


def test_c2_of_a_kinked_power_converges_with_samples() -> None:
    """A reported case: C2 was 21474.748 at samples 100, 1000 and 10000 (one knot span,
    capped at 48 nodes) against 21490.218 from a dense integral."""
    s = Scenario(sigma_BN_goal=(0, 0, 0.41421356), N=5)
    wp = np.array([[0, 0, 0], [0.1, 0.05, 0.2], [0, 0, 0.41421356]])
    ref = _dense_parts(s, wp)
    assert ref[2] == pytest.approx(21490.218, rel=1e-7)
    evs = {n: evaluate_path(s, wp, samples=n) for n in (100, 1000, 10000)}
    for n, ev in evs.items():
        assert ev.costs["C2"] == pytest.approx(ref[2], rel=1e-6), n
        # samples changes the rule on a one-span path: it is the number of nodes (a
        # structural check; the costs may agree to the last bit once converged)
        assert ev.t.size == n, (n, ev.t.size)


@pytest.mark.parametrize(
    ("n_wp", "samples"), [(3, 10), (3, 100), (3, 1000), (10, 100), (10, 10), (13, 777)]
)
def test_samples_is_the_number_of_quadrature_nodes(n_wp: int, samples: int) -> None:
    wp = PATH10 if n_wp <= 10 else walk(np.random.default_rng(4), n_wp)
    wp = wp[:n_wp]
    traj = Trajectory.for_scenario(scenario_for(wp, SPACECRAFT["3w"]), wp)
    ua, ub, order = quadrature_panels(traj.knots, samples)
    t, w = quadrature_nodes(traj.knots, samples, traj.T)
    assert t.size == w.size == order.sum() == max(samples, 3 * order.size)
    assert order.min() >= 3 and order.max() <= 48 and order.max() - order.min() <= 1
    # panels tile [0, 1] and never straddle a knot
    np.testing.assert_allclose(ua[1:], ub[:-1], rtol=0, atol=1e-15)
    assert ua[0] == 0.0 and ub[-1] == pytest.approx(1.0, abs=1e-15)
    knots = np.unique(traj.knots)
    assert np.all(np.isin(knots, np.concatenate([ua, ub[-1:]])))
    assert w.sum() == pytest.approx(traj.T, rel=1e-13)
    assert np.all(np.diff(t) > 0)


def test_panel_rule_integrates_kinks_exactly() -> None:
    """max(p, 0) of a polynomial power is integrated exactly, W_net is the Gauss sum and
    the norms of polynomial torques converge to their integrals."""
    g = 9
    xi = 2.0 * GL_X[g, :g] - 1.0
    c = np.array([0.1, -0.3, 0.5, 0.2, -0.4, 0.05, 0.0, 0.1, -0.02])  # degree 8: g nodes
    W = np.polynomial.legendre.legval(xi, c)[:, None]
    L0 = np.stack([xi, xi**2 - 0.3, np.full(g, 0.01)], axis=1)
    _, _, E_plus, W_net = panel_integrals(L0, L0, W, 2.0)
    xx = np.linspace(-1.0, 1.0, 400001)
    pv = np.polynomial.legendre.legval(xx, c)
    assert E_plus == pytest.approx(simpson(np.maximum(pv, 0.0), x=xx), rel=1e-9)
    assert W_net == pytest.approx(2.0 * c[0], rel=1e-13)
    c0 = panel_integrals(L0, L0, W, 2.0)[0]
    exact = simpson(np.sqrt(xx**2 + (xx**2 - 0.3) ** 2 + 1e-4), x=xx)
    assert c0 == pytest.approx(exact, rel=1e-4)


@pytest.mark.parametrize("only", [0, 1, 2])
def test_compiled_panel_rule_equals_reference(only: int) -> None:
    """:func:`_panel_integrals` (node-major sums over the fine points) is the reference
    :func:`panel_integrals` to 1e-12, at every panel order, for each ``only``."""
    rng = np.random.default_rng(11)
    M = 4
    n_comp = 3 if only == 1 else 6 + M
    for g in range(1, GL_MAX + 1):
        xi = 2.0 * GL_X[g, :g] - 1.0
        F = np.empty((n_comp, GL_MAX))
        F[:, :g] = rng.standard_normal((n_comp, g)) + np.cos(3.0 * xi)
        L0, Lr = F[0:3, :g].T, F[3:6, :g].T if n_comp > 3 else F[0:3, :g].T
        W = F[6:, :g].T if n_comp > 3 else np.zeros((g, 0))
        ref = np.array(panel_integrals(L0, Lr, W, 0.7))
        acc = np.zeros(4)
        V = np.empty((2 * GL_MAX + 1, M))
        E = np.empty((N_FINE_ROWS, FINE_SUB * GL_MAX // 2))
        _panel_integrals(F, g, n_comp, 0.7, V, np.empty(GL_MAX), E, acc, only)
        keep = {0: [0, 1, 2, 3], 1: [0], 2: [1]}[only]
        np.testing.assert_allclose(acc[keep], ref[keep], rtol=1e-12, atol=1e-14)
        assert np.all(acc[[i for i in range(4) if i not in keep]] == 0.0)


def test_c1_without_momentum_is_inertial_torque() -> None:
    """Zero total momentum: the wheels hold -I_RW omega, the gyroscopic term of eq. 27
    vanishes and C1 = int |I_RW omega'| dt (independent of the wheel model)."""
    s = scenario_for(PATH10, SPACECRAFT["4w"], rest=True)
    ev = evaluate_path(s, PATH10, samples=3000)
    t = ev.t
    expected = np.trapezoid(np.linalg.norm(ev.omega_dot @ s.spacecraft.I_RW.T, axis=1), t)
    assert ev.costs["C1"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("cost", ["C0", "C1", "C2"])
def test_costs_converge_with_sampling(cost: str) -> None:
    s = scenario_for(PATH10, SPACECRAFT["4w"])
    ref = evaluate_path(s, PATH10, samples=3000).costs[cost]
    errs = [abs(evaluate_path(s, PATH10, samples=n).costs[cost] - ref) for n in (30, 120, 480)]
    assert errs[2] < errs[0]
    assert errs[2] <= 1e-6 * abs(ref)


def _rk4_errors(wp: np.ndarray) -> np.ndarray:
    s = scenario_for(wp, SPACECRAFT["4w"])
    exact = evaluate_path(s, wp, samples=50).Omega[-1]
    return np.array(
        [
            np.abs(evaluate_path(s, wp, samples=n, wheel_method="rk4").Omega[-1] - exact).max()
            for n in (26, 51, 101, 201, 401)
        ]
    )


def test_rk4_converges_to_exact_at_fourth_order() -> None:
    """On one knot span (3 waypoints: a single quartic) the RHS of eq. 22 is smooth and
    RK4 shows its 4th order. Across knots omega' is only C^1 (degree 4), so on longer
    paths the order drops (about 2-3), but RK4 still converges to "exact"."""
    orders = np.log2(_rk4_errors(PATH10[:3])[:-1] / _rk4_errors(PATH10[:3])[1:])
    assert np.all(orders[1:] > 3.7), orders
    errs = _rk4_errors(PATH10)
    assert np.all(np.diff(errs) < 0), errs
    assert errs[-1] < 1e-2 * errs[0]


CONFIGS = [
    (sc, method, fit, law, name)
    for sc in ("3w", "4w")
    for method in ("exact", "rk4")
    for fit in ("interp", "lsq")
    for law in ("chord", "rate")
    for name in ("walk", "crossing", "origin_flip")
]
#: Other samples (``name@samples``): 3 nodes per panel, panels split at 48 nodes (one
#: span of 3 waypoints), uneven node counts.
SAMPLING_CONFIGS = [
    (sc, "exact", "interp", "chord", name)
    for sc in ("3w", "4w")
    for name in ("walk@10", "walk@777", "short@10", "short@1000", "short@5000", "crossing@250")
]


@pytest.mark.parametrize(("sc", "method", "fit", "law", "name"), CONFIGS + SAMPLING_CONFIGS)
def test_cost_model_equals_reference(sc: str, method: str, fit: str, law: str, name: str) -> None:
    name, _, n = name.partition("@")
    paths = {"walk": PATH10, "short": PATH10[:3], "crossing": crossing(True)}
    wp = paths[name] if name in paths else origin_flip()
    kw = {"samples": int(n)} if n else {}
    s = scenario_for(wp, SPACECRAFT[sc], wheel_method=method, fit=fit, time_law=law, eta=0.25, **kw)
    ev = evaluate_path(s, wp)
    cm = CostModel(s)
    got = cm.costs(np.ascontiguousarray(wp))
    for k in ("C0", "C1", "C2"):
        assert got[k] == pytest.approx(ev.costs[k], rel=1e-12, abs=1e-9)
    c0 = CostModel(s, alone="C0").costs(np.ascontiguousarray(wp))["C0"]
    assert c0 == pytest.approx(ev.costs["C0"], rel=1e-12)
    # state output at the goal: rate and wheel speeds of the trajectory's end
    _, state = cm.parts(np.ascontiguousarray(wp), i_state=wp.shape[0] - 1)
    np.testing.assert_allclose(state[:3], ev.omega[-1], atol=1e-10)
    np.testing.assert_allclose(state[3:], ev.Omega[-1], rtol=1e-9, atol=1e-7)


@pytest.mark.parametrize("samples", [20, 100, 777])
def test_single_cost_models_give_the_full_models_bits(samples: int) -> None:
    """``alone="C0"`` / ``"C1"`` integrate one part alone: bit for bit that part of the
    full integration (searches and rollouts rank by it), the others zero; the state of
    the C1 model is the full one's. Paths, extensions and completions alike. The model
    of an objective (:meth:`CostModel.for_objective`) is its cost's."""
    rng = np.random.default_rng(5)
    grid = MRPGrid(7)
    for k, wp in enumerate(_grid_paths(12, seed=11)):
        s = _random_scenario(wp, k, rng).replace(samples=samples)
        wp = np.ascontiguousarray(wp)
        full, c0m, c1m = CostModel(s), CostModel(s, alone="C0"), CostModel(s, alone="C1")
        i_state = int(rng.integers(wp.shape[0]))
        p, st = full.parts(wp, i_state)
        p0, _ = c0m.parts(wp, i_state)
        p1, st1 = c1m.parts(wp, i_state)
        assert p0[0] == p[0] and p1[1] == p[1], k
        assert not p0[1:].any() and p1[0] == p1[2] == p1[3] == 0.0
        np.testing.assert_array_equal(st1, st)
        prefix = np.ascontiguousarray(wp[:-1])
        goal = int(rng.integers(len(grid)))
        _, pred = scipy.sparse.csgraph.dijkstra(
            grid.adjacency(), directed=False, indices=goal, return_predecessors=True
        )
        pred[goal] = goal
        cands = np.array([j for j in grid.neighbors(0).tolist() if j != goal][:4], dtype=np.int64)
        nxt = np.ascontiguousarray(pred, dtype=np.int64)
        args = (prefix, cands, np.ascontiguousarray(grid.sigma), nxt, goal)
        c = full.completions(*args)
        np.testing.assert_array_equal(c1m.completions(*args)[:, 1], c[:, 1])
        np.testing.assert_array_equal(c0m.completions(*args)[:, 0], c[:, 0])
    for cost, only in (("C0", 1), ("C1", 2), ("C2", 0), ("metric", 0)):
        m = CostModel.for_objective(Scenario(), Objective(cost, eta=0.5))
        assert m.par.only == only and m.eta == 0.5
        assert m.alone == (cost if only else None)
    assert CostModel.for_objective(Scenario(), Objective("C0"), alone=False).par.only == 0


def test_extensions_equal_single_paths() -> None:
    s = scenario_for(PATH10, SPACECRAFT["4w"])
    cm = CostModel(s)
    prefix = np.ascontiguousarray(PATH10[:4])
    cands = np.ascontiguousarray(PATH10[4:8] + 0.01)
    goal = PATH10[-1].copy()
    is_goal = np.array([False, False, False, False])
    out = cm.extensions(prefix, cands, goal, is_goal)
    for k in range(cands.shape[0]):
        p, _ = cm.parts(np.ascontiguousarray(np.vstack([prefix, cands[k], goal])))
        np.testing.assert_allclose(out[k], p, rtol=1e-14)
    is_goal[0] = True
    cands[0] = goal
    out = cm.extensions(prefix, cands, goal, is_goal)
    p, _ = cm.parts(np.ascontiguousarray(np.vstack([prefix, goal])))
    np.testing.assert_allclose(out[0], p, rtol=1e-14)


def test_evaluate_path_checks_endpoints() -> None:
    s = scenario_for(PATH10, SPACECRAFT["3w"])
    with pytest.raises(ValueError, match="start attitude"):
        evaluate_path(s, PATH10[1:])
    with pytest.raises(ValueError, match="goal attitude"):
        evaluate_path(s, PATH10[:-1])
    with pytest.raises(ValueError, match="at least two"):
        evaluate_path(s, PATH10[:1])
    with pytest.raises(ValueError, match="samples"):
        evaluate_path(s, PATH10, samples=3)
    with pytest.raises(ValueError, match="wheel_method"):
        evaluate_path(s, PATH10, wheel_method="euler")
