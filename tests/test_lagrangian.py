"""The Lagrangian recipe on v1's constraint signal (training/lagrangian.py)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import attgym  # noqa: F401
from attgym.policies import AStarPolicy
from training.lagrangian import LagrangianPenalty


def _run(env: LagrangianPenalty, feasibility: str, index: int = 75) -> tuple[float, float]:
    pol = AStarPolicy("effort", "C1", feasibility=feasibility)
    obs, info = env.reset(options={"index": index})
    pol.reset(env.unwrapped)
    ret = cost = 0.0
    while True:
        obs, r, te, tr, info = env.step(pol.act(obs, info["action_mask"], env.unwrapped))
        ret += float(r)
        cost += info["constraint_cost"]
        if te or tr:
            return ret, cost


def test_multiplier_rises_on_violations_and_penalises_them() -> None:
    env = LagrangianPenalty(gym.make("attgym/ConstrainedSlew-v1", suite="test"), 0.1, 0.05)
    plain = gym.make("attgym/ConstrainedSlew-v1", suite="test")
    r0, c0 = _run(LagrangianPenalty(plain, 0.0, 0.0), "waypoints")
    ret, cost = _run(env, "waypoints")  # the paper's path: 20.4 deg deep
    assert cost == pytest.approx(c0) and cost > 20.0
    assert ret == pytest.approx(r0 - 0.1 * cost, rel=1e-12)
    assert env.lam == pytest.approx(0.1 + 0.05 * cost)
    lam = env.lam
    ret_f, cost_f = _run(env, "continuous")  # a feasible path costs nothing
    assert cost_f == 0.0 and env.lam == pytest.approx(lam)  # cost_limit 0: no change
    # a feasible path is now worth more than the violating one, though its C1 is higher
    ret_v, _ = _run(env, "waypoints")
    assert ret_f > ret_v


def test_bad_settings() -> None:
    env = gym.make("attgym/ConstrainedSlew-v1", suite="test")
    with pytest.raises(ValueError, match="lr"):
        LagrangianPenalty(env, lr=-1.0)
    with pytest.raises(ValueError, match="constraint_cost"):
        v0 = LagrangianPenalty(gym.make("attgym/ConstrainedSlew-v0", suite="test"))
        _, info = v0.reset(options={"index": 0})
        v0.step(int(info["action_mask"].nonzero()[0][0]))
