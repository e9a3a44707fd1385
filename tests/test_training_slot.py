"""training.slot_policy: the action-scoring policy as an SB3 policy, and its export."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import torch
from sb3_contrib import MaskablePPO

from attgym.envs import ENV_ID_V1
from attgym.policies import SlotPolicy, load_policy
from training.batched import BatchedVecEnv
from training.export import export_npz
from training.slot_policy import SlotActorCriticPolicy, SlotScorer
from training.utils import build_model

KW = {
    "suite": "train",
    "suite_size": 8,
    "mask_visited": True,
    "turn_features": True,
    "rollout_features": True,
    "feasibility_features": True,
}


@pytest.fixture(scope="module")
def trained() -> tuple[MaskablePPO, BatchedVecEnv]:
    venv = BatchedVecEnv(ENV_ID_V1, KW, 4)
    algo_kwargs = {"n_steps": 16, "batch_size": 32, "n_epochs": 1}
    model = build_model("maskable_ppo", venv, "SlotPolicy", algo_kwargs, seed=0, env_kwargs=KW)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(64)
    after = model.policy.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before), "nothing was trained"
    return model, venv


def test_the_actor_shares_its_weights_over_the_slots(trained):
    model, _ = trained
    pol = model.policy
    assert isinstance(pol, SlotActorCriticPolicy) and isinstance(pol.mlp_extractor, SlotScorer)
    assert isinstance(pol.action_net, torch.nn.Identity)
    n_actor = sum(
        p.numel()
        for m in (pol.mlp_extractor.ctx, pol.mlp_extractor.l1, pol.mlp_extractor.l2,
                  pol.mlp_extractor.out)
        for p in m.parameters()
    )  # fmt: skip
    assert n_actor < 12_000  # no per-slot output weights (the MLP actor's head alone: 3,380)
    # swapping two slots' features and descriptions swaps their scores
    obs = torch.as_tensor(trained[1].reset())
    lay = pol.mlp_extractor
    i, j = 3, 30
    idx_i, idx_j = lay.slot_idx[i], lay.slot_idx[j]
    swapped = obs.clone()
    swapped[:, idx_i], swapped[:, idx_j] = obs[:, idx_j], obs[:, idx_i]
    dirs = lay.dirs.clone()
    with torch.no_grad():
        a = lay.forward_actor(obs)
        lay.dirs[[i, j]] = dirs[[j, i]]
        try:
            b = lay.forward_actor(swapped)
        finally:
            lay.dirs.copy_(dirs)
    assert torch.allclose(a[:, i], b[:, j], atol=1e-6)
    assert torch.allclose(a[:, j], b[:, i], atol=1e-6)
    others = [s for s in range(52) if s not in (i, j)]
    assert torch.allclose(a[:, others], b[:, others], atol=1e-6)


def test_masked_actions_are_never_taken(trained):
    model, venv = trained
    obs = venv.reset()
    for _ in range(10):
        masks = venv.action_masks()
        a, _ = model.predict(obs, action_masks=masks, deterministic=False)
        assert masks[np.arange(len(a)), a].all()
        obs, _, _, _ = venv.step(a)


def test_export_weights_only_equals_the_torch_policy(trained, tmp_path):
    model, venv = trained
    path = export_npz(model, tmp_path / "policy.npz", env_id=ENV_ID_V1, env_kwargs=KW)
    with np.load(path, allow_pickle=False) as z:
        assert str(z["format"]) == "attgym-slot-policy"
        assert json.loads(str(z["meta_json"]))["policy_class"] == "SlotActorCriticPolicy"
    pol = load_policy(str(path))
    assert isinstance(pol, SlotPolicy) and pol.env_id == ENV_ID_V1
    obs = venv.reset()
    for _ in range(6):
        masks = venv.action_masks()
        with torch.no_grad():
            s_torch = model.policy.mlp_extractor.forward_actor(torch.as_tensor(obs)).numpy()
        s_np = pol.scores(obs)
        assert np.allclose(s_np, s_torch, atol=1e-5)
        a_torch, _ = model.predict(obs, action_masks=masks, deterministic=True)
        np.testing.assert_array_equal(pol.act_batch(obs, masks), a_torch)
        obs, _, _, _ = venv.step(a_torch)


def test_save_and_load_the_sb3_model(trained, tmp_path):
    model, venv = trained
    model.save(tmp_path / "m.zip")
    again = MaskablePPO.load(tmp_path / "m.zip", device="cpu")
    obs = venv.reset()
    masks = venv.action_masks()
    a1, _ = model.predict(obs, action_masks=masks, deterministic=True)
    a2, _ = again.predict(obs, action_masks=masks, deterministic=True)
    np.testing.assert_array_equal(a1, a2)


def test_slot_policy_needs_maskable_ppo_and_its_observation():
    venv = BatchedVecEnv(ENV_ID_V1, KW, 2)
    with pytest.raises(ValueError, match="maskable_ppo"):
        build_model("ppo", venv, "SlotPolicy", {}, seed=0, env_kwargs=KW)
    with pytest.raises(ValueError, match="give 149 entries, the environment 541"):
        build_model(
            "maskable_ppo", venv, "SlotPolicy",
            {"policy_kwargs": {"observation": {"max_cones": 0}}}, seed=0,
        )  # fmt: skip


def test_train_cli_runs_the_slot_policy_end_to_end(tmp_path):
    """``policy: SlotPolicy`` through ``python -m training.train``: checkpoints, final eval."""
    from training import train as T

    args = [
        "--algo", "maskable_ppo", "--env", ENV_ID_V1, "--log-dir", str(tmp_path), "-n", "128",
        "--conf-file", "training/hyperparams/maskable_ppo_slot.yml", "--n-envs", "4",
        "--hyperparams", "n_steps:32", "batch_size:64", "n_epochs:1", "env_wrapper:null",
        "--env-kwargs", "suite_size:6", "--eval-suite", "val", "--eval-episodes", "3",
        "--save-freq", "128", "--eval-freq", "64", "--no-progress", "--no-tensorboard", "-v", "0",
    ]  # fmt: skip
    assert T.main(args) == 0
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["final_eval"]["n_episodes"] == 3 and record["final_eval"]["use_masks"]
    assert isinstance(load_policy(str(tmp_path / "policy.npz")), SlotPolicy)
    ckpts = sorted((tmp_path / "eval" / "policies").glob("policy_*.npz"))
    assert [p.name for p in ckpts] == ["policy_000000064.npz", "policy_000000128.npz"]


def test_slot_policy_on_v2_reads_each_links_margin(tmp_path):
    """On ``-v2`` the env's defaults (turn and link-margin blocks) reach the network and the
    export, though the block's ``env_kwargs`` do not name them."""
    from attgym.envs import ENV_ID_V2
    from attgym.envs.observation import observation_layout

    kw = {"suite": "train", "suite_size": 4}
    venv = BatchedVecEnv(ENV_ID_V2, kw, 2)
    model = build_model(
        "maskable_ppo", venv, "SlotPolicy", {"n_steps": 8, "batch_size": 16, "n_epochs": 1},
        seed=0, env_kwargs=kw,
    )  # fmt: skip
    scorer = model.policy.mlp_extractor
    lay = observation_layout(8, True, False, False, True)
    assert scorer.slot_idx.shape == (52, 4)
    np.testing.assert_array_equal(
        scorer.slot_idx[:, 3].numpy(),
        np.arange(lay["slot_link_margin"].start, lay["slot_link_margin"].stop),
    )
    model.learn(16)
    path = export_npz(model, tmp_path / "p.npz", env_id=ENV_ID_V2, env_kwargs=kw)
    pol = load_policy(str(path))
    assert pol.env_kwargs["link_margin_features"] and pol.env_kwargs["turn_features"]
    obs = venv.reset()
    with torch.no_grad():
        s_torch = scorer.forward_actor(torch.as_tensor(obs)).numpy()
    assert np.allclose(pol.scores(obs), s_torch, atol=1e-5)
    # the margin block moves the scores: the network reads it
    obs2 = obs.copy()
    obs2[:, lay["slot_link_margin"]] = -obs2[:, lay["slot_link_margin"]] - 0.5
    assert not np.allclose(pol.scores(obs2), pol.scores(obs))
