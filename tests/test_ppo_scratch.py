"""The shipped from-scratch policy (``ppo-scratch``): what reinforcement learning reached alone."""

from __future__ import annotations

import json

import numpy as np
import pytest

import attgym.policies as P
from attgym.benchmark import feasible_success, run_policy
from attgym.policies import PPO_SCRATCH_POLICY_PATH, PolicyError, SlotPolicy, load_policy
from attgym.scenarios import get_suite


def test_it_is_a_builtin_weights_only_file():
    assert "ppo-scratch" in P.BUILTIN_POLICIES
    with np.load(PPO_SCRATCH_POLICY_PATH, allow_pickle=False) as z:  # arrays only
        meta = json.loads(str(z["meta_json"]))
    pol = load_policy("ppo-scratch")
    assert isinstance(pol, SlotPolicy) and pol.name == "ppo-scratch"
    assert pol.env_id == "attgym/ConstrainedSlew-v1"
    # trained by reinforcement learning from random weights: no imitation, no start
    assert meta["num_timesteps"] > 0 and "pretrain" not in meta and "init_from" not in meta


def test_a_missing_file_says_how_to_train_it(tmp_path, monkeypatch):
    monkeypatch.setattr(P, "PPO_SCRATCH_POLICY_PATH", tmp_path / "ppo-scratch.npz")
    with pytest.raises(PolicyError, match=r"learned_baselines\.sh"):
        load_policy("ppo-scratch")


def test_it_solves_val_instances_feasibly_more_often_than_greedy():
    suite = get_suite("val", 40)
    ppo = run_policy("ppo-scratch", suite, progress=False)
    greedy = run_policy("greedy", suite, progress=False)

    def rate(run):
        return np.mean([feasible_success(r) for r in run.results])

    assert rate(ppo) > rate(greedy)


def test_the_builtin_name_reads_either_policy_format(tmp_path, monkeypatch):
    from tests.test_slot_policy import random_policy

    path = random_policy().to_npz(tmp_path / "ppo-scratch.npz")
    monkeypatch.setattr(P, "PPO_SCRATCH_POLICY_PATH", path)
    pol = load_policy("ppo-scratch")
    assert isinstance(pol, SlotPolicy) and pol.name == "ppo-scratch"
