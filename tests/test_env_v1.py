"""``attgym/ConstrainedSlew-v1``: feasible success and the constraint signal (design 7.7)."""

from __future__ import annotations

import inspect
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import attgym  # noqa: F401  (registers the ids)
from attgym.envs import ENV_ID_V1
from attgym.envs.constrained_slew import ConstrainedSlewEnv
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.policies import AStarPolicy
from tests.spec import arguments_table, signature_defaults


def _episode(env: gym.Env, feasibility: str, index: int) -> tuple[float, float, dict]:
    pol = AStarPolicy("effort", "C1", feasibility=feasibility)
    obs, info = env.reset(options={"index": index})
    pol.reset(env.unwrapped)
    total_cost = ret = 0.0
    while True:
        obs, r, term, trunc, info = env.step(pol.act(obs, info["action_mask"], env.unwrapped))
        total_cost += info.get("constraint_cost", 0.0)
        ret += float(r)
        if term or trunc:
            return total_cost, ret, info


def test_constraint_cost_is_zero_before_the_end() -> None:
    env = gym.make(ENV_ID_V1, suite="test")
    _, info = env.reset(options={"index": 75})
    assert info["constraint_cost"] == 0.0 and not info["reached_goal"]
    a = int(info["action_mask"].nonzero()[0][0])
    _, _, term, trunc, info = env.step(a)
    assert (term or trunc) or info["constraint_cost"] == 0.0


def test_check_env_is_clean() -> None:
    env = gym.make(ENV_ID_V1, suite="test")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_violating_path_reaches_the_goal_but_is_no_success() -> None:
    env = gym.make(ENV_ID_V1, suite="test")
    total, ret, info = _episode(env, "waypoints", 75)  # the paper's path violates 20 deg
    assert info["reached_goal"] and not info["is_success"]
    assert info["constraint_margin_deg"] < -20.0
    assert total == pytest.approx(-info["constraint_margin_deg"], rel=1e-12)
    assert ret == pytest.approx(info["episode_return_check"], rel=1e-9)
    total, _, info = _episode(env, "continuous", 75)
    assert info["reached_goal"] and info["is_success"] and total == 0.0
    assert info["constraint_margin_deg"] > 0.0


def test_penalty_mode_subtracts_the_depth_from_the_reward() -> None:
    fail = gym.make(ENV_ID_V1, suite="test")
    pen = gym.make(ENV_ID_V1, suite="test", violation="penalty", violation_penalty=0.5)
    total, r_fail, _ = _episode(fail, "waypoints", 75)
    _, r_pen, info = _episode(pen, "waypoints", 75)
    assert r_pen == pytest.approx(r_fail - 0.5 * total, rel=1e-12)
    assert not info["is_success"]


