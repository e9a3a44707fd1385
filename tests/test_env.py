"""The environment attgym/ConstrainedSlew-v0 (docs/design.md §7)."""

from __future__ import annotations

import itertools
import warnings

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse.csgraph
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import attgym.envs
from attgym.core.mrp import mrp_distance, mrp_to_dcm
from attgym.envs import ENV_ID, ConstrainedSlewEnv, InvalidActionError
from attgym.envs.constrained_slew import CONE_FIELDS, SlotSpace, observation_layout
from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.costs import CostModel, evaluate_path
from attgym.model.mrp_grid import MRPGrid
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft
from attgym.model.trajectory import Trajectory
from attgym.scenarios import get_suite, sample

attgym.envs.register_envs()


def small_suite_kwargs() -> dict[str, object]:
    return {"suite": "train", "suite_size": 4}


@pytest.fixture(scope="module")
def paper_like() -> Scenario:
    """A paper-like instance: star tracker along b_x, two bright objects, a keep-in."""
    return Scenario(
        spacecraft=Spacecraft.four_wheel(),
        constraints=(
            KeepOut((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 20.0),
            KeepOut((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 20.0),
            KeepIn([(0.0, 0.0, 1.0), (0.0, 0.0, -1.0)], (1.0, 0.0, 0.0), 120.0),
        ),
        sigma_BN_start=(0.1, 0.0, 0.0),
        omega_BN_B_start=(0.0, 0.0, 0.01),
        sigma_BN_goal=(0.2, 0.5, -0.3),
        Omega_start=(100.0, -200.0, 0.0, 400.0),
        N=6,
        name="paper-like",
    )


def shortest_path(grid: MRPGrid, i0: int, i1: int) -> list[int]:
    """Metric shortest path by scipy's Dijkstra (independent of the planner)."""
    _, pred = scipy.sparse.csgraph.dijkstra(grid.adjacency(), indices=i0, return_predecessors=True)
    path = [i1]
    while path[-1] != i0:
        path.append(int(pred[path[-1]]))
    return path[::-1]


def action_to(grid: MRPGrid, a: int, b: int) -> int:
    slots = np.flatnonzero(grid.slot_targets(a) == b)
    assert slots.size == 1
    return int(slots[0])


def random_episode(env: gym.Env, seed: int, rng_seed: int, n: int = 50) -> list[tuple]:
    rng = np.random.default_rng(rng_seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for _ in range(n):
        a = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


# -- registration and API checkers ----------------------------------------------------------


def test_register_envs_is_idempotent_and_uses_own_truncation():
    attgym.envs.register_envs()
    attgym.envs.register_envs()
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "attgym.envs.constrained_slew:ConstrainedSlewEnv"
    assert spec.max_episode_steps is None
    env = gym.make(ENV_ID, **small_suite_kwargs())
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))
    assert isinstance(env.unwrapped, ConstrainedSlewEnv)


def _wrappers(env: gym.Env) -> list[gym.Env]:
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


@pytest.mark.parametrize("render_mode", [None, "rgb_array", "ansi"])
@pytest.mark.parametrize("kwargs", [{}, {"invalid_action": "noop"}, {"cost": "metric"}])
def test_gymnasium_check_env_no_warnings(render_mode, kwargs):
    # The checker samples an action *before* a seeded reset and steps it after: a
    # SampledAction resolves to a valid action at the node where it is stepped.
    env = gym.make(ENV_ID, render_mode=render_mode, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)


def test_sampled_action_survives_a_reset_but_chosen_ints_raise():
    from attgym.envs.constrained_slew import SampledAction

    env = ConstrainedSlewEnv(**small_suite_kwargs())
    env.reset(seed=0)
    moved = 0
    for seed in range(20):
        a = env.action_space.sample()
        assert isinstance(a, SampledAction)
        env.reset(seed=seed)
        mask = env.action_masks()
        _, _, _, _, info = env.step(a)  # never raises
        moved += int(not mask[int(a)])
        assert len(env.node_path) == 2 and info["node"] == env.node_path[-1]  # it moved
        masked = np.flatnonzero(~env.action_masks())
        if masked.size:
            with pytest.raises(InvalidActionError):
                env.step(int(masked[0]))
    assert moved > 0  # some draws were stepped at another node and were remapped


@pytest.mark.parametrize("kwargs", [{}, {"invalid_action": "noop"}, {"cost": "metric"}])
def test_sb3_check_env_no_warnings(kwargs):
    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped)


