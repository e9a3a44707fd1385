"""Tests of behaviour-cloning pretraining (``training/pretrain.py``) and ``train.py --init-from``.

Skipped when sb3-contrib is not installed. Tiny settings (12 training instances, a 32-unit
net, 3 epochs, DummyVecEnv) keep the module to about half a minute on two cores.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.training

pytest.importorskip("sb3_contrib")

import torch  # noqa: E402
from sb3_contrib import MaskablePPO  # noqa: E402

from attgym.envs import ENV_ID, ENV_ID_V1  # noqa: E402
from attgym.io import is_temp_name, sha256_file  # noqa: E402
from attgym.planning import PlanningError  # noqa: E402
from attgym.policies import AStarPolicy, MLPPolicy  # noqa: E402
from training import imitation as IM  # noqa: E402
from training import pretrain as P  # noqa: E402
from training import train as T  # noqa: E402

N_SUITE = 12
NET = "policy_kwargs:dict(net_arch=[32])"
PRETRAIN = [
    "--env-kwargs", f"suite_size:{N_SUITE}", "--hyperparams", NET,
    "--epochs", "3", "--batch-size", "16", "--val-fraction", "0.25", "--no-progress",
]  # fmt: skip
TINY_TRAIN = [
    "--n-envs", "2", "--vec", "dummy",
    "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:2", NET,
    "--env-kwargs", "suite_size:16", "--eval-episodes", "4",
    "--save-freq", "256", "--eval-freq", "0", "--no-progress", "--no-tensorboard", "-v", "0",
]  # fmt: skip


def _record(d: Path) -> dict:
    return json.loads((d / P.RECORD).read_text())


def _state_dict(path: Path) -> dict[str, torch.Tensor]:
    return MaskablePPO.load(path, device="cpu").policy.state_dict()


def _no_temp_files(d: Path) -> None:
    temps = [p for p in d.rglob("*") if is_temp_name(p.name)]
    assert not temps, f"temporary files left: {temps}"


@pytest.fixture(scope="module")
def pre(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One pretraining run (demos by a pool of 2), and a rerun on a copy of its demos."""
    base = tmp_path_factory.mktemp("pretrain")
    first, again = base / "first", base / "again"
    assert P.main([*PRETRAIN, "--log-dir", str(first), "--workers", "2"]) == 0
    again.mkdir()
    for name in (P.DEMOS, P.DEMOS_META):
        shutil.copy(first / name, again / name)
    assert P.main([*PRETRAIN, "--log-dir", str(again), "--workers", "1"]) == 0
    return {"first": first, "again": again}


def _demos_split(d: Path) -> tuple[IM.Demos, np.ndarray]:
    demos = IM.Demos.load(d / P.DEMOS)
    lo, _ = _record(d)["val_instances"]
    return demos, demos.instance < lo


# --------------------------------------------------------------------------- pretraining


def test_pretrain_writes_its_files(pre: dict[str, Path]) -> None:
    d = pre["first"]
    for name in (P.DEMOS, P.DEMOS_META, P.PRETRAINED, P.PRETRAINED_POLICY, P.RECORD):
        assert (d / name).is_file(), name
    rec = _record(d)
    assert rec["seed"] == 0 and rec["algo"] == "maskable_ppo"
    assert rec["env_kwargs"]["suite_size"] == N_SUITE and rec["env_kwargs"]["mask_visited"]
    assert rec["suite"] == {"name": "train", "size": N_SUITE}
    assert rec["expert"]["cost"] == rec["env_kwargs"]["cost"]
    assert rec["n_instances"] + rec["skipped"]["count"] == N_SUITE
    assert rec["val_instances"] == [N_SUITE - 3, N_SUITE]  # 0.25 of 12
    demos, is_train = _demos_split(d)
    assert rec["n_samples"] == {"train": int(is_train.sum()), "val": int((~is_train).sum())}
    assert [e["epoch"] for e in rec["epochs"]] == [0, 1, 2, 3]
    assert 1 <= rec["chosen_epoch"] <= 3 and rec["training"]["selection"] == "val_loss"
    val_losses = [e["val"]["loss"] for e in rec["epochs"][1:]]
    assert rec["epochs"][rec["chosen_epoch"]]["val"]["loss"] == min(val_losses)
    assert rec["demos"]["reused"] is False and rec["versions"]["torch"]
    assert rec["files"][P.DEMOS]["sha256"] == sha256_file(d / P.DEMOS)
    assert demos.obs.dtype == np.float32 and demos.masks.dtype == bool
    assert demos.masks[np.arange(len(demos.actions)), demos.actions].all()  # A* acts validly
    _no_temp_files(d)


