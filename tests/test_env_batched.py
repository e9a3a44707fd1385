"""The batched environment (attgym.envs.vector): every sub-environment is the single one.

For the same seeds and actions, sub-environment ``i`` of the batched environment gives
exactly the observations, rewards, terminations, truncations and infos of a single
environment reset with seed ``seed + i``, stepped with the same actions and reset as
Gymnasium's autoreset modes prescribe: across autoresets, masked actions (no-op),
dead ends and truncation, for v0 and v1 and every feature block.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import attgym.envs
from attgym.envs import ENV_ID, ENV_ID_V1, InvalidActionError
from attgym.envs.constrained_slew import ConstrainedSlewEnv
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.envs.vector import ConstrainedSlewVectorEnv, ConstrainedSlewVectorEnvV1, sub_info
from attgym.scenarios import get_suite
from tests.spec import arguments_table, signature_defaults

attgym.envs.register_envs()

SUITE = {"suite": "test", "suite_size": 12}

V1_REF = {
    "turn_features": True,
    "rollout_features": True,
    "feasibility_features": True,
    "mask_visited": True,
}
CONFIGS = {
    "v0-C1": (False, {"cost": "C1"}),
    "v0-metric-features": (
        False,
        {"cost": "metric", "rollout_features": True, "turn_features": True},
    ),
    "v0-C2-visited": (
        False,
        {"cost": "C2", "eta": 0.3, "rollout_features": True, "mask_visited": True},
    ),
    "v0-C0-noop-short": (False, {"cost": "C0", "invalid_action": "noop", "max_steps": 5}),
    "v1-reference-obs": (True, V1_REF),
    "v1-penalty-noop": (
        True,
        {
            "rollout_features": True,
            "feasibility_features": True,
            "violation": "penalty",
            "invalid_action": "noop",
            "max_steps": 7,
        },
    ),
}


def _assert_same(got: Any, want: Any, where: str) -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), (where, set(got) ^ set(want))
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, np.ndarray):
        assert np.array_equal(np.asarray(got), want), where
        assert np.asarray(got).dtype == want.dtype, where
    elif isinstance(want, float):
        assert float(got) == want or (np.isnan(want) and np.isnan(got)), (where, got, want)
    else:
        assert got == want, (where, got, want)


def _choose(rng: np.random.Generator, mask: np.ndarray, env: Any, noop: bool) -> int:
    """Greedy to the goal half the time (episodes end), else random; masked ones for noop."""
    if noop and rng.random() < 0.2:
        return int(rng.integers(52))
    valid = np.flatnonzero(mask)
    if rng.random() < 0.5:
        inst = env._inst
        row = inst.targets[env.node]
        return int(valid[np.argmin(inst.d_goal[row[valid]])])
    return int(rng.choice(valid))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=str)
@pytest.mark.parametrize("name", list(CONFIGS))
def test_sub_environments_equal_the_single_environment(name, mode):
    v1, kw = CONFIGS[name]
    B, seed, n_steps = 4, 11, 45
    vec_cls = ConstrainedSlewVectorEnvV1 if v1 else ConstrainedSlewVectorEnv
    one_cls = ConstrainedSlewEnvV1 if v1 else ConstrainedSlewEnv
    vec = vec_cls(B, autoreset_mode=mode, **SUITE, **kw)
    ones = [one_cls(**SUITE, **kw) for _ in range(B)]
    obs, infos = vec.reset(seed=seed)
    want = [env.reset(seed=seed + b) for b, env in enumerate(ones)]
    for b in range(B):
        np.testing.assert_array_equal(obs[b], want[b][0])
        _assert_same(sub_info(infos, b), want[b][1], f"reset[{b}]")
    rng = np.random.default_rng(5)
    ended = np.zeros(B, dtype=bool)
    seen = {"term": 0, "trunc": 0, "invalid": 0, "dead_end": 0, "violation": 0}
    noop = kw.get("invalid_action") == "noop"
    for t in range(n_steps):
        masks = vec.action_masks()
        np.testing.assert_array_equal(masks, infos["action_mask"])
        actions = np.array([_choose(rng, masks[b], ones[b], noop) for b in range(B)])
        obs, rew, term, trunc, infos = vec.step(actions)
        for b, env in enumerate(ones):
            final = None
            if mode is AutoresetMode.NEXT_STEP and ended[b]:
                o, info = env.reset()
                r, te, tu = 0.0, False, False
            else:
                o, r, te, tu, info = env.step(int(actions[b]))
                if mode is AutoresetMode.SAME_STEP and (te or tu):
                    final = (o, info)
                    o, info = env.reset()
            where = f"{name} step {t} env {b}"
            np.testing.assert_array_equal(obs[b], o, err_msg=where)
            assert rew[b] == r and term[b] == te and trunc[b] == tu, where
            got = sub_info(infos, b)
            if final is not None:
                np.testing.assert_array_equal(got.pop("final_obs"), final[0])
                _assert_same(got.pop("final_info"), final[1], where + " final_info")
            _assert_same(got, info, where)
            seen["term"] += bool(te)
            seen["trunc"] += bool(tu)
            seen["invalid"] += bool(info.get("invalid_action"))
            seen["dead_end"] += bool(info.get("dead_end"))
            seen["violation"] += (final or (None, info))[1].get("constraint_cost", 0.0) > 0.0
        ended = term | trunc
    assert seen["term"] > 0  # the greedy half reaches goals: autoresets were compared
    if "max_steps" in kw:
        assert seen["trunc"] > 0
    if noop:
        assert seen["invalid"] > 0
    if v1:  # violating final curves: their depths were compared (v1's end check)
        assert seen["violation"] > 0


def test_make_vec_returns_the_batched_environment():
    for env_id, cls in (
        (ENV_ID, ConstrainedSlewVectorEnv),
        (ENV_ID_V1, ConstrainedSlewVectorEnvV1),
    ):
        vec = gym.make_vec(env_id, num_envs=3, **SUITE)
        assert type(vec) is cls and vec.num_envs == 3
        vec2 = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SUITE)
        assert type(vec2) is cls
        obs, _ = vec.reset(seed=0)
        assert obs.shape == (3, vec.single_observation_space.shape[0]) and obs.dtype == np.float32
        assert vec.observation_space.contains(obs)
        assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        vec.close()


def test_masked_action_raises_naming_the_sub_environment_and_moves_nothing():
    vec = ConstrainedSlewVectorEnvV1(3, **SUITE)
    _, infos = vec.reset(seed=2)
    masks = infos["action_mask"]
    actions = np.array([int(np.flatnonzero(m)[0]) for m in masks])
    actions[1] = int(np.flatnonzero(~masks[1])[0])
    nodes = [env.node for env in vec.envs]
    with pytest.raises(
        InvalidActionError, match=rf"sub-environment 1: action {actions[1]} .* is masked"
    ):
        vec.step(actions)
    assert [env.node for env in vec.envs] == nodes
    assert [env._steps for env in vec.envs] == [0, 0, 0]


@pytest.mark.parametrize(
    ("actions", "match"),
    [
        (np.zeros(4, dtype=np.int64), r"shape \(3,\)"),
        (np.zeros((3, 1), dtype=np.int64), r"shape \(3,\)"),
        (np.array([0.0, np.nan, 1.0]), r"actions\[1\] is NaN"),
        (np.array([0.0, 1.0, 2.0]), "must be integers"),
        (np.array([0, 52, 1]), r"actions\[1\] = 52 is not in the action space"),
        (np.array([-1, 0, 1]), r"actions\[0\] = -1"),
    ],
)
def test_bad_action_batches_are_refused(actions, match):
    vec = ConstrainedSlewVectorEnv(3, **SUITE)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        vec.step(actions)


@pytest.mark.parametrize("num_envs", [0, -2, 1.5, True, "4"])
def test_bad_num_envs(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        ConstrainedSlewVectorEnv(num_envs, **SUITE)


def test_bad_arguments():
    with pytest.raises(ValueError, match="autoreset_mode"):
        ConstrainedSlewVectorEnv(2, autoreset_mode="Disabled", **SUITE)
    with pytest.raises(ValueError, match="does not render"):
        ConstrainedSlewVectorEnv(2, render_mode="ansi", **SUITE)
    with pytest.raises(ValueError, match="cost="):
        ConstrainedSlewVectorEnv(2, cost="C3", **SUITE)  # the single env's checks apply
    vec = ConstrainedSlewVectorEnv(2, **SUITE)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=[1, 2, 3])


@pytest.mark.parametrize("cls", [ConstrainedSlewVectorEnv, ConstrainedSlewVectorEnvV1])
def test_docstring_is_the_spec(cls):
    """Gymnasium's sections in order; the Arguments table equals the signature."""
    doc = inspect.getdoc(ConstrainedSlewVectorEnv)  # V1's says "as ConstrainedSlewVectorEnv"
    assert doc is not None
    block, table = arguments_table(doc)
    assert table == signature_defaults(cls)
    assert "``**kwargs``" in block