def test_gymnasium_make_equals_direct_construction():
    kw = {"suite": "train", "suite_size": 4, "cost": "C1"}
    a = random_episode(gym.make(ENV_ID, **kw), seed=5, rng_seed=1)
    b = random_episode(ConstrainedSlewEnv(**kw), seed=5, rng_seed=1)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]


# -- determinism ----------------------------------------------------------------------------


def _same_episode(a: list[tuple], b: list[tuple]) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if not np.array_equal(x[0], y[0]) or x[1:4] != y[1:4]:
            return False
        if x[4].keys() != y[4].keys():
            return False
        for k in x[4]:
            u, v = x[4][k], y[4][k]
            same = np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v
            if not same:
                return False
    return True


def test_same_seed_same_episode():
    kw = small_suite_kwargs()
    e1, e2 = ConstrainedSlewEnv(**kw), ConstrainedSlewEnv(**kw)
    a = random_episode(e1, seed=11, rng_seed=3)
    e2.reset(seed=999)  # a different history must not matter
    b = random_episode(e2, seed=11, rng_seed=3)
    assert _same_episode(a, b)
    hashes = {random_episode(e1, seed=s, rng_seed=0, n=0)[0][4]["scenario_hash"] for s in range(12)}
    assert len(hashes) > 1, "different seeds should draw different instances"


def test_action_space_sample_is_valid_and_seeded():
    env = ConstrainedSlewEnv(**small_suite_kwargs())
    env.reset(seed=0)
    env.action_space.seed(4)
    seq = []
    for _ in range(30):
        a = env.action_space.sample()
        assert env.action_masks()[a]
        seq.append(int(a))
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    env.reset(seed=0)
    env.action_space.seed(4)
    seq2 = []
    for _ in range(30):
        a = env.action_space.sample()
        seq2.append(int(a))
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    assert seq == seq2
    assert isinstance(
        env.action_space, gym.spaces.Discrete
    ) and env.action_space == gym.spaces.Discrete(52)
    detached = SlotSpace(seed=0)
    assert {int(detached.sample()) for _ in range(400)} == set(range(52))


# -- actions are the planner's links ---------------------------------------------------------


@pytest.mark.parametrize("seed", [3, 8, 21])
def test_action_set_equals_link_set(seed):
    sc = sample(seed, N=(5, 6), n_cones=(2, 4))
    env = ConstrainedSlewEnv(scenario=sc, max_steps=400)
    grid, i0, i1 = MRPGrid(sc.N, sc.constraints).with_endpoints(sc.sigma_start, sc.sigma_goal)
    assert env.start_goal_nodes == (i0, i1)
    # Every node's action table against the grid's link set (boundary nodes included).
    inst = env._inst
    for i in range(len(grid)):
        st = grid.slot_targets(i)
        np.testing.assert_array_equal(inst.targets[i], st)
        assert sorted(st[st >= 0].tolist()) == sorted(grid.neighbors(i).tolist())
    # And through the API: random walks, each step's mask and move checked.
    rng = np.random.default_rng(seed)
    boundary_seen = antipodal_taken = 0
    obs, info = env.reset(seed=0)
    for _ in range(600):
        node = info["node"]
        st = grid.slot_targets(node)
        np.testing.assert_array_equal(info["action_mask"], st >= 0)
        np.testing.assert_array_equal(env.action_masks(), st >= 0)
        np.testing.assert_array_equal(obs[42:94], (st >= 0).astype(np.float32))
        boundary_seen += bool(grid.boundary[node])
        # Prefer antipodal links when there are any, to exercise them.
        valid = np.flatnonzero(st >= 0)
        anti = valid[valid >= 26]
        a = int(rng.choice(anti if anti.size and rng.random() < 0.5 else valid))
        antipodal_taken += a >= 26
        obs, _, term, trunc, info = env.step(a)
        assert info["node"] == st[a]
        assert info["node"] in grid.neighbors(node)
        if term or trunc:
            obs, info = env.reset()
    assert boundary_seen > 0 and antipodal_taken > 0


# -- rewards ------------------------------------------------------------------------------------


