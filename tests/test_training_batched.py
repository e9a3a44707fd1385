"""training.batched.BatchedVecEnv: SB3's VecEnv over the batched environment."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
sb3c = pytest.importorskip("sb3_contrib")

from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported  # noqa: E402
from stable_baselines3 import DQN, PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

from attgym.envs import ENV_ID, ENV_ID_V1  # noqa: E402
from training.batched import BatchedVecEnv  # noqa: E402
from training.envs import make_env  # noqa: E402

KW = {"suite": "train", "suite_size": 6}


def test_batched_vec_env_equals_dummy_vec_env():
    """Same seeds and actions: DummyVecEnv's observations, rewards, dones and final infos."""
    kw = {**KW, "rollout_features": True, "feasibility_features": True, "max_steps": 8}
    n = 3
    bat = BatchedVecEnv(ENV_ID_V1, kw, n)
    dum = DummyVecEnv([lambda: make_env(ENV_ID_V1, kw) for _ in range(n)])
    bat.seed(7)
    dum.seed(7)
    o1, o2 = bat.reset(), dum.reset()
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(40):
        m1, m2 = get_action_masks(bat), get_action_masks(dum)
        np.testing.assert_array_equal(m1, m2)
        a = np.array([rng.choice(np.flatnonzero(m)) for m in m1])
        o1, r1, d1, i1 = bat.step(a)
        o2, r2, d2, i2 = dum.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        assert r1.dtype == r2.dtype
        np.testing.assert_array_equal(d1, d2)
        for b in np.flatnonzero(d1):
            n_done += 1
            t1, t2 = i1[b]["terminal_observation"], i2[b]["terminal_observation"]
            np.testing.assert_array_equal(t1, t2)
            for k in ("is_success", "TimeLimit.truncated", "constraint_cost", "path_cost"):
                assert (k in i1[b]) == (k in i2[b]) and i1[b].get(k) == i2[b].get(k), k
    assert n_done > 0
    bat.close()


def test_maskable_ppo_trains_on_it():
    venv = VecMonitor(BatchedVecEnv(ENV_ID_V1, KW, 4))
    assert is_masking_supported(venv)
    model = sb3c.MaskablePPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    model.learn(128)
    assert model.num_timesteps >= 128
    obs = venv.reset()
    a, _ = model.predict(obs, action_masks=get_action_masks(venv), deterministic=True)
    assert a.shape == (4,) and get_action_masks(venv)[np.arange(4), a].all()


@pytest.mark.parametrize("algo", [PPO, DQN])
def test_ppo_and_dqn_train_on_the_noop_variant(algo):
    """Without masks a masked action is the single environment's penalised no-op."""
    venv = VecMonitor(BatchedVecEnv(ENV_ID, {**KW, "invalid_action": "noop"}, 2))
    ppo = {"n_steps": 16, "batch_size": 16, "n_epochs": 1}
    kw = ppo if algo is PPO else {"learning_starts": 16}
    model = algo("MlpPolicy", venv, seed=0, **kw)
    model.learn(64)
    assert model.num_timesteps >= 64


def test_train_runs_on_the_batched_env(tmp_path):
    """``python -m training.train --vec batched``: a short MaskablePPO run, monitored."""
    from training import train as T

    args = [
        "--algo", "maskable_ppo", "--env", ENV_ID_V1, "--log-dir", str(tmp_path), "-n", "256",
        "--n-envs", "4", "--vec", "batched",
        "--hyperparams", "n_steps:32", "batch_size:64", "n_epochs:1", "env_wrapper:null",
        "policy_kwargs:dict(net_arch=[32, 32])", "--env-kwargs", "suite_size:8",
        "--eval-episodes", "4", "--save-freq", "128", "--eval-freq", "128",
        "--no-progress", "--no-tensorboard", "-v", "0",
    ]  # fmt: skip
    assert T.main(args) == 0
    logs = list((tmp_path / "monitor").glob("train_batched*.monitor.csv"))
    assert len(logs) == 1 and len(logs[0].read_text().splitlines()) > 2  # header + episodes
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["vec"] == "batched" and record["num_timesteps"] >= 256
    lagrangian = [*args, "--lagrangian", "lam:0.5", "lr:0.01"]
    lagrangian[lagrangian.index("--log-dir") + 1] = str(tmp_path / "w")
    assert T.main(lagrangian) == 0  # on the batched environment, one multiplier
    config = json.loads((tmp_path / "w" / "config.json").read_text())
    assert config["hyperparams"]["env_wrapper"] == [
        {"training.lagrangian.LagrangianPenalty": {"lam": 0.5, "lr": 0.01}}
    ]
    assert json.loads((tmp_path / "w" / "run.json").read_text())["vec"] == "batched"
    bad = [*args, "--lagrangian", "mu:1"]
    bad[bad.index("--log-dir") + 1] = str(tmp_path / "bad")
    with pytest.raises(SystemExit, match="unknown \\['mu'\\]"):
        T.main(bad)