def test_prepare_instances_fills_the_cache_and_changes_no_episode() -> None:
    """Set-up ahead of time: every instance cached once, the episodes unchanged."""
    from attgym.envs import instance as inst_mod

    inst_mod.clear_instance_cache()
    env = ConstrainedSlewEnvV1(suite="train", suite_size=12, mask_visited=True)
    assert env.prepare_instances() == 12
    assert inst_mod.instance_cache_info()["instances"] == 12
    assert env.prepare_instances(range(3)) == 3
    assert inst_mod.instance_cache_info()["instances"] == 12

    def episode_start(e: ConstrainedSlewEnvV1) -> list[np.ndarray]:
        obs = e.reset(seed=5)[0]
        return [obs, e.step(int(np.flatnonzero(e.action_masks())[0]))[0]]

    warm = episode_start(env)  # on the prepared instances
    inst_mod.clear_instance_cache()
    cold = episode_start(ConstrainedSlewEnvV1(suite="train", suite_size=12, mask_visited=True))
    assert all(np.array_equal(x, y) for x, y in zip(warm, cold, strict=True))
    fixed = ConstrainedSlewEnvV1(scenario=get_suite("train", 1)[0])
    assert fixed.prepare_instances() == 1


def test_cache_is_bounded_by_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past INSTANCE_CACHE_MIB the least recently used instances go."""
    from attgym.envs import instance as inst_mod

    inst_mod.clear_instance_cache()
    monkeypatch.setattr(inst_mod, "INSTANCE_CACHE_MIB", 0.5)
    env = ConstrainedSlewEnvV1(suite="train", suite_size=30)
    env.prepare_instances()
    info = inst_mod.instance_cache_info()
    assert 1 <= info["instances"] < 30 and info["mib"] <= 0.5
    monkeypatch.setattr(inst_mod, "INSTANCE_CACHE_MIB", 1024.0)
    monkeypatch.setattr(inst_mod, "INSTANCE_CACHE_SIZE", 4)
    env.prepare_instances()
    assert inst_mod.instance_cache_info()["instances"] == 4
    inst_mod.clear_instance_cache()
    assert inst_mod.instance_cache_info() == {
        "instances": 0,
        "mib": 0.0,
        "max_instances": 4,
        "max_mib": 1024.0,
    }
