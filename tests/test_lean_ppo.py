"""training.lean_ppo: the lean MaskablePPO gives sb3-contrib's results bit for bit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import VecMonitor

from attgym.envs import ENV_ID_V1
from training.batched import BatchedVecEnv
from training.lean_ppo import LeanMaskablePPO, _MaskedLogSumExp, _Masks
from training.prior_policy import PriorActorCriticPolicy, with_observation
from training.utils import ALGOS, prepare_hyperparams, resolve_hyperparams

DEFAULT_OBS = ["turn_features:False", "rollout_features:False", "feasibility_features:False"]


def _settings(features: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The YAML's v1 block with this observation, made small enough for a test."""
    raw, _, _ = resolve_hyperparams(
        "maskable_ppo", ENV_ID_V1, env_kwargs=[*features, "suite_size:24", "max_steps:6"]
    )
    kwargs, st = prepare_hyperparams(raw)
    # a constant rate, so that every update moves the weights; 3 minibatches an epoch
    kwargs.update(n_steps=12, batch_size=64, n_epochs=3, learning_rate=3e-4)
    return kwargs, st


def _learn(
    cls: type[MaskablePPO], kwargs: dict[str, Any], st: dict[str, Any], policy: Any = "MlpPolicy"
) -> MaskablePPO:
    venv = VecMonitor(BatchedVecEnv(ENV_ID_V1, st["env_kwargs"], 16))
    model = cls(policy, venv, seed=3, device="cpu", **kwargs)
    model.learn(4 * 16 * int(kwargs["n_steps"]))
    return model


def _assert_same(a: MaskablePPO, b: MaskablePPO) -> None:
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k
    oa, ob = a.policy.optimizer.state_dict()["state"], b.policy.optimizer.state_dict()["state"]
    assert oa.keys() == ob.keys()
    for i in oa:
        for k in oa[i]:
            assert torch.equal(oa[i][k], ob[i][k]), (i, k)
    for name in ("observations", "actions", "rewards", "advantages", "returns", "action_masks"):
        assert np.array_equal(getattr(a.rollout_buffer, name), getattr(b.rollout_buffer, name))
    assert a.num_timesteps == b.num_timesteps and a._n_updates == b._n_updates
    episodes = [[(e["r"], e["l"]) for e in m.ep_info_buffer] for m in (a, b)]  # not "t"
    assert episodes[0] == episodes[1] and episodes[0]
    la, lb = a.logger.name_to_value, b.logger.name_to_value
    assert la.keys() == lb.keys()
    for k in la:
        assert float(la[k]) == float(lb[k]) or (np.isnan(la[k]) and np.isnan(lb[k])), k


@pytest.mark.parametrize("features", [DEFAULT_OBS, []], ids=["default-obs", "shipped-obs"])
def test_lean_updates_equal_sb3_contrib_bit_for_bit(features: list[str]) -> None:
    kwargs, st = _settings(features)
    ref = _learn(MaskablePPO, kwargs, st)
    truncations = []
    original = LeanMaskablePPO._value

    def value(self: LeanMaskablePPO, obs: np.ndarray) -> torch.Tensor:
        truncations.append(1)
        return original(self, obs)

    LeanMaskablePPO._value = value  # type: ignore[method-assign]
    try:
        lean = _learn(LeanMaskablePPO, kwargs, st)
    finally:
        LeanMaskablePPO._value = original  # type: ignore[method-assign]
    assert lean._lean()
    assert truncations  # the time-limit bootstrap ran
    _assert_same(ref, lean)
    # and the updates moved the weights: the comparison is not of two untouched networks
    init = LeanMaskablePPO("MlpPolicy", lean.env, seed=3, device="cpu", **kwargs)
    moved = [
        not torch.equal(v, lean.policy.state_dict()[k]) for k, v in init.policy.state_dict().items()
    ]
    assert all(moved)


def test_the_prior_policy_runs_lean_and_equals_sb3_contrib_bit_for_bit() -> None:
    kwargs, st = _settings([])  # the shipped observation: turn features on
    init = [-3.0, 0.5, -0.25]
    prior = {"prior_blocks": ["slot_progress", "slot_turn", "slot_goal_turn"], "prior_init": init}
    kwargs["policy_kwargs"] = with_observation(
        {**kwargs["policy_kwargs"], **prior}, st["env_kwargs"]
    )
    ref = _learn(MaskablePPO, kwargs, st, PriorActorCriticPolicy)
    lean = _learn(LeanMaskablePPO, kwargs, st, PriorActorCriticPolicy)
    assert isinstance(lean.policy, PriorActorCriticPolicy) and lean._lean()
    # the prior's weights are in the one parameter group, so in the compared Adam state
    params = lean.policy.optimizer.param_groups[0]["params"]
    assert any(q is lean.policy.prior_weights for q in params)
    _assert_same(ref, lean)  # state dicts (prior_weights, prior_index), Adam state, rollouts
    w = lean.policy.prior_weights.detach()
    assert not torch.equal(w, torch.tensor(init))  # the updates moved the prior
    assert torch.equal(w, ref.policy.prior_weights.detach())


