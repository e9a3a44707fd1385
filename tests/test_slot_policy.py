"""The action-scoring policy in NumPy (attgym.policies.slot)."""

from __future__ import annotations

import numpy as np
import pytest

from attgym.envs.observation import observation_layout
from attgym.policies import PolicyError, SlotPolicy, load_policy
from attgym.policies.slot import slot_directions, slot_layout

KW = {"max_cones": 8, "turn_features": True, "rollout_features": True, "mask_visited": True}


def random_policy(kw=KW, seed=0, hc=16, h1=8, h2=4) -> SlotPolicy:
    lay = slot_layout(kw)
    k, C = lay.slot_idx.shape[0], lay.ctx_idx.size
    rng = np.random.default_rng(seed)
    shapes = {
        "ctx_W": (hc, C), "ctx_b": (hc,), "W1": (h1, k + 4 + hc), "b1": (h1,),
        "W2": (h2, h1), "b2": (h2,), "Wo": (1, h2), "bo": (1,),
    }  # fmt: skip
    return SlotPolicy({n: rng.normal(0, 0.5, s) for n, s in shapes.items()}, kw, name="rnd")


def reference_scores(p: SlotPolicy, X: np.ndarray) -> np.ndarray:
    """The network of the module docstring written out with NumPy (float64)."""
    w, lay, d = p.weights, p.layout, slot_directions()
    hc = np.tanh(X[:, lay.ctx_idx] @ w["ctx_W"].T + w["ctx_b"])  # (n, Hc)
    xs = X[:, lay.slot_idx.T]  # (n, 52, k)
    z = np.concatenate(
        [xs, np.broadcast_to(d, (X.shape[0], 52, 4)), np.repeat(hc[:, None], 52, 1)], -1
    )
    h = np.tanh(np.tanh(z @ w["W1"].T + w["b1"]) @ w["W2"].T + w["b2"])
    return (h @ w["Wo"].T)[..., 0] + w["bo"][0]


def observations(n: int, kw=KW, seed=1) -> tuple[np.ndarray, np.ndarray]:
    D = slot_layout(kw).obs_dim
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, D))
    X[:, :10] = 0.0  # zeros take the kernel's skip path
    M = rng.random((n, 52)) < 0.3
    M[:, 5] = True
    return X, M


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"max_cones": 3},
        KW,
        {**KW, "feasibility_features": True},
        {"turn_features": True, "link_margin_features": True},
        {**KW, "feasibility_features": True, "link_margin_features": True},
    ],
)
def test_layout_partitions_the_observation(kw):
    lay = slot_layout(kw)
    full = observation_layout(
        kw.get("max_cones", 8), kw.get("turn_features", False), kw.get("rollout_features", False),
        kw.get("feasibility_features", False), kw.get("link_margin_features", False),
    )  # fmt: skip
    mask = np.arange(full["action_mask"].start, full["action_mask"].stop)
    every = np.concatenate([lay.ctx_idx, lay.slot_idx.ravel(), mask])
    assert np.array_equal(np.sort(every), np.arange(lay.obs_dim)), "an entry missed or twice"
    for i, b in enumerate(lay.blocks):
        assert np.array_equal(lay.slot_idx[i], np.arange(full[b].start, full[b].stop))
    assert len(lay.blocks) == 1 + 2 * kw.get("turn_features", False) + 3 * kw.get(
        "rollout_features", False
    ) + kw.get("feasibility_features", False) + kw.get("link_margin_features", False)


def test_slot_directions():
    d = slot_directions()
    assert d.shape == (52, 4)
    assert np.allclose(np.linalg.norm(d[:, :3], axis=1), 1.0)
    assert np.array_equal(d[:26, :3], d[26:, :3])
    assert d[:26, 3].sum() == 0 and d[26:, 3].sum() == 26


def test_scores_equal_an_independent_numpy_forward():
    p = random_policy()
    X, _ = observations(7)
    assert np.allclose(p.scores(X), reference_scores(p, X), rtol=0, atol=1e-12)


def test_batch_inference_equals_single_inference_exactly():
    p = random_policy(seed=3)
    X, M = observations(33)
    z = p.scores(X, M)
    a = p.act_batch(X, M)
    for r in range(X.shape[0]):
        assert np.array_equal(p.scores(X[r], M[r]), z[r])  # same bits
        assert p.act(X[r], M[r], None) == a[r]


