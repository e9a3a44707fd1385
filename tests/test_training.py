"""Tests of the training scripts in ``training/`` (Stable-Baselines3, sb3-contrib, torch).

Skipped when sb3-contrib is not installed. Runs are tiny (a few hundred to a thousand
steps, 32-unit nets, DummyVecEnv, 16 training instances, 8 evaluation instances) to keep
the whole module well under a minute and a half on two cores.
"""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.training

pytest.importorskip("sb3_contrib")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from sb3_contrib import MaskablePPO  # noqa: E402
from stable_baselines3 import DQN, PPO  # noqa: E402
from stable_baselines3.common.utils import LinearSchedule  # noqa: E402

from attgym.envs import ENV_ID, ENV_ID_V1, register_envs  # noqa: E402
from attgym.io import AtomicGroup, atomic_write_json, is_temp_name  # noqa: E402
from training import train as T  # noqa: E402
from training.export import NpzPolicy, export_npz  # noqa: E402
from training.utils import resolve_hyperparams  # noqa: E402

TINY_PPO = [
    "--n-envs", "2", "--vec", "dummy",
    "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:2",
    "policy_kwargs:dict(net_arch=[32, 32])",
    "--env-kwargs", "suite_size:16",
    "--eval-episodes", "8", "--save-freq", "256", "--eval-freq", "256",
    "--no-progress", "-v", "0",
]  # fmt: skip
# One rollout of the tiny PPO runs: n_envs * n_steps.
ROLLOUT = 256


def _train(log_dir: Path, *extra: str, algo: str = "maskable_ppo") -> int:
    return T.main(["--algo", algo, "--log-dir", str(log_dir), *TINY_PPO, *extra])


def _no_temp_files(run_dir: Path) -> None:
    temps = [p for p in run_dir.rglob("*") if is_temp_name(p.name)]
    assert not temps, f"temporary files left: {temps}"


def _state(run_dir: Path) -> dict:
    return json.loads((run_dir / T.STATE).read_text())