@pytest.mark.parametrize("cost", ["C1", "C2", "C0", "metric"])
def test_metric_shortest_path_return_matches_evaluate_path(cost, paper_like):
    scenarios = [paper_like, get_suite("train", 3)[1]]
    for sc in scenarios:
        env = ConstrainedSlewEnv(scenario=sc, cost=cost)
        grid, i0, i1 = MRPGrid(sc.N, sc.constraints).with_endpoints(sc.sigma_start, sc.sigma_goal)
        path = shortest_path(grid, i0, i1)
        _, info = env.reset(seed=0)
        ret, term, trunc = 0.0, False, False
        for a, b in itertools.pairwise(path):
            assert not (term or trunc)
            _, r, term, trunc, info = env.step(action_to(grid, a, b))
            ret += r
        assert term and not trunc and info["is_success"] and info["node"] == i1
        np.testing.assert_array_equal(info["node_path"], path)
        if cost == "metric":
            c_path = float(np.sum(mrp_distance(grid.sigma[path[:-1]], grid.sigma[path[1:]])))
            c_direct = float(mrp_distance(grid.sigma[i0], grid.sigma[i1]))
        else:
            c_path = evaluate_path(sc, grid.sigma[path]).costs[cost]
            c_direct = evaluate_path(sc, grid.sigma[[i0, i1]]).costs[cost]
        expected = -(c_path - c_direct) / info["scale"]
        assert ret == pytest.approx(expected, abs=1e-9)
        assert info["episode_return_check"] == pytest.approx(expected, abs=1e-9)
        assert info["path_cost"] == pytest.approx(c_path, rel=1e-9)
        assert info["cost_direct"] == pytest.approx(c_direct, rel=1e-9)
        assert info["scale"] >= abs(info["cost_direct"]) - 1e-12
        ev = evaluate_path(sc, grid.sigma[path])
        for k in ("C0", "C1", "C2"):
            assert info["path_costs"][k] == pytest.approx(ev.costs[k], rel=1e-9)


def test_reward_is_telescoped_priority(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like, cost="C1")
    cm = CostModel(paper_like)
    out = random_episode(env, seed=0, rng_seed=2, n=8)
    sigma = env._inst.sigma
    goal = env._inst.sigma_goal
    prev = out[0][4]["cost"]
    for t in range(1, len(out)):
        p = out[t][4]["cost"]
        assert out[t][1] == pytest.approx(-(p - prev) / out[t][4]["scale"], abs=1e-12)
        prev = p
    nodes = env.node_path
    wp = np.vstack([sigma[nodes], goal]) if nodes[-1] != env.start_goal_nodes[1] else sigma[nodes]
    assert out[-1][4]["cost"] == pytest.approx(cm.costs(np.ascontiguousarray(wp))["C1"], rel=1e-12)


def test_c2_with_eta_one_is_refused(paper_like):
    with pytest.raises(ValueError, match=r"eta=1.*fixed by the end states"):
        ConstrainedSlewEnv(scenario=paper_like.replace(eta=1.0), cost="C2")
    with pytest.raises(ValueError, match="eta=1"):
        ConstrainedSlewEnv(scenario=paper_like, cost="C2", eta=1.0)
    with pytest.raises(ValueError, match="eta=1"):
        ConstrainedSlewEnv(cost="C2", eta=1, **small_suite_kwargs())
    env = ConstrainedSlewEnv(scenario=paper_like, cost="C2", eta=0.5)  # eta < 1 is fine
    env.reset(seed=0)
    # C1 ignores eta, so eta = 1 is allowed there.
    ConstrainedSlewEnv(scenario=paper_like.replace(eta=1.0), cost="C1").reset(seed=0)
    env = ConstrainedSlewEnv(scenario=paper_like, cost="C2")
    with pytest.raises(ValueError, match="eta=1"):
        env.reset(options={"scenario": paper_like.replace(eta=1.0)})


# -- invalid actions ----------------------------------------------------------------------------


def test_masked_action_raises_by_default(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like)
    _, info = env.reset(seed=0)
    bad = int(np.flatnonzero(~info["action_mask"])[0])
    with pytest.raises(InvalidActionError, match=rf"action {bad} .*masked.*invalid_action='noop'"):
        env.step(bad)
    for a in (52, -1):
        with pytest.raises(ValueError, match="not in the action space"):
            env.step(a)
    good = int(np.flatnonzero(info["action_mask"])[0])
    env.step(good)  # the env is still usable