def test_auto_vec_is_batched_unless_a_wrapper_needs_single_envs():
    from training.exp_manager import resolve_vec

    shaping = [("training.shaping.ProgressShaping", {"k": 0.3})]
    lagrangian = [("training.lagrangian.LagrangianPenalty", {})]
    assert resolve_vec("auto", []) == "batched"
    assert resolve_vec("auto", shaping) == "batched"  # the shipped YAML's wrapper
    assert resolve_vec("auto", shaping + lagrangian) == "batched"  # both batched
    assert resolve_vec("auto", [("training.shaping.SomethingElse", {})]) == "subproc"
    assert resolve_vec("dummy", []) == "dummy"


def test_vec_lagrangian_penalty_equals_the_single_wrapper_at_a_fixed_multiplier():
    """lr = 0: the batch's rewards are DummyVecEnv(LagrangianPenalty)'s; lr > 0 moves lambda."""
    from training.lagrangian import VecLagrangianPenalty

    kw = {**KW, "max_steps": 9}
    n = 3
    bat = VecLagrangianPenalty(BatchedVecEnv(ENV_ID_V1, kw, n), lam=2.0, lr=0.0)
    wrappers = [("training.lagrangian.LagrangianPenalty", {"lam": 2.0, "lr": 0.0})]
    dum = DummyVecEnv([lambda: make_env(ENV_ID_V1, kw, wrappers=wrappers) for _ in range(n)])
    moving = VecLagrangianPenalty(BatchedVecEnv(ENV_ID_V1, kw, n), lam=0.0, lr=1.0)
    for v in (bat, dum, moving):
        v.seed(5)
        v.reset()
    rng = np.random.default_rng(2)
    costs = 0.0
    for _ in range(60):
        m = get_action_masks(dum)
        a = np.array([rng.choice(np.flatnonzero(m[b])) for b in range(n)])
        _, r1, d1, i1 = bat.step(a)
        _, r2, d2, _ = dum.step(a)
        moving.step(a)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        costs += sum(float(i.get("constraint_cost", 0.0)) for i in i1)
    assert costs > 0  # some random episodes violate, so the penalty acted
    assert moving.lam > 0.0  # and dual ascent raised the multiplier
    with pytest.raises(ValueError, match="lam=-1"):
        VecLagrangianPenalty(BatchedVecEnv(ENV_ID_V1, kw, 1), lam=-1.0)


def test_vec_progress_shaping_equals_the_single_wrapper():
    """The batched shaping gives DummyVecEnv(ProgressShaping)'s rewards, truncations too."""
    from training.shaping import VecProgressShaping

    kw = {**KW, "max_steps": 9}
    shaping = {"k": 0.3, "truncation_penalty": 1.0, "gamma": 0.995}
    n = 3
    bat = VecProgressShaping(VecMonitor(BatchedVecEnv(ENV_ID_V1, kw, n)), **shaping)
    wrappers = [("training.shaping.ProgressShaping", shaping)]
    dum = DummyVecEnv([lambda: make_env(ENV_ID_V1, kw, wrappers=wrappers) for _ in range(n)])
    bat.seed(3)
    dum.seed(3)
    bat.reset()
    dum.reset()
    rng = np.random.default_rng(1)
    ends = {"truncated": 0, "terminated": 0}
    for _ in range(60):
        m = get_action_masks(dum)
        a = np.zeros(n, dtype=np.int64)
        for b in range(n):
            valid = np.flatnonzero(m[b])
            e = dum.envs[b].unwrapped
            d = e._inst.d_goal[e._inst.targets[e.node][valid]]
            a[b] = valid[np.argmin(d)] if rng.random() < 0.7 else rng.choice(valid)
        o1, r1, d1, _ = bat.step(a)
        o2, r2, d2, i2 = dum.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)  # float32 of the same float64 sums
        np.testing.assert_array_equal(d1, d2)
        for b in np.flatnonzero(d1):
            ends["truncated" if i2[b]["TimeLimit.truncated"] else "terminated"] += 1
    assert ends["truncated"] > 0 and ends["terminated"] > 0
    with pytest.raises(TypeError, match="BatchedVecEnv"):
        VecProgressShaping(dum)