def _complete_zip(path: Path) -> None:
    with zipfile.ZipFile(path) as z:
        assert z.testzip() is None
        assert "policy.pth" in z.namelist()


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 512-step MaskablePPO run, resumed to 1024 steps in two identical copies."""
    base = tmp_path_factory.mktemp("maskable")
    first = base / "first"
    assert _train(first, "-n", str(2 * ROLLOUT)) == 0
    snapshot = base / "snapshot"
    shutil.copytree(first, snapshot)
    copy = base / "copy"
    shutil.copytree(first, copy)
    resumed = first
    assert T.main(["--log-dir", str(resumed), "--resume", "-n", str(4 * ROLLOUT),
                   "--vec", "dummy", "--no-progress", "-v", "0"]) == 0  # fmt: skip
    assert T.main(["--log-dir", str(copy), "--resume", "-n", str(4 * ROLLOUT),
                   "--vec", "dummy", "--no-progress", "-v", "0"]) == 0  # fmt: skip
    return {"snapshot": snapshot, "resumed": resumed, "copy": copy}


# --------------------------------------------------------------------------- MaskablePPO


def test_short_run_writes_complete_checkpoint(runs: dict[str, Path]) -> None:
    d = runs["snapshot"]
    for name in (T.CONFIG, T.LATEST, T.STATE, T.FINAL, T.POLICY, T.RUN, T.BEST, T.BEST_POLICY):
        assert (d / name).is_file(), name
    for name in (T.LATEST, T.FINAL, T.BEST):
        _complete_zip(d / name)
    state = _state(d)
    assert state["num_timesteps"] == 2 * ROLLOUT
    assert state["total_timesteps"] == 2 * ROLLOUT
    assert set(state["files"]) == {T.LATEST}
    assert state["rng"]["torch"] and state["rng"]["numpy"][0] == "MT19937"
    run = json.loads((d / T.RUN).read_text())
    assert run["num_timesteps"] == 2 * ROLLOUT
    assert run["algo"] == "maskable_ppo" and run["seed"] == 0
    assert run["env_kwargs"]["invalid_action"] == "raise"
    assert run["eval"]["suite"] == "val" and run["eval"]["n_episodes"] == 8
    for pkg in ("attgym", "stable-baselines3", "sb3-contrib", "torch", "gymnasium"):
        assert run["versions"][pkg]
    fe = run["final_eval"]
    assert fe["n_episodes"] == 8 and fe["use_masks"] and fe["invalid_actions"] == 0
    assert 0.0 <= fe["success_rate"] <= 1.0
    assert any((d / "tb").rglob("events.out.tfevents*"))
    _no_temp_files(d)


def test_resume_reaches_the_budget(runs: dict[str, Path]) -> None:
    d = runs["resumed"]
    state = _state(d)
    assert state["num_timesteps"] == 4 * ROLLOUT
    assert state["total_timesteps"] == 4 * ROLLOUT
    assert state["sessions"] == 2
    run = json.loads((d / T.RUN).read_text())
    assert run["num_timesteps"] == 4 * ROLLOUT and run["sessions"] == 2
    assert MaskablePPO.load(d / T.LATEST).num_timesteps == 4 * ROLLOUT
    for name in (T.LATEST, T.FINAL, T.BEST):
        _complete_zip(d / name)
    for name, digest in state["files"].items():
        assert T._sha256(d / name) == digest
    # One evaluation per 256 steps over both sessions, on the same timestep grid.
    evals = [json.loads(line) for line in (d / T.EVALS).read_text().splitlines()]
    assert [e["timesteps"] for e in evals] == [256, 512, 768, 1024]
    with np.load(d / "eval" / "evaluations.npz") as f:
        assert f["timesteps"].tolist() == [256, 512, 768, 1024]
    # TensorBoard continues the same run directory.
    assert [p.name for p in (d / "tb").iterdir()] == ["run_1"]
    _no_temp_files(d)


def test_resume_of_one_checkpoint_is_deterministic(runs: dict[str, Path]) -> None:
    a, b = NpzPolicy(runs["resumed"] / T.POLICY), NpzPolicy(runs["copy"] / T.POLICY)
    for (Wa, ba), (Wb, bb) in zip(a.weights, b.weights, strict=True):
        np.testing.assert_array_equal(Wa, Wb)
        np.testing.assert_array_equal(ba, bb)
    snap = NpzPolicy(runs["snapshot"] / T.POLICY)
    assert not np.array_equal(snap.weights[-1][0], a.weights[-1][0])  # it did train on


def test_npz_actions_equal_sb3_masked_actions(runs: dict[str, Path]) -> None:
    d = runs["resumed"]
    model = MaskablePPO.load(d / T.FINAL, device="cpu")
    policy = NpzPolicy(d / T.POLICY)
    assert policy.algo == "maskable_ppo" and policy.output == "logits"
    assert policy.activation == "tanh" and policy.n_actions == 52
    assert policy.obs_dim == model.observation_space.shape[0]
    assert policy.env_kwargs["suite"] == "train"
    assert policy.meta["num_timesteps"] == 4 * ROLLOUT
    with np.load(d / T.POLICY, allow_pickle=False) as f:  # pickle-free
        assert {"W0", "b0", "W1", "b1", "Wout", "bout", "meta_json"} <= set(f.files)
        assert f["W0"].shape == (policy.obs_dim, 32)
    rng = np.random.default_rng(0)
    space = model.observation_space
    obs = rng.uniform(space.low, space.high, size=(200, space.shape[0])).astype(np.float32)
    masks = rng.random((200, 52)) < 0.3
    masks[np.arange(200), rng.integers(52, size=200)] = True
    expected, _ = model.predict(obs, action_masks=masks, deterministic=True)
    np.testing.assert_array_equal(policy.predict(obs, masks), expected)
    # Real observations with their masks, one at a time.
    register_envs()
    from attgym.policies import OBSERVATION_ENV_KWARGS

    kw = {k: v for k, v in policy.env_kwargs.items() if k in OBSERVATION_ENV_KWARGS}
    env = gym.make(ENV_ID_V1, suite="test", suite_size=8, **kw)
    o, info = env.reset(seed=1)
    for _ in range(50):
        a_sb3, _ = model.predict(o, action_masks=info["action_mask"], deterministic=True)
        a_np = policy.predict(o, info["action_mask"])
        assert a_np.shape == () and int(a_np) == int(a_sb3)
        o, _, term, trunc, info = env.step(int(a_np))
        if term or trunc:
            o, info = env.reset()


def test_attgym_mlp_policy_reads_the_export(runs: dict[str, Path]) -> None:
    """The evaluator's reader (attgym.policies) takes the same actions as the reference one."""
    policies = pytest.importorskip("attgym.policies")
    d = runs["resumed"]
    ours = NpzPolicy(d / T.POLICY)
    theirs = policies.MLPPolicy.from_npz(d / T.POLICY)
    assert theirs.env_kwargs.get("mask_visited") is True  # carried to evaluation
    rng = np.random.default_rng(5)
    obs = rng.uniform(-1, 1, size=(200, ours.obs_dim)).astype(np.float32)
    masks = rng.random((200, 52)) < 0.3
    masks[:, 7] = True
    for o, m, a in zip(obs, masks, ours.predict(obs, masks), strict=True):
        assert theirs.act(o, m, None) == int(a)