def test_cloned_policy_beats_the_masked_uniform_baseline(pre: dict[str, Path]) -> None:
    d = pre["first"]
    demos, is_train = _demos_split(d)
    model = MaskablePPO.load(d / P.PRETRAINED, device="cpu")
    pred, _ = model.predict(demos.obs, action_masks=demos.masks, deterministic=True)
    hits = pred == demos.actions
    uniform = float(np.mean(1.0 / demos.masks[is_train].sum(axis=1)))
    assert uniform == pytest.approx(_record(d)["uniform_accuracy"]["train"])
    assert hits[is_train].mean() > uniform + 0.1
    rec = _record(d)
    best = rec["epochs"][rec["chosen_epoch"]]
    assert best["train"]["accuracy"] == pytest.approx(hits[is_train].mean())
    assert best["val"]["accuracy"] == pytest.approx(hits[~is_train].mean())


def test_npz_export_takes_the_torch_policy_actions(pre: dict[str, Path]) -> None:
    d = pre["first"]
    demos = IM.Demos.load(d / P.DEMOS)
    model = MaskablePPO.load(d / P.PRETRAINED, device="cpu")
    policy = MLPPolicy.from_npz(d / P.PRETRAINED_POLICY)
    assert policy.env_kwargs.get("mask_visited") is True
    expected, _ = model.predict(demos.obs, action_masks=demos.masks, deterministic=True)
    got = [policy.act(o, m, None) for o, m in zip(demos.obs, demos.masks, strict=True)]
    np.testing.assert_array_equal(got, expected)


def test_rerun_reuses_the_demos_and_gives_the_same_weights(pre: dict[str, Path]) -> None:
    a, b = pre["first"], pre["again"]
    assert _record(b)["demos"]["reused"] is True
    assert sha256_file(a / P.DEMOS) == sha256_file(b / P.DEMOS)
    sa, sb = _state_dict(a / P.PRETRAINED), _state_dict(b / P.PRETRAINED)
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k
    assert _record(a)["epochs"] == _record(b)["epochs"]


def test_demo_cache_is_keyed_by_the_settings(pre: dict[str, Path]) -> None:
    d = pre["first"]
    kwargs = _record(d)["env_kwargs"]
    spec = IM.DemoSpec(ENV_ID_V1, kwargs, [tuple(w) for w in _record(d)["env_wrapper"]])
    assert IM.cached_demos(d, spec.key()) is not None
    assert IM.cached_demos(d, IM.DemoSpec(ENV_ID, kwargs, spec.wrappers).key()) is None  # v0
    for other in ({**kwargs, "turn_features": False}, {**kwargs, "cost": "C0"}):
        assert IM.cached_demos(d, IM.DemoSpec(ENV_ID_V1, other).key()) is None


def test_failed_instances_are_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    solve = AStarPolicy.solve

    def flaky(self: AStarPolicy, scenario: object) -> object:
        calls["n"] += 1
        if calls["n"] == 2:
            raise PlanningError("no path (test)")
        return solve(self, scenario)

    monkeypatch.setattr(AStarPolicy, "solve", flaky)
    spec = IM.DemoSpec(ENV_ID, {"suite": "train", "suite_size": 3, "mask_visited": True})
    demos = IM.collect_demonstrations(spec, workers=1)
    assert demos.skipped == [{"index": 1, "reason": "PlanningError: no path (test)"}]
    assert demos.n_instances == 2 and set(demos.instance.tolist()) == {0, 2}


