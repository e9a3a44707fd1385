"""``attgym/ConstrainedSlew-v2``: v1 with the per-link turn and margin blocks by default."""

from __future__ import annotations

import inspect
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import attgym  # noqa: F401  (registers the ids)
from attgym.constants import ENV_ID_V1, ENV_ID_V2
from attgym.core.grid import BOUNDARY_TOL
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.envs.constrained_slew_v2 import ConstrainedSlewEnvV2
from attgym.envs.observation import (
    LINK_MARGIN_FRACTIONS,
    LINK_MARGIN_SCALE_DEG,
    observation_layout,
)
from attgym.envs.vector import ConstrainedSlewVectorEnvV2
from attgym.model.constraints import margins_deg
from attgym.policies import AStarPolicy
from attgym.scenarios import get_suite
from tests.spec import arguments_table, signature_defaults

LAYOUT = observation_layout(8, turn_features=True, link_margin_features=True)


def _walk(env: gym.Env, index: int, n: int = 200) -> list[tuple]:
    """(obs, reward, term, trunc, is_success) of an effort-A* episode on instance ``index``."""
    pol = AStarPolicy("effort", "C1")
    obs, info = env.reset(options={"index": index})
    pol.reset(env.unwrapped)
    out = [(obs, 0.0, False, False, False)]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(pol.act(obs, info["action_mask"], env.unwrapped))
        out.append((obs, r, term, trunc, info["is_success"]))
        if term or trunc:
            break
    return out


def _reference_table(inst) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``slot_link_margin`` from its definition, by :func:`margins_deg` (NumPy, per link)."""
    sig, tg = inst.sigma, inst.targets
    K = sig.shape[0]
    out = np.zeros((K, tg.shape[1]))
    boundary = np.abs(np.linalg.norm(sig, axis=1) - 1.0) < BOUNDARY_TOL
    f = np.array(LINK_MARGIN_FRACTIONS)[:, None]
    for i in range(K):
        for a in np.flatnonzero(tg[i] >= 0):
            j = int(tg[i, a])
            p, q = sig[i], sig[j]
            if a >= 26:  # antipodal: from the boundary node's shadow set
                p, q = (-sig[i], sig[j]) if boundary[i] else (sig[i], -sig[j])
            pts = np.vstack([(1 - f) * p + f * q, sig[j][None, :]])
            m = margins_deg(inst.scenario_constraints, pts).min()
            out[i, a] = np.clip(m / LINK_MARGIN_SCALE_DEG, -1.0, 1.0)
    return out


def test_default_observation_is_v1_with_turn_and_margin_blocks() -> None:
    """Same episodes, rewards and success as v1 with both blocks asked for; 385 entries."""
    v2 = gym.make(ENV_ID_V2, suite="test")
    v1 = gym.make(ENV_ID_V1, suite="test", turn_features=True, link_margin_features=True)
    v1_turn = gym.make(ENV_ID_V1, suite="test", turn_features=True)
    assert v2.observation_space.shape == (385,) == (LAYOUT["slot_link_margin"].stop,)
    assert v2.observation_space == v1.observation_space
    for index in (0, 75):
        a, b, c = _walk(v2, index), _walk(v1, index), _walk(v1_turn, index)
        assert len(a) == len(b) == len(c)
        for (o2, *rest2), (o1, *rest1), (ot, *_) in zip(a, b, c, strict=True):
            assert np.array_equal(o2, o1) and rest2 == rest1
            assert np.array_equal(o2[: LAYOUT["slot_link_margin"].start], ot)


def test_link_margins_match_their_definition() -> None:
    """The compiled table equals the per-link NumPy definition, on lattice and antipodal links."""
    env = ConstrainedSlewEnvV2(suite="test")
    seen_antipodal = seen_cut = False
    for index in (0, 75, 120):
        env.reset(options={"index": index})
        inst = env.unwrapped._inst
        ref = _reference_table(inst)
        assert np.allclose(inst.link_margin, ref, atol=1e-6, rtol=0)
        seen_antipodal |= bool((inst.targets[:, 26:] >= 0).any())
        seen_cut |= bool((ref < 0).any())
        assert np.all(inst.link_margin[inst.targets < 0] == 0.0)
    assert seen_antipodal and seen_cut  # both kinds of link, and links that cut a cone


def test_observation_reads_the_current_node_row() -> None:
    env = ConstrainedSlewEnvV2(suite="test")
    sl = LAYOUT["slot_link_margin"]
    obs, _ = env.reset(options={"index": 75})
    rng = np.random.default_rng(1)
    for _ in range(40):
        assert np.array_equal(obs[sl], env._inst.link_margin[env._node])
        assert env.observation_space.contains(obs)
        obs, _, term, trunc, _ = env.step(int(rng.choice(np.flatnonzero(env.action_masks()))))
        if term or trunc:
            break


def test_a_scenario_without_constraints_reads_one_on_every_link() -> None:
    sc = get_suite("test")[0].replace(constraints=())
    env = ConstrainedSlewEnvV2(scenario=sc)
    obs, info = env.reset()
    block = obs[LAYOUT["slot_link_margin"]]
    assert np.array_equal(block, info["action_mask"].astype(np.float32))


def test_batched_env_gives_the_single_env_observations() -> None:
    vec = gym.make_vec(ENV_ID_V2, num_envs=3, suite="test", suite_size=40)
    assert isinstance(vec.unwrapped, ConstrainedSlewVectorEnvV2)
    single = [ConstrainedSlewEnvV2(suite="test", suite_size=40) for _ in range(3)]
    obs, _ = vec.reset(seed=7)
    for b, e in enumerate(single):
        o, _ = e.reset(seed=7 + b)
        assert np.array_equal(obs[b], o)
    rng = np.random.default_rng(0)
    for _ in range(30):
        masks = np.stack([e.action_masks() for e in single])
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rew, term, trunc, _ = vec.step(acts)
        for b, e in enumerate(single):
            o, r, te, tr, _ = e.step(int(acts[b]))
            assert np.array_equal(obs[b], o) and r == rew[b]
            assert (te, tr) == (term[b], trunc[b])
            if te or tr:  # NextStep autoreset: the next vector step resets it
                break
        else:
            continue
        break


def test_check_env_is_clean() -> None:
    env = gym.make(ENV_ID_V2, suite="test")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_link_margin_features_is_checked() -> None:
    with pytest.raises(ValueError, match="link_margin_features"):
        ConstrainedSlewEnvV1(suite="test", link_margin_features=1)


@pytest.mark.parametrize("cls", [ConstrainedSlewEnvV2, ConstrainedSlewVectorEnvV2])
def test_arguments_table_matches_the_signature(cls: type) -> None:
    doc = inspect.getdoc(ConstrainedSlewEnvV2)
    assert doc is not None
    _, table = arguments_table(doc)
    if cls is ConstrainedSlewEnvV2:
        assert table == signature_defaults(cls)
    else:  # the batched env passes **kwargs to its sub-environments
        assert cls.env_class is ConstrainedSlewEnvV2