def test_masked_action_noop_is_penalised(paper_like):
    env = ConstrainedSlewEnv(
        scenario=paper_like, invalid_action="noop", invalid_action_penalty=0.25, max_steps=3
    )
    obs0, info0 = env.reset(seed=0)
    bad = int(np.flatnonzero(~info0["action_mask"])[0])
    obs, r, term, trunc, info = env.step(bad)
    assert r == -0.25 and not term and not trunc
    assert info["invalid_action"] and info["node"] == info0["node"] and info["steps"] == 1
    assert info["cost"] == info0["cost"]
    from attgym.envs.constrained_slew import observation_layout

    steps = observation_layout()["progress"].start  # only the step counter moves
    keep = np.ones(obs.size, dtype=bool)
    keep[steps] = False
    np.testing.assert_array_equal(obs[keep], obs0[keep])
    assert obs[steps] > obs0[steps]
    env.step(bad)
    _, _, term, trunc, info = env.step(bad)
    assert trunc and not term and info["steps"] == 3  # no-op steps count
    env.reset(seed=0)  # stepping on after the end needs a reset (test_input_limits.py)
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(99)


# -- episode end ----------------------------------------------------------------------------


def test_truncation_at_step_limit(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like, max_steps=5)
    _, info = env.reset(seed=0)
    i_goal = env.start_goal_nodes[1]
    grid_targets = env._inst.targets
    for t in range(5):
        mask = info["action_mask"]
        choices = [a for a in np.flatnonzero(mask) if grid_targets[info["node"], a] != i_goal]
        _, _, term, trunc, info = env.step(int(choices[0]))
        assert not term
        assert trunc == (t == 4)
    assert info["steps"] == 5 and len(info["node_path"]) == 6 and not info["is_success"]
    assert "path_cost" not in info
    # Default limit 4 (N - 1).
    _, info = ConstrainedSlewEnv(scenario=paper_like).reset(seed=0)
    assert info["max_steps"] == 4 * (paper_like.N - 1)


def test_mask_visited_and_dead_ends():
    sc = Scenario(N=3, sigma_BN_goal=(0.6, 0.3, -0.2))
    env = ConstrainedSlewEnv(scenario=sc, mask_visited=True, max_steps=200)
    grid, _, _ = MRPGrid(sc.N, ()).with_endpoints(sc.sigma_start, sc.sigma_goal)
    rng = np.random.default_rng(0)
    dead_ends = 0
    for _ in range(200):
        _, info = env.reset(seed=0)
        visited = {info["node"]}
        while True:
            st = grid.slot_targets(info["node"])
            links = st >= 0
            unvisited = links & ~np.isin(st, list(visited))
            if info["dead_end"]:
                dead_ends += 1
                assert not unvisited.any()
                np.testing.assert_array_equal(info["action_mask"], links)  # backtracking allowed
            else:
                np.testing.assert_array_equal(info["action_mask"], unvisited)
            a = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, _, term, trunc, info = env.step(a)
            visited.add(info["node"])
            if term or trunc:
                break
        if dead_ends >= 2:
            break
    assert dead_ends >= 2
    # Without mask_visited there are no dead ends and revisits are allowed.
    env = ConstrainedSlewEnv(scenario=sc, max_steps=50)
    out = random_episode(env, seed=0, rng_seed=1, n=50)
    assert not any(step[4]["dead_end"] for step in out)


def test_unreachable_goal_is_an_error():
    # A keep-in that holds when b_z is within 30 deg of +n_z or of -n_z: two disconnected
    # regions of attitudes; the start (identity) and the goal (167 deg about b_x) are in both.
    keep_in = KeepIn([(0.0, 0.0, 1.0), (0.0, 0.0, -1.0)], (0.0, 0.0, 1.0), 30.0)
    sc = Scenario(
        constraints=(keep_in,), sigma_BN_start=(0.0, 0.0, 0.0), sigma_BN_goal=(0.9, 0.0, 0.0), N=5
    )
    grid, i0, i1 = MRPGrid(sc.N, sc.constraints).with_endpoints(sc.sigma_start, sc.sigma_goal)
    _, lab = scipy.sparse.csgraph.connected_components(grid.adjacency(), directed=False)
    assert lab[i0] != lab[i1]
    with pytest.raises(ValueError, match="not reachable"):
        ConstrainedSlewEnv(scenario=sc)
    env = ConstrainedSlewEnv(**small_suite_kwargs())
    with pytest.raises(ValueError, match="not reachable"):
        env.reset(options={"scenario": sc})