def test_rollout_feasible_expert_demonstrates_the_hint() -> None:
    """``--expert rollout-feasible``: every demonstrated action is the hint's, all feasible."""
    from attgym.envs import ENV_ID_V1
    from attgym.envs.constrained_slew import observation_layout

    kw = {
        "suite": "train",
        "suite_size": 6,
        "mask_visited": True,
        "rollout_features": True,
        "feasibility_features": True,
    }
    spec = IM.DemoSpec(ENV_ID_V1, kw, expert_name="rollout-feasible")
    assert spec.key()["expert"] == {"policy": "FeasibleRolloutPolicy"}
    assert spec.key() != IM.DemoSpec(ENV_ID_V1, kw).key()  # the A* demos are another cache
    demos = IM.collect_demonstrations(spec, workers=1)
    lay = observation_layout(8, False, True, True)
    hint = demos.obs[:, lay["slot_rollout_feasible_best"]] > 0.5
    rank = demos.obs[:, lay["slot_rollout_rank"]]
    rows = np.arange(len(demos.actions))
    assert demos.masks[rows, demos.actions].all()
    marked = hint.any(axis=1)
    assert marked.mean() > 0.9  # the hint is there on nearly every step
    assert hint[rows[marked], demos.actions[marked]].all()
    chosen = rank[rows, demos.actions]
    least = np.where(hint & demos.masks, rank, np.inf).min(axis=1)
    np.testing.assert_array_equal(chosen[marked], least[marked])
    for s in demos.skipped:  # only infeasible or failed episodes are left out
        assert "feasible" in s["reason"] or "goal" in s["reason"]


def test_rollout_feasible_expert_needs_the_hint() -> None:
    from attgym.envs import ENV_ID_V1

    kw = {"suite": "train", "suite_size": 2, "rollout_features": True}
    with pytest.raises(ValueError, match="feasibility_features"):
        IM.DemoSpec(ENV_ID_V1, kw, expert_name="rollout-feasible").check()
    with pytest.raises(ValueError, match="feasibility_features"):
        IM.DemoSpec(ENV_ID, {**kw, "feasibility_features": True}, [], "rollout-feasible").check()
    with pytest.raises(ValueError, match="expert 'nobody'"):
        IM.DemoSpec(ENV_ID, kw, [], "nobody").check()


def test_returns_to_go() -> None:
    r = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    inst = np.array([0, 0, 0, 7, 7])
    np.testing.assert_allclose(
        IM.returns_to_go(r, inst, 0.5), [1 + 0.5 * (2 + 0.5 * 3), 2 + 1.5, 3, 4 + 2.5, 5]
    )


def test_refusals(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="metric"):
        P.main([*PRETRAIN, "--log-dir", str(tmp_path), "--env-kwargs", "cost:metric"])
    with pytest.raises(SystemExit):
        P.main(["--algo", "ppo"])
    assert not (tmp_path / P.DEMOS).exists()


# --------------------------------------------------------------------------- train --init-from


def test_train_init_from_starts_at_the_pretrained_weights(
    pre: dict[str, Path], tmp_path: Path
) -> None:
    src = pre["first"] / P.PRETRAINED
    run = tmp_path / "run"
    argv = ["--log-dir", str(run), "--init-from", str(src), *TINY_TRAIN, "-n", "256"]
    session = T._Session(T.parse_args(argv), argv)
    try:
        session.build()
        pretrained, built = _state_dict(src), session.model.policy.state_dict()
        assert pretrained.keys() == built.keys()
        for k in pretrained:
            assert torch.equal(pretrained[k], built[k]), k
        assert session.learn()
        session.finish(argv)
    finally:
        session.close()
    digest = T._sha256(src)
    for name in (T.CONFIG, T.RUN):
        assert json.loads((run / name).read_text())["init_from"] == {
            "path": str(src.resolve()),
            "sha256": digest,
        }
    resume = ["--log-dir", str(run), "--resume", "-n", "512", "--vec", "dummy"]
    assert T.main([*resume, "--no-progress", "-v", "0"]) == 0
    assert json.loads((run / T.STATE).read_text())["num_timesteps"] == 512
    with pytest.raises(SystemExit, match="cannot be combined with --resume"):
        T.main([*resume, "--init-from", str(src)])


