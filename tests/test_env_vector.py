"""Vectorised use of attgym/ConstrainedSlew-v0: SB3 and Gymnasium vector envs, masks, pickling."""

from __future__ import annotations

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from sb3_contrib.common.maskable.utils import get_action_masks
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import attgym.envs
from attgym.envs import ENV_ID, ConstrainedSlewEnv, ConstrainedSlewEnvV1

attgym.envs.register_envs()

KW = {"suite": "train", "suite_size": 4}


def make_env():
    def _init() -> gym.Env:
        return ConstrainedSlewEnv(**KW)

    return _init


def drive_sb3(vec, n_steps: int, seed: int) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    vec.seed(seed)
    obs = vec.reset()
    masks = get_action_masks(vec)
    trace_obs, trace_rew = [obs.copy()], []
    for _ in range(n_steps):
        assert masks.shape == (vec.num_envs, 52) and masks.dtype == bool
        # The observation carries the same mask (entries 42..93).
        np.testing.assert_array_equal(obs[:, 42:94].astype(bool), masks)
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rew, done, infos = vec.step(actions)
        masks = get_action_masks(vec)
        for i, info in enumerate(infos):
            if not done[i]:
                np.testing.assert_array_equal(info["action_mask"], masks[i])
        trace_obs.append(obs.copy())
        trace_rew.append(rew.copy())
    return trace_obs, trace_rew


def test_dummy_and_subproc_vec_env_with_masks_agree():
    dummy = DummyVecEnv([make_env(), make_env()])
    a = drive_sb3(dummy, 40, seed=3)
    dummy.close()
    sub = SubprocVecEnv([make_env(), make_env()], start_method="fork")
    try:
        b = drive_sb3(sub, 40, seed=3)
    finally:
        sub.close()
    for x, y in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a[1], b[1], strict=True):  # DummyVecEnv keeps rewards as float32
        np.testing.assert_allclose(x, y, rtol=1e-6)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_make_vec(mode):
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, **KW)
    try:
        obs, infos = vec.reset(seed=[1, 2])
        assert obs.shape == (2, 229) and obs.dtype == np.float32
        masks = np.stack(vec.call("action_masks"))
        np.testing.assert_array_equal(infos["action_mask"], masks)
        rng = np.random.default_rng(0)
        for _ in range(30):
            actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
            obs, _, _, _, infos = vec.step(actions)
            assert vec.observation_space.contains(obs)
            masks = np.stack(vec.call("action_masks"))
            np.testing.assert_array_equal(infos["action_mask"], masks)
    finally:
        vec.close()


def test_maskable_ppo_learns_a_few_steps():
    from sb3_contrib import MaskablePPO

    vec = DummyVecEnv([make_env(), make_env()])
    model = MaskablePPO(
        "MlpPolicy", vec, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu"
    )
    model.learn(total_timesteps=32)
    obs = vec.reset()
    actions, _ = model.predict(obs, action_masks=get_action_masks(vec))
    assert all(get_action_masks(vec)[i, a] for i, a in enumerate(actions))
    vec.close()


V1_REF = {"turn_features": True, "rollout_features": True, "feasibility_features": True}


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps], ids=["pickle", "cloudpickle"])
@pytest.mark.parametrize("v1", [False, True], ids=["v0", "v1-features"])
def test_env_pickles_mid_episode(dumps, v1):
    """A clone continues with the original's bits (its compiled structures are rebuilt)."""
    env = ConstrainedSlewEnvV1(**KW, **V1_REF) if v1 else ConstrainedSlewEnv(**KW)
    _, info = env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(3):
        _, _, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
        assert not (term or trunc)
    clone = pickle.loads(dumps(env))
    assert clone.node == env.node and clone.scenario == env.scenario
    # The clone's action space samples from the clone's own mask.
    assert clone.action_space._live_mask is not None
    assert np.shares_memory(clone.action_space._live_mask, clone._mask)
    for _ in range(5):
        a = int(rng.choice(np.flatnonzero(info["action_mask"])))
        o1, r1, t1, u1, i1 = env.step(a)
        o2, r2, t2, u2, i2 = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, u1) == (r2, t2, u2)
        np.testing.assert_array_equal(i1["action_mask"], i2["action_mask"])
        assert repr(i1) == repr(i2)
        info = i1
        if t1 or u1:
            break
    # After reset both draw the same next instance.
    assert env.reset()[1]["scenario_hash"] == clone.reset()[1]["scenario_hash"]
    # A space pickled alone is detached: it samples like Discrete(52).
    space = pickle.loads(pickle.dumps(env.action_space))
    assert space._live_mask is None and space == gym.spaces.Discrete(52)