def test_masking():
    p = random_policy(seed=4)
    X, M = observations(50)
    a = p.act_batch(X, M)
    assert M[np.arange(50), a].all(), "a masked action was chosen"
    full, masked = p.scores(X), p.scores(X, M)
    assert np.array_equal(masked[M], full[M])
    assert np.all(np.isneginf(masked[~M]))
    # the choice is the argmax of the full scores over the valid slots
    assert np.array_equal(a, np.argmax(np.where(M, full, -np.inf), axis=1))
    M[3] = False
    with pytest.raises(PolicyError, match="row 3 allows no action"):
        p.act_batch(X, M)
    with pytest.raises(PolicyError, match="action masks of shape"):
        p.act_batch(X, M[:, :51])


def test_npz_round_trip_is_weights_only(tmp_path):
    p = random_policy(seed=5)
    path = p.to_npz(tmp_path / "slot.npz")
    with np.load(path, allow_pickle=False) as z:
        assert str(z["format"]) == "attgym-slot-policy"
    q = load_policy(str(path))
    assert isinstance(q, SlotPolicy) and q.env_kwargs == p.env_kwargs
    X, M = observations(9)
    assert np.array_equal(q.scores(X, M), p.scores(X, M))


def test_bad_files_and_shapes(tmp_path):
    p = random_policy()
    w = dict(p.weights)
    w["W2"] = w["W2"][:, :-1]
    with pytest.raises(PolicyError, match=r"W2 \(4, 7\) \(needs \(4, 8\)\)"):
        SlotPolicy(w, KW)
    with pytest.raises(PolicyError, match="missing weight arrays"):
        SlotPolicy({k: v for k, v in p.weights.items() if k != "bo"}, KW)
    path = p.to_npz(tmp_path / "a.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format_version"] = np.array(9)
    np.savez(tmp_path / "b.npz", **arrays)
    with pytest.raises(PolicyError, match="version 9"):
        SlotPolicy.from_npz(tmp_path / "b.npz")
    arrays["format_version"] = np.array(1)
    arrays["env_kwargs_json"] = np.array('{"max_cones": 2}')
    np.savez(tmp_path / "c.npz", **arrays)
    with pytest.raises(PolicyError, match="do not fit the observation"):
        SlotPolicy.from_npz(tmp_path / "c.npz")
    with pytest.raises(PolicyError, match="reads"):
        p.scores(np.zeros(10))


def test_acts_in_the_environment():
    import gymnasium as gym

    import attgym  # noqa: F401  (registers the environments)

    env = gym.make("attgym/ConstrainedSlew-v1", suite="test", **KW)
    p = random_policy(seed=6)
    p.check_env(env.unwrapped)
    obs, info = env.reset(seed=0, options={"index": 0})
    for _ in range(5):
        a = p.act(obs, info["action_mask"], env.unwrapped)
        assert info["action_mask"][a]
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    other = gym.make("attgym/ConstrainedSlew-v1", suite="test")
    with pytest.raises(PolicyError, match="build it with"):
        p.check_env(other.unwrapped)


def test_the_one_writer_gives_the_bytes_of_the_slot_layout(tmp_path):
    """``to_npz`` (the one policy writer) stores the weights, then the header in its order."""
    import io
    import json

    p = random_policy(seed=2)
    p.algo, p.meta = "maskable_ppo", {"seed": 3, "x": np.float32(1.5)}  # str fallback
    want = {
        **p.weights,
        "format": np.array("attgym-slot-policy"),
        "format_version": np.array(1, dtype=np.int64),
        "env_id": np.array(p.env_id),
        "env_kwargs_json": np.array(json.dumps(p.env_kwargs, sort_keys=True)),
        "algo": np.array("maskable_ppo"),
        "meta_json": np.array(json.dumps(p.meta, sort_keys=True, default=str)),
    }
    buf = io.BytesIO()
    np.savez(buf, **want)
    first = p.to_npz(tmp_path / "a.npz").read_bytes()
    assert first == buf.getvalue()
    again = SlotPolicy.from_npz(tmp_path / "a.npz").to_npz(tmp_path / "b.npz")
    assert again.read_bytes() == first
