"""``attgym/ConstrainedSlew-v1``: feasible success and the constraint signal (design 7.7)."""

from __future__ import annotations

import inspect
import re
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import attgym  # noqa: F401  (registers the ids)
from attgym.envs import ENV_ID_V1
from attgym.envs.constrained_slew import ConstrainedSlewEnv, ConstrainedSlewEnvV1
from attgym.policies import AStarPolicy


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
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ConstrainedSlewEnvV1(suite="test", **kwargs)


@pytest.mark.parametrize("cls", [ConstrainedSlewEnv, ConstrainedSlewEnvV1])
def test_arguments_table_matches_the_signature(cls: type) -> None:
    doc = inspect.getdoc(cls)
    assert doc is not None
    sections = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State",
                "Episode End", "Arguments", "Version History"]  # fmt: skip
    positions = [doc.index(f"\n{s}\n" + "-" * len(s) + "\n") for s in sections]
    assert positions == sorted(positions)
    a = sections.index("Arguments")
    block = doc[positions[a] : positions[a + 1]]
    table = dict(re.findall(r"^``(\w+)``\s+``(.+?)``\s", block, flags=re.M))
    sig = inspect.signature(cls.__init__)
    assert table == {k: repr(p.default) for k, p in sig.parameters.items() if k != "self"}