# -- observation ------------------------------------------------------------------------------


def test_observation_fields(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like, max_steps=30)
    lay = observation_layout(env.max_cones)
    assert env.observation_space.shape == (lay["slot_progress"].stop,)
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(
        np.isfinite(env.observation_space.high)
    )
    grid, _, i1 = MRPGrid(paper_like.N, paper_like.constraints).with_endpoints(
        paper_like.sigma_start, paper_like.sigma_goal
    )
    sc = paper_like
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(
        obs[lay["omega_BN_B"]], np.array(sc.omega_BN_B_start) / sc.omega_avg, atol=1e-6
    )
    Om_ref = np.linalg.eigvalsh(sc.spacecraft.I_RW).max() * sc.omega_avg / sc.spacecraft.I_ws
    np.testing.assert_allclose(obs[lay["Omega"]], np.array(sc.Omega_start) / Om_ref, rtol=1e-6)
    np.testing.assert_array_equal(obs[lay["wheel_present"]], [1, 1, 1, 1])
    np.testing.assert_allclose(
        obs[lay["Gs_B"]].reshape(4, 3), sc.spacecraft.Gs_B_array.T, atol=1e-7
    )
    rng = np.random.default_rng(7)
    cm = CostModel(sc)
    for _ in range(6):
        node = info["node"]
        assert env.observation_space.contains(obs)
        np.testing.assert_allclose(obs[lay["sigma_BN"]], grid.sigma[node], atol=1e-7)
        np.testing.assert_allclose(obs[lay["sigma_BN_goal"]], grid.sigma[i1], atol=1e-7)
        C_BN = mrp_to_dcm(grid.sigma[node])
        C_GN = mrp_to_dcm(grid.sigma[i1])
        np.testing.assert_allclose(
            mrp_to_dcm(obs[lay["sigma_GB"]].astype(float)), C_GN @ C_BN.T, atol=1e-6
        )
        rows = obs[lay["cones"]].reshape(env.max_cones, CONE_FIELDS)
        assert rows[:, 9].sum() == 4  # two keep-outs, a keep-in with two boresights
        np.testing.assert_array_equal(rows[:4, 7], [0, 0, 1, 1])
        np.testing.assert_array_equal(rows[:4, 8], [0, 0, 0, 1])
        assert np.all(rows[4:] == 0)
        d_N = [c.direction_N for c in sc.constraints]
        for r, (b, d) in enumerate(
            zip(
                [(1, 0, 0), (1, 0, 0), (0, 0, 1), (0, 0, -1)],
                [d_N[0], d_N[1], d_N[2], d_N[2]],
                strict=True,
            )
        ):
            np.testing.assert_allclose(rows[r, 0:3], b, atol=1e-7)
            np.testing.assert_allclose(rows[r, 3:6], C_BN @ np.array(d), atol=1e-6)
        np.testing.assert_allclose(rows[:4, 6], np.cos(np.radians([20, 20, 120, 120])), atol=1e-7)
        p = lay["progress"].start
        assert obs[p] == pytest.approx(info["steps"] / 30)
        assert obs[p + 1] == pytest.approx(
            float(mrp_distance(grid.sigma[node], grid.sigma[i1])), abs=1e-6
        )
        assert obs[p + 2] == pytest.approx(
            (info["cost"] - info["cost_direct"]) / info["scale"], abs=1e-5
        )
        # per action: change of d(., goal) in lattice steps if taken, 0 where masked
        prog = obs[lay["slot_progress"]]
        targets = env.unwrapped._inst.targets[node]
        mask = info["action_mask"]
        d_now = float(mrp_distance(grid.sigma[node], grid.sigma[i1]))
        for a in range(52):
            if mask[a]:
                d_next = float(mrp_distance(grid.sigma[targets[a]], grid.sigma[i1]))
                assert prog[a] == pytest.approx((d_next - d_now) * (sc.N - 1), abs=1e-5)
            else:
                assert prog[a] == 0.0
        # The state fields: rate and wheel speeds at the node on the intermediate trajectory.
        if info["steps"] > 0:
            nodes = env.node_path
            wp = np.vstack([grid.sigma[nodes], grid.sigma[i1]])
            tr = Trajectory.fit(wp, sc.omega_BN_B_start, sc.omega_BN_B_goal, sc.omega_avg)
            w = tr.omega(tr.t_waypoints[len(nodes) - 1])[0]
            np.testing.assert_allclose(
                obs[lay["omega_BN_B"]], w / sc.omega_avg, rtol=1e-5, atol=1e-6
            )
            _, state = cm.parts(np.ascontiguousarray(wp), len(nodes) - 1)
            np.testing.assert_allclose(obs[lay["Omega"]], state[3:] / Om_ref, rtol=1e-5, atol=1e-6)
        valid = np.flatnonzero(info["action_mask"])
        valid = [a for a in valid if grid.slot_targets(node)[a] != i1]
        obs, _, _, _, info = env.step(int(rng.choice(valid)))