def test_resume_after_interrupt(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C mid-rollout: exit 130, the last checkpoint stands, resume ends at the budget."""
    budget = 4 * ROLLOUT

    def interrupt(self: T.CheckpointCallback) -> bool:
        if self.model.num_timesteps >= 2 * ROLLOUT + 100:
            raise KeyboardInterrupt
        return True

    with monkeypatch.context() as m:
        m.setattr(T.CheckpointCallback, "_on_step", interrupt)
        assert _train(tmp_path, "-n", str(budget), "--eval-freq", "0") == 130
    state = _state(tmp_path)
    assert state["num_timesteps"] == 2 * ROLLOUT and state["total_timesteps"] == budget
    assert not (tmp_path / T.RUN).exists()
    _no_temp_files(tmp_path)
    args = ["--log-dir", str(tmp_path), "--resume", "--vec", "dummy", "--no-progress", "-v", "0"]
    assert T.main(args) == 0
    assert _state(tmp_path)["num_timesteps"] == budget
    assert json.loads((tmp_path / T.RUN).read_text())["num_timesteps"] == budget


def test_a_run_stopped_before_its_first_checkpoint_resumes_from_the_start(
    tmp_path: Path, runs: dict[str, Path], monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    """Ctrl-C before any checkpoint: ``--resume`` runs it from step 0, to the same weights."""

    def interrupt(self: T.CheckpointCallback) -> bool:
        if self.model.num_timesteps >= 100:
            raise KeyboardInterrupt
        return True

    with monkeypatch.context() as m:
        m.setattr(T.CheckpointCallback, "_on_step", interrupt)
        assert _train(tmp_path, "-n", str(2 * ROLLOUT)) == 130
    err = capsys.readouterr().err
    assert "before the first checkpoint" in err and "--resume" in err, err
    assert not (tmp_path / T.STATE).exists()
    args = ["--log-dir", str(tmp_path), "--resume", "--vec", "dummy", "--no-progress", "-v", "0"]
    assert T.main(args) == 0
    state = _state(tmp_path)
    assert state["num_timesteps"] == 2 * ROLLOUT and state["sessions"] == 1
    ours, uninterrupted = (MaskablePPO.load(d / T.LATEST).policy.state_dict()
                           for d in (tmp_path, runs["snapshot"]))  # fmt: skip
    for name, w in uninterrupted.items():
        assert torch.equal(ours[name], w), name


def test_resume_refuses_inconsistent_or_changed_runs(runs: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="no run"):
        T.main(["--log-dir", str(tmp_path / "none"), "--resume"])
    with pytest.raises(SystemExit, match="already holds a run"):
        T.main(["--log-dir", str(runs["snapshot"]), "-n", "256"])
    with pytest.raises(SystemExit, match="--seed"):
        T.main(["--log-dir", str(runs["snapshot"]), "--resume", "--seed", "3"])
    with pytest.raises(SystemExit, match="--hyperparams"):
        T.main(["--log-dir", str(runs["snapshot"]), "--resume", "--hyperparams", "n_steps:64"])
    broken = tmp_path / "broken"
    shutil.copytree(runs["snapshot"], broken)
    with open(broken / T.LATEST, "ab") as f:
        f.write(b"x")
    with pytest.raises(SystemExit, match="inconsistent"):
        T.main(["--log-dir", str(broken), "--resume", "--vec", "dummy"])


# --------------------------------------------------------------------------- ablations


def test_ppo_noop_ablation_smoke(tmp_path: Path) -> None:
    assert _train(tmp_path, "-n", str(4 * ROLLOUT), algo="ppo") == 0
    run = json.loads((tmp_path / T.RUN).read_text())
    assert run["algo"] == "ppo" and run["num_timesteps"] == 4 * ROLLOUT
    assert run["env_kwargs"]["invalid_action"] == "noop"
    assert run["eval_env_kwargs"]["invalid_action"] == "noop"
    assert run["final_eval"]["invalid_actions"] == 0  # the npz policy is evaluated with masks
    policy = NpzPolicy(tmp_path / T.POLICY)
    assert policy.algo == "ppo" and policy.env_kwargs["invalid_action"] == "noop"
    model = PPO.load(tmp_path / T.FINAL, device="cpu")
    obs = np.random.default_rng(1).uniform(-1, 1, size=(200, policy.obs_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(policy.predict(obs), expected)
    _no_temp_files(tmp_path)


def test_dqn_checkpoint_keeps_the_replay_buffer(tmp_path: Path) -> None:
    dqn = [
        "--algo", "dqn", "--log-dir", str(tmp_path), "--n-envs", "2", "--vec", "dummy",
        "--hyperparams", "buffer_size:2000", "learning_starts:100", "batch_size:32",
        "policy_kwargs:dict(net_arch=[32])", "target_update_interval:100",
        "--env-kwargs", "suite_size:16", "--eval-episodes", "4",
        "--save-freq", "200", "--eval-freq", "0", "--no-progress", "-v", "0",
    ]  # fmt: skip
    assert T.main([*dqn, "-n", "400"]) == 0
    state = _state(tmp_path)
    assert set(state["files"]) == {T.LATEST, T.REPLAY}
    args = ["--log-dir", str(tmp_path), "--resume", "-n", "800", "--vec", "dummy", "-v", "0"]
    assert T.main([*args, "--no-progress"]) == 0
    assert _state(tmp_path)["num_timesteps"] == 800
    model = DQN.load(tmp_path / T.LATEST, device="cpu")
    model.load_replay_buffer(tmp_path / T.REPLAY)
    assert model.replay_buffer is not None and model.replay_buffer.size() == 400  # 800 / 2 envs
    policy = NpzPolicy(tmp_path / T.POLICY)
    assert policy.output == "q_values" and len(policy.weights) == 2
    obs = np.random.default_rng(2).uniform(-1, 1, size=(200, policy.obs_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(policy.predict(obs), expected)
    _no_temp_files(tmp_path)


# --------------------------------------------------------------------------- units


def test_export_relu_and_refusals(tmp_path: Path) -> None:
    register_envs()
    env = gym.make(ENV_ID, suite="test", suite_size=2, invalid_action="noop")
    relu = {"net_arch": [16, 8], "activation_fn": torch.nn.ReLU}
    model = PPO("MlpPolicy", env, policy_kwargs=relu, n_steps=16, batch_size=16, device="cpu")
    path = export_npz(model, tmp_path / "p.npz", env_kwargs={"suite": "test"}, meta={"k": 1})
    policy = NpzPolicy(path)
    n_obs = env.observation_space.shape[0]
    shapes = [W.shape for W, _ in policy.weights]
    assert policy.activation == "relu" and shapes == [(n_obs, 16), (16, 8), (8, 52)]
    assert policy.meta["k"] == 1 and policy.meta["versions"]["torch"]
    obs = np.random.default_rng(3).uniform(-2, 2, size=(200, n_obs)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(policy.predict(obs), expected)
    _no_temp_files(tmp_path)
    with open(tmp_path / "p.npz", "rb") as f:  # no pickled objects in the archive
        assert b"cnumpy" not in f.read()
    elu = {"net_arch": [8], "activation_fn": torch.nn.ELU}
    bad = PPO("MlpPolicy", env, policy_kwargs=elu, n_steps=16, batch_size=16, device="cpu")
    with pytest.raises(ValueError, match="unsupported module ELU"):
        export_npz(bad, tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()


def test_prepare_hyperparams() -> None:
    raw = T.load_hyperparams("maskable_ppo")
    kwargs, settings = T.prepare_hyperparams(raw)
    assert isinstance(kwargs["learning_rate"], LinearSchedule)
    assert kwargs["learning_rate"](1.0) == pytest.approx(3e-4)
    assert kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4)
    assert settings["env_kwargs"]["invalid_action"] == "raise"
    assert settings["policy"] == "MlpPolicy" and settings["normalize"] is None
    assert "n_envs" not in kwargs and "env_kwargs" not in kwargs
    kwargs, settings = T.prepare_hyperparams(
        {"learning_rate": "3e-4", "n_timesteps": "2e4", "policy_kwargs": "dict(net_arch=[8])",
         "n_steps": 64.0, "normalize": "dict(norm_obs=True, norm_reward=False)"}
    )  # fmt: skip
    assert kwargs["learning_rate"] == 3e-4 and kwargs["n_steps"] == 64
    assert isinstance(kwargs["n_steps"], int) and settings["n_timesteps"] == 20_000
    assert kwargs["policy_kwargs"] == {"net_arch": [8]}
    assert settings["normalize"] == {"norm_obs": True, "norm_reward": False}
    with pytest.raises(ValueError, match="policy_kwargs"):
        T.prepare_hyperparams({"policy_kwargs": "__import__('os')"})
    with pytest.raises(ValueError, match="learning_rate"):
        T.prepare_hyperparams({"learning_rate": "fast"})
    assert T.parse_key_values(["a:1", "b:[1, 2]", "c:lin_1e-3", "d:{x: 1}"], "x") == {
        "a": 1, "b": [1, 2], "c": "lin_1e-3", "d": {"x": 1}}  # fmt: skip
    with pytest.raises(ValueError, match="key:value"):
        T.parse_key_values(["novalue"], "--hyperparams")
    for algo in T.ALGOS:
        T.prepare_hyperparams(T.load_hyperparams(algo))


def test_env_wrapper_is_outside_the_monitor() -> None:
    from stable_baselines3.common.monitor import Monitor

    from training.envs import make_env, parse_wrappers

    spec = {"gymnasium.wrappers.ClipReward": {"min_reward": -0.001, "max_reward": 0.001}}
    wrappers = parse_wrappers([spec])
    assert wrappers == [
        ("gymnasium.wrappers.ClipReward", {"min_reward": -0.001, "max_reward": 0.001})
    ]
    env = make_env(ENV_ID, {"suite": "test", "suite_size": 2}, wrappers=wrappers)
    assert type(env).__name__ == "ClipReward" and isinstance(env.env, Monitor)
    env.reset(seed=0)
    total, info = 0.0, {}
    for _ in range(100):
        _, r, term, trunc, info = env.step(env.action_space.sample())
        assert abs(r) <= 0.001
        total += r
        if term or trunc:
            break
    assert abs(info["episode"]["r"]) > abs(total)  # the monitor saw the unclipped reward
    with pytest.raises(ValueError, match="cannot import"):
        parse_wrappers("training.nope.Wrapper")
    _, settings = T.prepare_hyperparams({"env_wrapper": spec})
    assert settings["env_wrapper"] == wrappers


def test_eval_spec() -> None:
    # "val" is the validation suite (its own seeds), never train or test instances
    spec = T.EvalSpec("val", 50, train_size=200)
    assert spec.indices == list(range(50)) and spec.suite_size == 50
    assert spec.suite_name == "val-v1"
    kw = spec.env_kwargs({"suite": "train", "suite_size": 200, "cost": "C1", "index": 3})
    assert kw == {"suite": "val-v1", "suite_size": 50, "cost": "C1"}
    assert T.EvalSpec("val", None, 200).indices == list(range(100))
    assert T.EvalSpec("test", None, 200).indices == list(range(2000))
    assert T.EvalSpec("test-v1", None, 200).indices == list(range(100))
    with pytest.raises(ValueError, match="unknown eval suite"):
        T.EvalSpec("nope", None, 200)


def test_atomic_group_leaves_nothing_on_error(tmp_path: Path) -> None:
    atomic_write_json(tmp_path / "a.json", {"v": 1})
    with pytest.raises(RuntimeError), AtomicGroup() as g:
        g.stage(tmp_path / "a.json").write_text('{"v": 2}')
        g.stage(tmp_path / "b.json").write_text("{}")
        raise RuntimeError("crash while writing")
    assert json.loads((tmp_path / "a.json").read_text()) == {"v": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_progress_shaping_telescopes_to_a_constant_on_success():
    """Potential-based shaping: on an episode that reaches the goal the shaping terms sum
    to k (gamma = 1), so it does not change which successful path is best."""
    import gymnasium as gym

    from training.shaping import ProgressShaping

    base = gym.make("attgym/ConstrainedSlew-v0", suite="train", suite_size=4)
    env = ProgressShaping(base, k=0.7, truncation_penalty=0.0, gamma=1.0)
    for seed in range(4):
        _, info = env.reset(seed=seed)
        inner = env.unwrapped
        i_goal = inner.start_goal_nodes[1]
        shaped = plain = 0.0
        for _ in range(200):
            mask = info["action_mask"]
            tg = inner._inst.targets[inner.node]
            cand = np.flatnonzero(mask)
            a = int(cand[np.argmin(inner._inst.d_goal[tg[cand]])])  # greedy: reaches the goal
            _, r, term, trunc, info = env.step(a)
            shaped += float(r)
            plain += float(info.get("episode_return_check", 0.0)) if term else 0.0
            if term or trunc:
                break
        assert term and inner.node == i_goal
        assert shaped == pytest.approx(plain + 0.7, abs=1e-9)


def test_repeated_override_flags_add_up() -> None:
    """Two --hyperparams (or --env-kwargs) flags: both apply, a later key wins."""
    args = T.parse_args(
        ["--hyperparams", "n_epochs:3", "gamma:0.99", "--env-kwargs", "suite_size:10",
         "--hyperparams", "n_epochs:4", "--env-kwargs", "max_steps:9"]
    )  # fmt: skip
    assert args.hyperparams == ["n_epochs:3", "gamma:0.99", "n_epochs:4"]
    raw, over, env_over = resolve_hyperparams(
        "maskable_ppo", ENV_ID_V1, hyperparams=args.hyperparams, env_kwargs=args.env_kwargs
    )
    assert over == {"n_epochs": 4, "gamma": 0.99} and raw["n_epochs"] == 4
    assert env_over == {"suite_size": 10, "max_steps": 9}
