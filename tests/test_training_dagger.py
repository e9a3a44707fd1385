"""training.dagger: DAgger with the receding-beam expert (tiny settings, ~20 s)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytestmark = pytest.mark.training

pytest.importorskip("sb3_contrib")

from attgym.envs import ENV_ID_V1, register_envs  # noqa: E402
from attgym.policies import RandomPolicy, RecedingBeamPolicy, SlotPolicy, load_policy  # noqa: E402
from training import dagger as D  # noqa: E402
from training.envs import make_env  # noqa: E402

CONF = "training/hyperparams/maskable_ppo_slot.yml"
TINY = [
    "--conf-file", CONF, "--env-kwargs", "suite_size:6",
    "--hyperparams", "policy_kwargs:dict(ctx_width=8, slot_arch=[8, 8], vf_arch=[8])",
    "--first", "3", "--per-round", "2", "--rounds", "1", "--epochs", "2",
    "--val-size", "4", "--workers", "1",
]  # fmt: skip
KW = {
    "suite": "train", "suite_size": 6, "mask_visited": True, "turn_features": True,
    "rollout_features": True, "feasibility_features": True,
}  # fmt: skip


def test_labels_are_the_expert_actions_on_the_students_states():
    register_envs()
    env = make_env(ENV_ID_V1, KW)
    try:
        obs_e, _, acts_e, ok_e, n_e = D.label_episode(
            env, RecedingBeamPolicy(8, with_astar=True), None, 1
        )
        assert n_e == len(acts_e)  # the expert always knew a feasible completion here
        # the expert as its own student: the same episode, label for label
        again = D.label_episode(
            env, RecedingBeamPolicy(8, with_astar=True), RecedingBeamPolicy(8, with_astar=True), 1
        )
        assert ok_e and again[3]
        assert again[2] == acts_e
        assert np.array_equal(np.stack(again[0]), np.stack(obs_e))
        # a random student goes elsewhere; every label is a valid action of its state
        obs_r, masks_r, acts_r, _, n_r = D.label_episode(
            env, RecedingBeamPolicy(8, with_astar=True), RandomPolicy(3), 1
        )
        assert all(m[a] for m, a in zip(masks_r, acts_r, strict=True))
        assert n_r >= len(acts_r)
        assert len(obs_r) != len(obs_e) or not np.array_equal(np.stack(obs_r), np.stack(obs_e))
    finally:
        env.close()


def test_rounds_files_resume_and_refusals(tmp_path, capsys):
    log = tmp_path / "dg"
    assert D.main([*TINY, "--log-dir", str(log)]) == 0
    rec = json.loads((log / D.RECORD).read_text())
    assert [r["round"] for r in rec["rounds"]] == [0, 1]
    assert rec["rounds"][0]["student"] is None
    assert rec["rounds"][1]["student"].endswith("round_0.npz")
    with np.load(log / "samples_1.npz") as f:
        assert set(np.unique(f["instance"]).tolist()) <= {3, 4}
        assert f["obs"].shape[0] == f["actions"].shape[0] == rec["rounds"][1]["samples"]
        assert f["masks"][np.arange(f["actions"].size), f["actions"]].all()
    assert rec["rounds"][1]["samples_total"] == sum(r["samples"] for r in rec["rounds"])
    for r in rec["rounds"]:
        assert 0.0 <= r["val"]["success"] <= 1.0
    for r in rec["rounds"]:
        assert r["env_steps_total"] >= r["samples_total"]
        ckpt = log / "eval" / "policies" / f"policy_{r['env_steps_total']}.npz"
        assert ckpt.read_bytes() == (log / f"round_{r['round']}.npz").read_bytes()
    pol = load_policy(str(log / D.POLICY))
    assert isinstance(pol, SlotPolicy)
    sel = rec["selected_round"]
    assert (log / D.POLICY).read_bytes() == (log / f"round_{sel}.npz").read_bytes()
    # a rerun with the same settings has nothing left to do
    before = (log / "samples_0.npz").stat().st_mtime_ns
    assert D.main([*TINY, "--log-dir", str(log)]) == 0
    assert json.loads((log / D.RECORD).read_text())["rounds"] == rec["rounds"]
    assert (log / "samples_0.npz").stat().st_mtime_ns == before
    # other settings in the same folder are refused
    with pytest.raises(SystemExit, match="other settings"):
        D.main([*TINY, "--epochs", "3", "--log-dir", str(log)])
    with pytest.raises(SystemExit, match="suite_size"):
        D.main([*TINY, "--rounds", "5", "--log-dir", str(tmp_path / "big")])


@pytest.mark.parametrize(
    "bad",
    [["--first", "0"], ["--rounds", "-1"], ["--lr", "0"], ["--val-fraction", "1"],
     ["--val-suite", "test"]],
)  # fmt: skip
def test_bad_arguments(bad):
    with pytest.raises(SystemExit):
        D.parse_args(bad)