def test_metric_observation_has_no_state(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like, cost="metric")
    obs, _ = env.reset(seed=0)
    lay = observation_layout()
    assert np.all(obs[lay["omega_BN_B"]] == 0) and np.all(obs[lay["Omega"]] == 0)


def test_too_many_cones_is_an_error(paper_like):
    with pytest.raises(ValueError, match="max_cones=3"):
        ConstrainedSlewEnv(scenario=paper_like, max_cones=3)


# -- arguments ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"cost": "C3"}, ValueError, "cost="),
        ({"invalid_action": "skip"}, ValueError, "invalid_action="),
        ({"invalid_action_penalty": -1.0}, ValueError, "invalid_action_penalty"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"max_steps": 2.5}, ValueError, "max_steps"),
        ({"max_cones": 0}, ValueError, "max_cones"),
        ({"eta": 1.5}, ValueError, "eta="),
        ({"mask_visited": "yes"}, ValueError, "mask_visited"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
        ({"suite": "nope"}, ValueError, "unknown suite"),
        ({"suite": 3}, TypeError, "suite must be"),
        ({"suite": "test", "suite_size": 0}, ValueError, "size"),
        ({"suite": "test", "index": 10_000}, IndexError, "out of range"),
        ({"scenario": {"N": 7}}, TypeError, "scenario must be"),
    ],
)
def test_bad_kwargs_are_clear_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        ConstrainedSlewEnv(**kwargs)


def test_scenario_and_suite_exclude_each_other(paper_like):
    with pytest.raises(ValueError, match="not both"):
        ConstrainedSlewEnv(scenario=paper_like, suite="train")
    with pytest.raises(ValueError, match="not both"):
        ConstrainedSlewEnv(scenario=paper_like, index=0)


def test_reset_options(paper_like):
    env = ConstrainedSlewEnv(**small_suite_kwargs())
    suite = get_suite("train", 4)
    _, info = env.reset(seed=0, options={"index": 2})
    assert info["instance"] == 2 and info["scenario_hash"] == suite[2].hash
    _, info = env.reset(options={"scenario": paper_like})
    assert info["instance"] == -1 and info["scenario_hash"] == paper_like.hash
    assert env.scenario == paper_like
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"idx": 1})
    with pytest.raises(ValueError, match="exclude each other"):
        env.reset(options={"index": 1, "scenario": paper_like})
    with pytest.raises(TypeError, match="must be a Scenario"):
        env.reset(options={"scenario": "paper"})
    fixed = ConstrainedSlewEnv(scenario=paper_like)
    with pytest.raises(ValueError, match="needs a suite"):
        fixed.reset(options={"index": 0})
    env_i = ConstrainedSlewEnv(suite="train", suite_size=4, index=3)
    hashes = {env_i.reset(seed=s)[1]["scenario_hash"] for s in range(4)}
    assert hashes == {suite[3].hash}


# -- rendering --------------------------------------------------------------------------------