def test_early_stop_on_target_kl_is_the_same() -> None:
    kwargs, st = _settings(DEFAULT_OBS)
    kwargs.update(target_kl=1e-6, learning_rate=3e-3)
    ref, lean = _learn(MaskablePPO, kwargs, st), _learn(LeanMaskablePPO, kwargs, st)
    assert lean._lean()
    assert ref._n_updates < 4 * kwargs["n_epochs"]  # the early stop happened
    _assert_same(ref, lean)


@pytest.mark.parametrize(
    "change",
    [
        {"policy_kwargs": {"net_arch": [32], "optimizer_kwargs": {"fused": False}}},
        {"clip_range_vf": 0.2},
    ],
    ids=["unfused-adam", "value-clipping"],
)
def test_other_configurations_run_sb3_contribs_code(change: dict[str, Any]) -> None:
    kwargs, st = _settings(DEFAULT_OBS)
    kwargs.update(change)
    ref, lean = _learn(MaskablePPO, kwargs, st), _learn(LeanMaskablePPO, kwargs, st)
    assert not lean._lean()
    _assert_same(ref, lean)


def test_training_uses_it_and_its_models_load_in_sb3_contrib(tmp_path: Path) -> None:
    assert ALGOS["maskable_ppo"] is LeanMaskablePPO
    kwargs, st = _settings(DEFAULT_OBS)
    lean = _learn(LeanMaskablePPO, kwargs, st)
    lean.save(tmp_path / "m.zip")
    plain = MaskablePPO.load(tmp_path / "m.zip", device="cpu")
    obs = lean.rollout_buffer.observations[:32]
    masks = lean.rollout_buffer.action_masks[:32].astype(bool)
    a, _ = lean.predict(obs, action_masks=masks, deterministic=True)
    b, _ = plain.predict(obs, action_masks=masks, deterministic=True)
    assert np.array_equal(a, b)
    for k, v in lean.policy.state_dict().items():
        assert torch.equal(v, plain.policy.state_dict()[k])


def test_a_frozen_parameter_takes_torchs_own_step() -> None:
    kwargs, st = _settings(DEFAULT_OBS)
    models = []
    for cls in (MaskablePPO, LeanMaskablePPO):
        venv = VecMonitor(BatchedVecEnv(ENV_ID_V1, st["env_kwargs"], 16))
        model = cls("MlpPolicy", venv, seed=3, device="cpu", **kwargs)
        model.policy.value_net.bias.requires_grad_(False)
        model.learn(3 * 16 * int(kwargs["n_steps"]))
        models.append(model)
    assert models[1]._lean()
    _assert_same(*models)


@pytest.mark.parametrize("valid_per_row", [1, 7, 52])
def test_masked_logsumexp_is_torchs_bit_for_bit(valid_per_row: int) -> None:
    g = torch.Generator().manual_seed(valid_per_row)
    raw = 4 * torch.randn(64, 52, generator=g)
    order = torch.rand(64, 52, generator=g).argsort(dim=-1)
    masks = order < valid_per_row  # each row: valid_per_row valid actions
    first = raw - raw.logsumexp(dim=-1, keepdim=True)
    m = _Masks.of(masks)
    x = (first * m.valid + m.fill).requires_grad_()
    ref = torch.where(masks, first, torch.tensor(-1e8)).requires_grad_()
    assert torch.equal(x, ref)
    w = torch.randn(64, 1, generator=g)
    out, want = _MaskedLogSumExp.apply(x, m.valid), ref.logsumexp(dim=-1, keepdim=True)
    assert torch.equal(out, want)
    (out * w).sum().backward()
    (want * w).sum().backward()
    assert torch.equal(x.grad[masks], ref.grad[masks])
    assert not x.grad[~masks].any()


def test_a_row_without_valid_actions_takes_torchs_logsumexp() -> None:
    masks = torch.ones(4, 52, dtype=torch.bool)
    masks[2] = False
    m = _Masks.of(masks)
    assert not m.complete and _Masks.of(masks[:2]).complete
    model = LeanMaskablePPO.__new__(LeanMaskablePPO)
    model.action_space = spaces.Discrete(52)
    model.policy = type("P", (), {"action_net": torch.nn.Identity()})()
    latent = torch.randn(4, 52)
    logits = model._logits(latent, m)
    first = latent - latent.logsumexp(dim=-1, keepdim=True)
    masked = torch.where(masks, first, torch.tensor(-1e8))
    assert torch.equal(logits, masked - masked.logsumexp(dim=-1, keepdim=True))
    assert torch.isfinite(logits).all()
