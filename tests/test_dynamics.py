"""Wheel dynamics and costs: SPEC section 5's invariants and the compiled hot path."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from attgym.core import dynamics as dyn
from attgym.evaluation import CostModel, evaluate_path, quadrature_nodes
from attgym.scenario import Scenario
from attgym.spacecraft import Spacecraft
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
        # K(T) is fixed by the end states (SPEC 5), for 3 wheels and for 4
        KT = np.array([e.KT for e in evs])
        np.testing.assert_allclose(KT, KT[0], rtol=1e-9)
        for eta in (0.0, 0.3, 0.5, 0.9, 1.0):
            for e in evs:
                expected = (1 - eta) * e.E_plus + eta * (e.KT - e.K0)
                assert e.c2(eta) == pytest.approx(expected, rel=1e-6, abs=1e-6 * e.E_plus)
        rank = [np.argsort([e.c2(eta) for e in evs]).tolist() for eta in (0.0, 0.5, 0.9)]
        assert rank[0] == rank[1] == rank[2]


def test_c2_equals_eq29_integrand() -> None:
    s = scenario_for(PATH10, SPACECRAFT["4w"], eta=0.4)
    ev = evaluate_path(s, PATH10)
    tq, wq = quadrature_nodes(ev.trajectory.knots, s.samples, ev.trajectory.T)
    _, _, _, w, wd = ev.trajectory.states(tq)
    craft = s.spacecraft
    s0, _, _, w0, _ = ev.trajectory.states(np.zeros(1))
    Om = dyn.wheel_speeds_exact(
        ev.trajectory.sigma(tq),
        w,
        s0[0],
        w0[0],
        np.array(s.Omega_start),
        craft.I_RW,
        craft.Gs_B_array,
        craft.Gs_pinv,
        craft.I_ws,
    )
    u = dyn.wheel_torques(w, wd, Om, craft.I_RW, craft.Gs_B_array, craft.Gs_pinv, craft.I_ws)
    W = u * Om
    eta = 0.4
    c2 = wq @ np.sum((1 + eta) / 2 * W + (1 - eta) / 2 * np.abs(W), axis=1)
    assert ev.costs["C2"] == pytest.approx(c2, rel=1e-12)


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


@pytest.mark.parametrize(("sc", "method", "fit", "law", "name"), CONFIGS)
def test_cost_model_equals_reference(sc: str, method: str, fit: str, law: str, name: str) -> None:
    wp = {"walk": PATH10, "crossing": crossing(True), "origin_flip": origin_flip()}[name]
    s = scenario_for(wp, SPACECRAFT[sc], wheel_method=method, fit=fit, time_law=law, eta=0.25)
    ev = evaluate_path(s, wp)
    cm = CostModel(s)
    got = cm.costs(np.ascontiguousarray(wp))
    for k in ("C0", "C1", "C2"):
        assert got[k] == pytest.approx(ev.costs[k], rel=1e-12, abs=1e-9)
    c0 = CostModel(s, c0_only=True).costs(np.ascontiguousarray(wp))["C0"]
    assert c0 == pytest.approx(ev.costs["C0"], rel=1e-12)
    # state output at the goal: rate and wheel speeds of the trajectory's end
    _, state = cm.parts(np.ascontiguousarray(wp), i_state=wp.shape[0] - 1)
    np.testing.assert_allclose(state[:3], ev.omega[-1], atol=1e-10)
    np.testing.assert_allclose(state[3:], ev.Omega[-1], rtol=1e-9, atol=1e-7)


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