def test_render_modes(paper_like):
    env = ConstrainedSlewEnv(scenario=paper_like, render_mode="rgb_array")
    _, info = env.reset(seed=0)
    env.step(int(np.flatnonzero(info["action_mask"])[0]))
    img = env.render()
    assert (
        isinstance(img, np.ndarray)
        and img.dtype == np.uint8
        and img.ndim == 3
        and img.shape[2] == 3
    )
    assert img.std() > 0
    env = ConstrainedSlewEnv(scenario=paper_like, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert isinstance(text, str) and "paper-like" in text and "node" in text


def test_make_with_module_prefix_in_a_fresh_interpreter():
    """``gymnasium.make("attgym:attgym/ConstrainedSlew-v0")`` imports attgym itself."""
    import subprocess
    import sys

    code = (
        "import gymnasium as gym; e = gym.make('attgym:attgym/ConstrainedSlew-v0');"
        "o, i = e.reset(seed=0); print(o.shape[0], int(i['action_mask'].sum()) > 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["229", "True"]


def test_turn_features_match_an_independent_computation():
    from attgym.core.mrp import mrp_shadow, omega_to_sigma_dot
    from attgym.envs.constrained_slew import observation_layout

    env = ConstrainedSlewEnv(suite="test", suite_size=6, turn_features=True)
    lay = observation_layout(env.max_cones, True)
    assert env.observation_space.shape == (lay["slot_goal_turn"].stop,)
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        for _ in range(6):
            inst = env.unwrapped._inst
            node = info["node"]
            s = inst.sigma[node]
            omega = obs[lay["omega_BN_B"]].astype(float) * env.scenario.omega_avg
            sd = omega_to_sigma_dot(s, omega)
            g = inst.sigma_goal
            for a in np.flatnonzero(info["action_mask"]):
                t = inst.sigma[inst.targets[node, a]]
                if np.linalg.norm(t - s) > 1.0:
                    t = mrp_shadow(t)
                e = t - s
                cos1 = (
                    e @ sd / (np.linalg.norm(e) * np.linalg.norm(sd))
                    if np.linalg.norm(sd) > 1e-9
                    else 0.0
                )
                gs = mrp_shadow(g) if np.linalg.norm(g) > 1e-8 else g
                h = min(g - t, gs - t, key=np.linalg.norm)
                cos2 = (
                    e @ h / (np.linalg.norm(e) * np.linalg.norm(h))
                    if np.linalg.norm(h) > 1e-9
                    else 0.0
                )
                assert obs[lay["slot_turn"]][a] == pytest.approx(cos1, abs=2e-5)
                assert obs[lay["slot_goal_turn"]][a] == pytest.approx(cos2, abs=1e-5)
                checked += 1
            assert np.all(obs[lay["slot_turn"]][~info["action_mask"]] == 0.0)
            obs, _, term, trunc, info = env.step(
                int(rng.choice(np.flatnonzero(info["action_mask"])))
            )
            if term or trunc:
                break
    assert checked > 100


def _completion(grid: MRPGrid, j: int, i_goal: int) -> list[int]:
    """A metric shortest path from ``j`` to the goal, by scipy's Dijkstra from ``j``."""
    return shortest_path(grid, j, i_goal)


@pytest.mark.parametrize("cost", ["C1", "C2", "C0"])
def test_rollout_features_match_an_independent_computation(cost):
    from attgym.envs.constrained_slew import ROLLOUT_SAMPLES
    from attgym.scenarios.sampling import endpoint_grid

    kw = {"turn_features": True, "rollout_features": True, "mask_visited": True, "cost": cost}
    env = ConstrainedSlewEnv(suite="test", suite_size=4, **kw)
    lay = observation_layout(env.max_cones, True, True)
    assert env.observation_space.shape == (lay["slot_rollout_best"].stop,)
    assert lay["slot_rollout"].start == lay["slot_goal_turn"].stop
    rng = np.random.default_rng(5)
    checked = 0
    for index in range(4):
        obs, info = env.reset(options={"index": index})
        sc = env.scenario
        fast = sc.replace(samples=ROLLOUT_SAMPLES)
        grid, _, i_goal = endpoint_grid(sc)
        D = scipy.sparse.csgraph.dijkstra(grid.adjacency(), indices=i_goal)
        for _ in range(4):
            node = info["node"]
            mask = info["action_mask"]
            targets = grid.slot_targets(node)
            valid = np.flatnonzero(mask)
            nearer = valid[D[targets[valid]] < D[node]]
            rated = nearer if nearer.size else valid
            rollout, rank = obs[lay["slot_rollout"]], obs[lay["slot_rollout_rank"]]
            best = obs[lay["slot_rollout_best"]]
            unrated = np.setdiff1d(np.arange(52), rated)
            assert np.all(rollout[unrated] == 0.0) and np.all(rank[unrated] == 1.0)
            assert np.all(best[unrated] == 0.0)
            R = []
            for a in rated.tolist():
                j = int(targets[a])
                comp = _completion(grid, j, i_goal)
                # ties between shortest paths: the env's completion must be one of them
                assert sum(mrp_distance(grid.sigma[comp[:-1]], grid.sigma[comp[1:]])) == (
                    pytest.approx(D[j], abs=1e-12)
                )
                env_comp = [j]
                while env_comp[-1] != i_goal:
                    env_comp.append(int(env.unwrapped._inst.next_hop[env_comp[-1]]))
                d_env = mrp_distance(grid.sigma[env_comp[:-1]], grid.sigma[env_comp[1:]])
                assert float(np.sum(d_env)) == pytest.approx(D[j], abs=1e-9)
                wp = grid.sigma[list(env.node_path) + env_comp]
                R.append(evaluate_path(fast, wp).costs[cost])
            R_ = np.array(R)
            expect = (R_ - info["cost"]) / info["scale"]
            np.testing.assert_allclose(rollout[rated], expect, rtol=1e-4, atol=1e-5)
            spread = R_.max() - R_.min()
            tied = spread <= 1e-9 * max(abs(R_.min()), spread)
            expect_rank = np.zeros_like(R_) if tied else (R_ - R_.min()) / spread
            np.testing.assert_allclose(rank[rated], expect_rank, atol=1e-5)
            assert rank[rated].min() == 0.0
            # ties within the documented 1e-9 (relative) are all marked; an independent
            # cost can sit a few ulps off, so test against a band around the rule
            scale = max(abs(R_.min()), spread)
            marked = best[rated] == 1.0
            assert np.all(marked[R_ <= R_.min() + 1e-11 * scale])
            assert not np.any(marked[R_ > R_.min() + 1e-7 * scale])
            checked += rated.size
            obs, _, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(mask))))
            if term or trunc:
                break
    assert checked > 30