def test_v0_is_unchanged() -> None:
    env = gym.make("attgym/ConstrainedSlew-v0", suite="test")
    _, _, info = _episode(env, "waypoints", 75)
    assert info["is_success"] and "constraint_cost" not in info


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"violation": "terminate"}, "violation="),
        ({"violation_penalty": -1.0}, "violation_penalty"),
        ({"violation_penalty": float("nan")}, "violation_penalty"),
        ({"violation_penalty": True}, "violation_penalty"),
        ({"feasibility_features": True}, "rollout_features=True"),
        ({"feasibility_features": 1, "rollout_features": True}, "feasibility_features"),
        ({"feasibility_features": True, "rollout_features": True, "cost": "metric"}, "metric"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ConstrainedSlewEnvV1(suite="test", **kwargs)


@pytest.mark.parametrize("cls", [ConstrainedSlewEnv, ConstrainedSlewEnvV1])
def test_arguments_table_matches_the_signature(cls: type) -> None:
    doc = inspect.getdoc(cls)
    assert doc is not None
    _, table = arguments_table(doc)
    assert table == signature_defaults(cls)


def _rate_completions(env, grid, D, fast, targets, actions, i_goal):  # type: ignore[no-untyped-def]
    """Certified margin (deg) and C1 of each action's rollout completion, by evaluate_path."""
    import numpy as np

    from attgym.core.mrp import mrp_distance
    from attgym.model.costs import evaluate_path

    m, c = [], []
    for a in actions.tolist():
        comp = [int(targets[a])]
        while comp[-1] != i_goal:
            comp.append(int(env._inst.next_hop[comp[-1]]))
        d = mrp_distance(grid.sigma[comp[:-1]], grid.sigma[comp[1:]])
        assert float(np.sum(d)) == pytest.approx(D[comp[0]], abs=1e-9)
        ev = evaluate_path(fast, grid.sigma[list(env.node_path) + comp])
        m.append(ev.min_margin_deg)
        c.append(ev.costs["C1"])
    return np.array(m), np.array(c)


def test_feasibility_features_match_an_independent_computation() -> None:
    """The marked actions are the least-cost rated ones whose completion is feasible.

    Every completion (the env's shortest-path tree, checked against scipy's Dijkstra) is
    fitted, costed and checked again by :func:`attgym.evaluate_path` (the Python fit and
    :func:`attgym.model.certification.reported_margin_deg`), not by the environment's kernels.
    """
    import numpy as np
    import scipy.sparse.csgraph

    from attgym.envs.constrained_slew import ROLLOUT_SAMPLES, observation_layout
    from attgym.scenarios.sampling import endpoint_grid

    kw = {"turn_features": True, "rollout_features": True, "mask_visited": True}
    env = ConstrainedSlewEnvV1(suite="test", feasibility_features=True, **kw)
    lay = observation_layout(env.max_cones, True, True, True)
    assert env.observation_space.shape == (lay["slot_rollout_feasible_best"].stop,)
    assert lay["slot_rollout_feasible_best"].start == lay["slot_rollout_best"].stop
    v0 = ConstrainedSlewEnv(suite="test", **kw)
    rng = np.random.default_rng(3)
    counts = {"marked": 0, "cheaper_violating": 0, "none": 0, "detour": 0}
    # 75, 63, 20: instances whose effort-A* curves violate a constraint
    for index in (75, 63, 20, 40, 0, 1, 2, 3):
        obs, info = env.reset(options={"index": index})
        obs0, _ = v0.reset(options={"index": index})
        sc = env.scenario
        fast = sc.replace(samples=ROLLOUT_SAMPLES)
        grid, _, i_goal = endpoint_grid(sc)
        D = scipy.sparse.csgraph.dijkstra(grid.adjacency(), indices=i_goal)
        inst = env._inst
        assert inst is not None
        for _ in range(6):
            # the v0 blocks are v0's, entry for entry
            np.testing.assert_array_equal(obs[: lay["slot_rollout_best"].stop], obs0)
            node, mask = info["node"], info["action_mask"]
            fbest = obs[lay["slot_rollout_feasible_best"]]
            targets = grid.slot_targets(node)
            valid = np.flatnonzero(mask)
            nearer = valid[D[targets[valid]] < D[node]]
            rated = nearer if nearer.size else valid

            m, c = _rate_completions(env, grid, D, fast, targets, rated, i_goal)
            if not np.any(m > 0.01):  # the documented fallback: the links away from the goal
                others = np.setdiff1d(valid, rated)
                if others.size:
                    rated = others
                    m, c = _rate_completions(env, grid, D, fast, targets, rated, i_goal)
                    counts["detour"] += 1
            unrated = np.setdiff1d(np.arange(52), rated)
            assert not np.any(fbest[unrated])
            marked = fbest[rated] == 1.0
            # a marked action's completion keeps every constraint (margins within the
            # check's tolerance of 0 are left alone)
            assert np.all(m[marked] > -0.01)
            clear = np.abs(m) > 0.01
            if not np.any(m[clear] > 0.0):
                assert not marked.any()
                counts["none"] += 1
            else:
                assert marked.any()
                c_star = c[marked].min()
                scale = max(abs(c_star), c.max() - c.min())
                # no clearly feasible completion is cheaper than the marked one ...
                assert not np.any((m > 0.01) & (c < c_star - 1e-7 * scale))
                # ... and the cheaper ones are violating
                cheaper = c < c_star - 1e-7 * scale
                assert np.all(m[cheaper] < 0.01)
                counts["marked"] += 1
                counts["cheaper_violating"] += int(np.count_nonzero(cheaper))
            # half the steps follow the marked action (the memoised checks' case)
            follow = np.flatnonzero(fbest)
            a = int(follow[0] if follow.size and rng.random() < 0.5 else rng.choice(valid))
            obs, _, term, trunc, info = env.step(a)
            obs0, *_ = v0.step(a)
            if term or trunc:
                break
    assert counts["marked"] > 10 and counts["cheaper_violating"] > 3, counts
    assert counts["none"] > 0 and counts["detour"] > 0, counts


def _numpy_rollout_blocks(env, obs_len: int):  # the NumPy formulation of the blocks
    """The rollout and feasibility blocks of ``env``'s current state, as NumPy computes
    them from :meth:`CostModel.completions` and :meth:`CurveChecker.completion_margin`
    (the readable definition the compiled block must equal bit for bit)."""
    import numpy as np

    from attgym.core.ties import TIE_RTOL, within_rtol_of_min
    from attgym.envs.observation import COST_BOUND, observation_layout

    inst = env._inst
    lay = observation_layout(env.max_cones, env.turn_features, True, True)
    out = np.zeros(obs_len, dtype=np.float32)
    out[lay["slot_rollout_rank"]] = 1.0
    node = env._node
    if node == inst.i_goal:
        return out
    all_valid = np.flatnonzero(env._mask)
    all_cands = env._targets_row[all_valid].astype(np.int64)
    nearer = inst.d_graph_key[all_cands] < inst.d_graph_key[node]
    valid, cands = (
        (all_valid[nearer], all_cands[nearer]) if nearer.any() else (all_valid, all_cands)
    )
    model = inst.rollout_model  # every part: the env's single-cost models give its bits
    prefix = env._wp[: env._n_path]

    def rated(cands):
        parts = model.completions(prefix, cands, inst.sigma, inst.next_hop, inst.i_goal)
        return model.select(parts, env.cost)

    c = rated(cands)
    a0, r0 = lay["slot_rollout"].start, lay["slot_rollout_rank"].start
    b0, fb = lay["slot_rollout_best"].start, lay["slot_rollout_feasible_best"].start
    out[a0 + valid] = np.clip((c - env._p) / env._scale, -COST_BOUND, COST_BOUND)
    lo, hi = float(c.min()), float(c.max())
    best = within_rtol_of_min(c)
    out[r0 + valid] = 0.0 if best.all() else (c - lo) / (hi - lo)
    out[b0 + valid[best]] = 1.0
    checker = inst.curve_checker

    def feasible(valid, cands, c):
        order = np.argsort(c, kind="stable")
        if not inst.scenario_constraints:
            return valid[order[within_rtol_of_min(c)[order]]]
        spread = float(c[order[-1]] - c[order[0]])
        found, limit = [], np.inf
        for k in order:
            if c[k] > limit:
                break
            m = checker.completion_margin(
                prefix, int(cands[k]), inst.sigma, inst.next_hop, inst.i_goal
            )
            if m > 0.0:
                if not found:
                    limit = float(c[k]) + TIE_RTOL * max(abs(float(c[k])), spread)
                found.append(int(valid[k]))
        return np.array(found, dtype=np.intp)

    chosen = feasible(valid, cands, c)
    if chosen.size == 0 and valid.size < all_valid.size:
        valid, cands = all_valid[~nearer], all_cands[~nearer]
        chosen = feasible(valid, cands, rated(cands))
    out[fb + chosen] = 1.0
    return out


@pytest.mark.parametrize("cost", ["C1", "C2", "C0"])
def test_compiled_rollout_blocks_equal_their_numpy_definition(cost: str) -> None:
    """The compiled rollout block (with its reuse of the last step's completion cost and
    checks) gives the NumPy formulation's observation bit for bit, on episodes that
    follow the hint, wander at random and hit dead ends."""
    import numpy as np

    from attgym.envs.constrained_slew import observation_layout

    kw = {"rollout_features": True, "mask_visited": True, "feasibility_features": True}
    env = ConstrainedSlewEnvV1(suite="hard", suite_size=30, cost=cost, **kw)
    lay = observation_layout(env.max_cones, False, True, True)
    blocks = np.r_[lay["slot_rollout"].start : lay["slot_rollout_feasible_best"].stop]
    rng = np.random.default_rng(7)
    n_steps = 0
    for i in range(0, 30, 2 if cost == "C0" else 1):
        obs, info = env.reset(options={"index": i})
        while True:
            ref = _numpy_rollout_blocks(env, obs.size)
            np.testing.assert_array_equal(obs[blocks], ref[blocks])
            n_steps += 1
            mask = info["action_mask"]
            hint = np.flatnonzero(obs[lay["slot_rollout_feasible_best"]] > 0.5)
            a = (
                int(hint[0])
                if hint.size and rng.random() < 0.6
                else int(rng.choice(np.flatnonzero(mask)))
            )
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
    assert n_steps > 80
