"""The receding-horizon beam policy (attgym.policies.RecedingBeamPolicy)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from attgym.constants import ENV_ID_V1
from attgym.core.ties import tie_round
from attgym.envs import register_envs
from attgym.model.objective import Objective
from attgym.planning import SearchProblem, plan
from attgym.planning.beam import beam_search, path_cost
from attgym.policies import PolicyError, RecedingBeamPolicy
from attgym.rollout import play_episode
from attgym.scenarios import get_suite

register_envs()


def _episode(policy, sc):
    env = gym.make(ENV_ID_V1, scenario=sc)
    try:
        ep = play_episode(policy, env, record=True)
        return ep, np.asarray(env.unwrapped.node_path)
    finally:
        env.close()


@pytest.mark.parametrize("i", [0, 1, 5])
def test_episode_is_feasible_and_no_dearer_than_its_first_plan(i):
    sc = get_suite("test")[i]
    pol = RecedingBeamPolicy(4)
    ep, path = _episode(pol, sc)
    assert ep.info["is_success"], "the replanned path must reach the goal on a feasible curve"
    assert pol.fallbacks == 0
    # the incumbent is only ever replaced by a cheaper path: the episode's trajectory
    # costs no more than the plan of its first step
    problem = SearchProblem.for_scenario(sc, Objective("C1"))
    first = beam_search(problem, 4, 4 * (sc.N - 1), 4 * 4 * (sc.N - 1))
    got = path_cost(problem, [int(n) for n in path])
    assert tie_round(got) <= tie_round(first.search_cost)
    # deterministic, and a second episode does not inherit the first one's incumbent
    ep2, path2 = _episode(pol, sc)
    assert np.array_equal(path2, path)
    assert np.array_equal(ep2.actions, ep.actions)


@pytest.mark.parametrize("i", [0, 3, 7])
def test_with_astar_costs_no_more_than_effort_astar(i):
    sc = get_suite("test")[i]
    pol = RecedingBeamPolicy(2, with_astar=True)
    assert pol.name == "receding-beam2-astar"
    ep, path = _episode(pol, sc)
    assert ep.info["is_success"]
    ref = plan(sc, method="effort", cost="C1")
    got = path_cost(SearchProblem.for_scenario(sc, Objective("C1")), [int(n) for n in path])
    assert tie_round(got) <= tie_round(ref.search_cost)


def test_bad_arguments_are_refused():
    for width in (0, -1, 2.5, True):
        with pytest.raises(PolicyError, match="width"):
            RecedingBeamPolicy(width)  # type: ignore[arg-type]
    with pytest.raises(PolicyError, match="cost"):
        RecedingBeamPolicy(4, "metric")
    env = gym.make(ENV_ID_V1, scenario=get_suite("test")[0], cost="metric")
    try:
        obs, info = env.reset(seed=0)
        with pytest.raises(PolicyError, match="metric"):
            RecedingBeamPolicy(4).act(obs, info["action_mask"], env)
    finally:
        env.close()


def test_names():
    assert RecedingBeamPolicy(8).name == "receding-beam8"
    assert RecedingBeamPolicy(2, "C2").name == "receding-beam2-C2"