def test_rollout_features_metric_cost_is_path_length_plus_graph_distance():
    from attgym.scenarios.sampling import endpoint_grid

    env = ConstrainedSlewEnv(suite="test", suite_size=2, cost="metric", rollout_features=True)
    lay = observation_layout(env.max_cones, False, True)
    obs, info = env.reset(options={"index": 1})
    grid, _, i_goal = endpoint_grid(env.scenario)
    D = scipy.sparse.csgraph.dijkstra(grid.adjacency(), indices=i_goal)
    node = info["node"]
    targets = grid.slot_targets(node)
    valid = np.flatnonzero(info["action_mask"])
    rated = valid[D[targets[valid]] < D[node]]
    links = mrp_distance(grid.sigma[node], grid.sigma[targets[rated]])
    expect = (links + D[targets[rated]] - info["cost"]) / info["scale"]
    np.testing.assert_allclose(obs[lay["slot_rollout"]][rated], expect, rtol=1e-5, atol=1e-6)


def test_rollout_features_leave_the_default_observation_alone():
    base = ConstrainedSlewEnv(suite="test", suite_size=2, turn_features=True)
    roll = ConstrainedSlewEnv(suite="test", suite_size=2, turn_features=True, rollout_features=True)
    ob, _ = base.reset(options={"index": 0})
    orr, _ = roll.reset(options={"index": 0})
    assert orr.shape[0] == ob.shape[0] + 156
    np.testing.assert_array_equal(orr[: ob.shape[0]], ob)
    assert roll.observation_space.contains(orr)


def test_greedy_on_rollout_rank_is_near_effort_astar():
    """The block carries the cost signal: its argmin matches A*'s C1 on most instances."""
    import json

    from attgym.benchmark.references import REFERENCES_ROOT

    path = REFERENCES_ROOT / "test-v2" / "astar-effort-C1.json"
    ref = {
        r["index"]: r["costs"]["C1"]
        for r in json.loads(path.read_text())["results"]
        if r["success"]
    }
    env = ConstrainedSlewEnv(suite="test", rollout_features=True, mask_visited=True)
    lay = observation_layout(env.max_cones, False, True)
    ratios = []
    for i in range(20):
        obs, info = env.reset(options={"index": i})
        while True:
            v = np.where(info["action_mask"], obs[lay["slot_rollout_rank"]], np.inf)
            obs, _, term, trunc, info = env.step(int(np.argmin(v)))
            if term or trunc:
                break
        assert term
        ratios.append(info["path_costs"]["C1"] / ref[i])
    assert np.median(ratios) <= 1.05
