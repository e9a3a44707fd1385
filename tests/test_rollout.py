"""attgym.rollout.play_episode: the one rollout loop and its ``on_step`` observer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from attgym.envs import ConstrainedSlewEnv
from attgym.policies import GreedyPolicy
from attgym.rollout import play_episode
from attgym.scenarios import get_suite


@pytest.fixture(scope="module")
def env():
    e = ConstrainedSlewEnv(suite=get_suite("test", 2), cost="C1", mask_visited=True)
    yield e
    e.close()


def _fields(ep):
    out = dataclasses.asdict(ep)
    out.pop("wall_time_s")
    return out


def test_an_observer_sees_each_state_before_its_step_and_changes_nothing(env):
    plain = play_episode(GreedyPolicy(), env, options={"index": 1}, record=True)
    seen = []

    def observe(obs, mask, action):
        seen.append((np.array(obs), np.array(mask), action, len(env.node_path)))

    watched = play_episode(GreedyPolicy(), env, options={"index": 1}, record=True, on_step=observe)
    np.testing.assert_equal(_fields(watched), _fields(plain))  # info dicts included
    assert len(seen) == plain.n_steps > 1
    np.testing.assert_array_equal(np.stack([s[0] for s in seen]), plain.obs)
    np.testing.assert_array_equal(np.stack([s[1] for s in seen]), plain.masks)
    assert [s[2] for s in seen] == plain.actions.tolist()
    # the environment has not stepped yet: the path holds the nodes before each step
    assert [s[3] for s in seen] == list(range(1, plain.n_steps + 1))


def test_an_observer_error_in_catch_ends_the_episode(env):
    class Stop(Exception):
        pass

    calls = []

    def stop_at_third(obs, mask, action):
        calls.append(action)
        if len(calls) == 3:
            raise Stop("enough")

    ep = play_episode(
        GreedyPolicy(), env, options={"index": 0}, catch=(Stop,), on_step=stop_at_third
    )
    assert isinstance(ep.error, Stop) and ep.n_steps == 2 and not ep.done