def test_train_init_from_refuses_another_network(pre: dict[str, Path], tmp_path: Path) -> None:
    src = pre["first"] / P.PRETRAINED
    run = tmp_path / "run"
    small = [*TINY_TRAIN, "--hyperparams", "policy_kwargs:dict(net_arch=[16])"]
    with pytest.raises(SystemExit, match=r"policy_net\.0\.weight: file \(32, \d+\), run \(16,"):
        T.main(["--log-dir", str(run), "--init-from", str(src), *small, "-n", "256"])
    assert not (run / T.CONFIG).exists()  # a failed start leaves no run behind
    other_obs = [*TINY_TRAIN, "--env-kwargs", "suite_size:16", "turn_features:false"]
    with pytest.raises(SystemExit, match="observation space shape"):
        T.main(["--log-dir", str(run), "--init-from", str(src), *other_obs, "-n", "256"])
    relu = [
        *TINY_TRAIN,
        "--hyperparams",
        "policy_kwargs:dict(net_arch=[32], activation_fn=nn.ReLU)",
    ]
    with pytest.raises(SystemExit, match=r"activation .*Tanh.*ReLU"):
        T.main(["--log-dir", str(run), "--init-from", str(src), *relu, "-n", "256"])
    with pytest.raises(SystemExit, match="maskable_ppo only"):
        T.main(["--log-dir", str(run), "--init-from", str(src), "--algo", "ppo"])
    not_zip = tmp_path / "x.zip"
    not_zip.write_bytes(b"not a zip")
    model = MaskablePPO.load(src, device="cpu")
    with pytest.raises(ValueError, match="not a zip file"):
        T.load_policy_weights(model, not_zip)


@pytest.mark.parametrize(("name", "method"), [("beam", "beam"), ("best-known", "best")])
def test_search_experts_demonstrate_their_plans(name: str, method: str) -> None:
    """``--expert beam|best-known``: the demonstrated path is the planner's, node for node."""
    from attgym.envs import ENV_ID_V1
    from attgym.planning import plan
    from attgym.scenarios import get_suite

    kw = {"suite": "train", "suite_size": 3, "mask_visited": True, "cost": "C1"}
    spec = IM.DemoSpec(ENV_ID_V1, kw, expert_name=name)
    assert spec.key()["expert"]["method"] == method
    assert spec.key() != IM.DemoSpec(ENV_ID_V1, kw).key()
    expert = spec.expert()
    assert isinstance(expert, AStarPolicy) and expert.method == method
    demos = IM.collect_demonstrations(spec, workers=1)
    suite = get_suite("train", 3)
    done = sorted(set(demos.instance.tolist()))
    assert done, "no demonstration"
    for i in done:
        n_steps = int(np.count_nonzero(demos.instance == i))
        assert n_steps == len(plan(suite[i], method=method, cost="C1").node_path) - 1


def test_one_demonstrations_file_for_pretraining_and_dagger(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 5
    base = dict(
        obs=rng.normal(size=(n, 7)).astype(np.float32),
        actions=np.arange(n, dtype=np.int64),
        masks=rng.random((n, 52)) < 0.5,
        instance=np.array([0, 0, 1, 1, 1], dtype=np.int64),
    )
    expert = IM.Demos(**base, reward=np.linspace(0, 1, n), skipped=[{"index": 2, "reason": "x"}])
    labels = IM.Demos(**base)  # DAgger's: no rewards, no skipped instances
    for demos, keys in (
        (expert, [*base, "reward", "skipped_index", "skipped_reason"]),
        (labels, list(base)),
    ):
        path = demos.save(tmp_path / "d.npz")
        with np.load(path, allow_pickle=False) as f:
            assert f.files == keys
        back = IM.Demos.load(path)
        for k, v in demos.arrays().items():
            np.testing.assert_array_equal(back.arrays()[k], v)
        assert back.skipped == demos.skipped and (back.reward is None) == (demos.reward is None)
        _no_temp_files(tmp_path)
    both = IM.Demos.concatenate([expert, labels])
    assert len(both) == 2 * n and both.reward is None and both.skipped is None
    assert IM.Demos.concatenate([expert, expert]).skipped == expert.skipped * 2
    np.savez(tmp_path / "bad.npz", obs=base["obs"], actions=base["actions"][:3])
    with pytest.raises(ValueError, match=r"bad\.npz: no \['masks', 'instance'\]"):
        IM.Demos.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_ends_pretraining_with_one_line(tmp_path: Path, workers: int) -> None:
    """A Ctrl-C during the demonstrations ends the command (numba would lose it)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "training.pretrain", "--log-dir", str(run), "--no-progress"]
    cmd += ["--env-kwargs", "suite_size:3000", "--workers", str(workers)]
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not run.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)  # the run folder exists: start-up is over, the experts play
    time.sleep(2.0)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=120)  # a bound, not a speed
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("python -m training.pretrain: interrupted; ")
