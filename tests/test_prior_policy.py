"""training.prior_policy: the MLP with a learned logit prior, its export and its npz format."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
import pytest

pytestmark = pytest.mark.training

pytest.importorskip("sb3_contrib")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402
from sb3_contrib import MaskablePPO  # noqa: E402

from attgym.envs import ENV_ID_V1, register_envs  # noqa: E402
from attgym.envs.observation import observation_layout  # noqa: E402
from attgym.policies import ExternalModelWarning, MLPPolicy, PolicyError, load_policy  # noqa: E402
from attgym.policies.npz import load_arrays, read_npz, write_npz  # noqa: E402
from attgym.policies.sb3 import load_sb3_zip_weights  # noqa: E402
from attgym.rollout import play_episode  # noqa: E402
from training.batched import BatchedVecEnv  # noqa: E402
from training.export import NpzPolicy, export_npz  # noqa: E402
from training.lean_ppo import LeanMaskablePPO  # noqa: E402
from training.prior_policy import (  # noqa: E402
    DEFAULT_PRIOR_BLOCKS,
    PriorActorCriticPolicy,
    prior_layout,
    with_observation,
)
from training.utils import build_model  # noqa: E402

KW = {"suite": "train", "suite_size": 8, "mask_visited": True, "turn_features": True}
OBSERVATION = {"turn_features": True, "mask_visited": True}
BLOCKS = ["slot_progress", "slot_turn", "slot_goal_turn"]
INIT = [-3.0, 0.5, -0.25]
LAY = observation_layout(turn_features=True)
D = max(s.stop for s in LAY.values())


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread() -> Any:
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def trained() -> tuple[MaskablePPO, BatchedVecEnv]:
    venv = BatchedVecEnv(ENV_ID_V1, KW, 4)
    policy_kwargs = {
        "net_arch": [32, 32],
        "optimizer_kwargs": {"fused": True},
        "prior_blocks": BLOCKS,
        "prior_init": INIT,
    }
    algo_kwargs = {"n_steps": 16, "batch_size": 32, "n_epochs": 2, "policy_kwargs": policy_kwargs}
    model = build_model("maskable_ppo", venv, "PriorPolicy", algo_kwargs, seed=0, env_kwargs=KW)
    assert isinstance(model, LeanMaskablePPO) and model._lean()
    model.learn(128)
    w = model.policy.prior_weights.detach()
    assert not torch.equal(w, torch.tensor(INIT)), "the prior was not trained"
    return model, venv


def _raw_logits(policy: PriorActorCriticPolicy, obs: np.ndarray) -> np.ndarray:
    x = torch.as_tensor(obs)
    with torch.no_grad():
        latent = policy.mlp_extractor.forward_actor(x)
        return (policy.action_net(latent) + policy.prior_logits(x)).numpy()


def _policy(**kwargs: Any) -> PriorActorCriticPolicy:
    kwargs.setdefault("observation", OBSERVATION)
    kwargs.setdefault("prior_blocks", BLOCKS)
    kwargs.setdefault("prior_init", INIT)
    size = kwargs.pop("size", D)
    obs_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
    return PriorActorCriticPolicy(obs_space, spaces.Discrete(52), lambda _: 3e-4, **kwargs)


# --------------------------------------------------------------------------- the policy


def test_the_prior_is_in_every_path_of_the_policy(trained: Any) -> None:
    model, venv = trained
    pol = model.policy
    assert pol.prior_blocks == tuple(BLOCKS)
    assert pol.prior_starts == tuple(LAY[b].start for b in BLOCKS)
    assert pol.prior_index.shape == (3, 52) and pol.prior_index.dtype == torch.int64
    obs = torch.as_tensor(venv.reset())
    x = obs.numpy()
    want = sum(
        float(w) * x[:, LAY[b]] for w, b in zip(pol.prior_weights.detach(), BLOCKS, strict=True)
    )
    np.testing.assert_allclose(pol.prior_logits(obs).detach().numpy(), want, rtol=1e-6, atol=1e-6)
    raw = torch.as_tensor(_raw_logits(pol, x))
    norm = raw - raw.logsumexp(-1, keepdim=True)
    masks = venv.action_masks()
    with torch.no_grad():
        dist = pol.get_distribution(obs)
        assert torch.allclose(dist.distribution.logits, norm, atol=1e-6)
        actions, _, log_prob = pol(obs, deterministic=True)
        _, log_prob2, _ = pol.evaluate_actions(obs, actions)
        masked = pol.get_distribution(obs, action_masks=masks).distribution.logits
    assert torch.allclose(log_prob, norm.gather(1, actions[:, None]).squeeze(1), atol=1e-6)
    assert torch.allclose(log_prob, log_prob2, atol=0)
    assert not masked[~torch.as_tensor(masks)].gt(-1e7).any()
    with pytest.raises(TypeError, match="need the observation"):
        pol._get_action_dist_from_latent(torch.zeros(1, 32))
    with pytest.raises(ValueError, match=rf"shape \(B, {D}\)"):
        pol.prior_logits(obs[:, :-1])


def test_zero_prior_weights_give_the_mlp_policy() -> None:
    torch.manual_seed(0)
    a = _policy(prior_init=[0.0, 0.0, 0.0])
    torch.manual_seed(0)
    b = MaskablePPO.policy_aliases["MlpPolicy"](
        spaces.Box(-1.0, 1.0, (D,), np.float32), spaces.Discrete(52), lambda _: 3e-4
    )
    obs = torch.rand(8, D) * 2 - 1
    with torch.no_grad():
        la = a.get_distribution(obs).distribution.logits
        lb = b.get_distribution(obs).distribution.logits
    assert torch.equal(la, lb)  # the same initial MLP; the prior adds zeros
    assert next(n for n, _ in a.named_parameters()) == "prior_weights"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observation": None}, "needs policy_kwargs observation"),
        ({"observation": {"turn_feature": True}}, r"keys \['turn_feature'\] that do not shape"),
        ({"observation": [1, 2]}, "must be a mapping"),
        ({"prior_blocks": "slot_progress", "prior_init": [1.0]}, "must be a sequence of block"),
        ({"prior_blocks": [], "prior_init": []}, "is empty"),
        ({"prior_blocks": ["progress"], "prior_init": [1.0]}, "'progress' is not a per-action"),
        ({"prior_blocks": ["action_mask"], "prior_init": [1.0]}, "not a per-action block"),
        ({"prior_blocks": ["slot_progress", "slot_progress"]}, "more than once"),
        ({"prior_blocks": ["slot_rollout"], "prior_init": [1.0]}, "'slot_rollout' is empty"),
        ({"prior_blocks": DEFAULT_PRIOR_BLOCKS}, "'slot_link_margin' is empty"),
        ({"prior_init": [1.0, 2.0]}, "2 weights for 3 prior_blocks"),
        ({"prior_init": [1.0, float("nan"), 0.0]}, r"prior_init\[1\]=nan must be a finite"),
        ({"prior_init": [1.0, True, 0.0]}, r"prior_init\[1\]=True must be a finite"),
        ({"prior_init": "abc"}, "must be a sequence of numbers"),
        ({"size": D - 52}, f"give {D} entries, the environment {D - 52}"),
    ],
)
def test_bad_arguments_are_refused(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        _policy(**kwargs)


def test_the_default_blocks_need_link_margins_and_turns() -> None:
    obs = {"turn_features": True, "link_margin_features": True}
    size, starts = prior_layout(obs, DEFAULT_PRIOR_BLOCKS)
    lay = observation_layout(turn_features=True, link_margin_features=True)
    assert starts == tuple(lay[b].start for b in DEFAULT_PRIOR_BLOCKS)
    pol = _policy(
        observation=obs, prior_blocks=DEFAULT_PRIOR_BLOCKS, size=size, prior_init=[*INIT, 0]
    )
    assert pol.prior_weights.tolist() == [*INIT, 0.0]


def test_the_observation_comes_from_the_env_kwargs_then_the_env(trained: Any) -> None:
    model, _ = trained
    assert model.policy.observation == {
        "max_cones": 8, "turn_features": True, "rollout_features": False,
        "feasibility_features": False, "link_margin_features": False, "mask_visited": True,
    }  # fmt: skip

    class Env:  # a VecEnv's attribute interface
        attrs: ClassVar[dict[str, Any]] = {"turn_features": True, "link_margin_features": 1}

        def has_attr(self, name: str) -> bool:
            return name in self.attrs

        def get_attr(self, name: str, indices: Any = None) -> list[Any]:
            return [self.attrs[name]]

    out = with_observation({"net_arch": [8]}, {"turn_features": False, "cost": "C1"}, Env())
    assert out == {
        "net_arch": [8],
        "observation": {"turn_features": False, "link_margin_features": True},
    }
    given = {"observation": {"max_cones": 2}}
    assert with_observation(given, {"turn_features": True}, Env()) == given


def test_prior_policy_is_for_maskable_ppo() -> None:
    venv = BatchedVecEnv(ENV_ID_V1, KW, 2)
    with pytest.raises(ValueError, match="'PriorPolicy' is for maskable_ppo"):
        build_model("ppo", venv, "PriorPolicy", {}, seed=0, env_kwargs=KW)


def test_save_and_load_round_trip(trained: Any, tmp_path: Path) -> None:
    model, venv = trained
    model.save(tmp_path / "m.zip")
    obs = venv.reset()
    masks = venv.action_masks()
    a, _ = model.predict(obs, action_masks=masks, deterministic=True)
    for cls in (MaskablePPO, LeanMaskablePPO):
        again = cls.load(tmp_path / "m.zip", device="cpu")
        assert isinstance(again.policy, PriorActorCriticPolicy)
        assert again.policy.prior_blocks == tuple(BLOCKS)
        for k, v in model.policy.state_dict().items():
            assert torch.equal(v, again.policy.state_dict()[k]), k
        b, _ = again.predict(obs, action_masks=masks, deterministic=True)
        np.testing.assert_array_equal(a, b)
    # the policy alone: its constructor parameters carry the prior's arguments
    model.policy.save(tmp_path / "policy.pth")
    alone = PriorActorCriticPolicy.load(tmp_path / "policy.pth", device="cpu")
    assert alone.observation == model.policy.observation and alone.prior_blocks == tuple(BLOCKS)
    assert torch.equal(alone.prior_weights, model.policy.prior_weights)
    np.testing.assert_array_equal(_raw_logits(alone, obs), _raw_logits(model.policy, obs))


# --------------------------------------------------------------------------- export


def test_the_exported_policy_gives_the_torch_logits(trained: Any, tmp_path: Path) -> None:
    model, venv = trained
    path = export_npz(model, tmp_path / "policy.npz", env_id=ENV_ID_V1, env_kwargs=KW)
    arrays, _ = load_arrays(path)
    assert int(arrays["format_version"]) == 2
    assert arrays["prior_starts"].dtype == np.int64
    assert arrays["prior_starts"].tolist() == [LAY[b].start for b in BLOCKS]
    assert arrays["prior_weights"].dtype == np.float32
    assert json.loads(str(arrays["meta_json"]))["prior_blocks"] == BLOCKS
    pol = MLPPolicy.from_npz(path)
    np.testing.assert_array_equal(pol.prior_weights, model.policy.prior_weights.detach().numpy())
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, size=(200, D)).astype(np.float32)
    masks = rng.random((200, 52)) < 0.3
    masks[:, 11] = True
    np.testing.assert_allclose(
        pol.logits(obs), _raw_logits(model.policy, obs), rtol=1e-5, atol=1e-5
    )
    a_torch, _ = model.predict(obs, action_masks=masks, deterministic=True)
    a_np = [pol.act(o, m, None) for o, m in zip(obs, masks, strict=True)]
    np.testing.assert_array_equal(a_np, a_torch)
    np.testing.assert_array_equal(NpzPolicy(path).predict(obs, masks), a_torch)
    obs = venv.reset()  # and on the environment's own observations
    for _ in range(4):
        masks = venv.action_masks()
        np.testing.assert_allclose(pol.logits(obs), _raw_logits(model.policy, obs), atol=1e-5)
        a_torch, _ = model.predict(obs, action_masks=masks, deterministic=True)
        assert [pol.act(o, m, None) for o, m in zip(obs, masks, strict=True)] == a_torch.tolist()
        obs, _, _, _ = venv.step(a_torch)


def test_the_prior_term_is_the_same_bits_in_numpy_and_torch(trained: Any) -> None:
    """With a zero network the outputs are the prior alone: summed in one fixed order."""
    model, _ = trained
    pol = model.policy
    zero = MLPPolicy(
        [np.zeros((52, D), np.float32)],
        [np.zeros(52, np.float32)],
        prior_starts=np.array(pol.prior_starts),
        prior_weights=pol.prior_weights.detach().numpy(),
    )
    obs = np.random.default_rng(1).normal(0, 3, size=(64, D)).astype(np.float32)
    with torch.no_grad():
        want = pol.prior_logits(torch.as_tensor(obs)).numpy()
    np.testing.assert_array_equal(zero.logits(obs), want)
    np.testing.assert_array_equal(zero.logits(obs[5]), want[5])


def test_the_sb3_zip_weights_carry_the_prior(trained: Any, tmp_path: Path) -> None:
    model, _ = trained
    model.save(tmp_path / "m.zip")
    with pytest.warns(ExternalModelWarning):
        from_zip = load_sb3_zip_weights(tmp_path / "m.zip")
    exported = MLPPolicy.from_npz(export_npz(model, tmp_path / "p.npz"))
    obs = np.random.default_rng(2).uniform(-1, 1, size=(32, D)).astype(np.float32)
    np.testing.assert_array_equal(from_zip.logits(obs), exported.logits(obs))


def test_export_refuses_observation_normalisation(trained: Any, tmp_path: Path) -> None:
    model, _ = trained
    vec_normalize = SimpleNamespace(
        norm_obs=True,
        obs_rms=SimpleNamespace(mean=np.zeros(D), var=np.ones(D)),
        clip_obs=10.0,
        epsilon=1e-8,
    )
    with pytest.raises(ValueError, match="normalisation"):
        export_npz(model, tmp_path / "p.npz", vec_normalize=vec_normalize)
    assert not (tmp_path / "p.npz").exists()


# --------------------------------------------------------------------------- the npz format


def _mlp(seed: int = 0, **kwargs: Any) -> MLPPolicy:
    rng = np.random.default_rng(seed)
    Ws = [rng.normal(size=(16, D)).astype(np.float32), rng.normal(size=(52, 16)).astype(np.float32)]
    bs = [rng.normal(size=16).astype(np.float32), rng.normal(size=52).astype(np.float32)]
    return MLPPolicy(Ws, bs, env_id=ENV_ID_V1, env_kwargs=OBSERVATION, **kwargs)


PRIOR = {
    "prior_starts": np.array([LAY[b].start for b in BLOCKS]),
    "prior_weights": np.array(INIT, np.float32),
}


@pytest.mark.parametrize(
    ("prior", "match"),
    [
        ({"prior_starts": [177]}, "give both prior_starts and prior_weights"),
        ({"prior_weights": np.ones(1, np.float32)}, "give both"),
        ({**PRIOR, "prior_weights": np.ones(2, np.float32)}, "same length >= 1.*got 3 and 2"),
        ({"prior_starts": [], "prior_weights": np.ones(0, np.float32)}, "same length >= 1"),
        ({**PRIOR, "prior_starts": np.array([177, -1, 229])}, r"prior_starts\[1\]=-1 must be in"),
        (
            {**PRIOR, "prior_starts": np.array([0, 1, D - 51])},
            rf"\[2\]={D - 51} must be in \[0, {D - 52}\]",
        ),
        ({**PRIOR, "prior_starts": np.array([177.0, 229.0, 281.0])}, "1-D integer array"),
        ({**PRIOR, "prior_starts": np.array([True, False, True])}, "1-D integer array"),
        ({**PRIOR, "prior_weights": np.array([1.0, np.inf, 0.0], np.float32)}, "must be finite"),
        ({**PRIOR, "prior_weights": np.ones(3, np.float16)}, "float32 or float64"),
        ({**PRIOR, "prior_weights": np.ones(3, np.float64)}, "would lose precision"),
        ({**PRIOR, "prior_weights": np.ones((3, 1), np.float32)}, "must be 1-D"),
    ],
)
def test_mlp_policy_refuses_a_bad_prior(prior: dict[str, Any], match: str) -> None:
    with pytest.raises(PolicyError, match=match):
        _mlp(**prior)


def test_a_float32_prior_runs_in_a_float64_network() -> None:
    rng = np.random.default_rng(0)
    pol = MLPPolicy([rng.normal(size=(52, D))], [rng.normal(size=52)], **PRIOR)  # float64
    assert pol.prior_weights is not None and pol.prior_weights.dtype == np.float64


def test_the_npz_round_trip_keeps_the_prior(tmp_path: Path) -> None:
    pol = _mlp(**PRIOR)
    plain = _mlp()
    path = pol.to_npz(tmp_path / "a.npz")
    arrays, _ = load_arrays(path)
    assert int(arrays["format_version"]) == 2
    again = MLPPolicy.from_npz(path)
    assert again.prior_starts is not None and again.prior_weights is not None
    np.testing.assert_array_equal(again.prior_starts, PRIOR["prior_starts"])
    np.testing.assert_array_equal(again.prior_weights, PRIOR["prior_weights"])
    obs = np.random.default_rng(3).uniform(-1, 1, size=(16, D)).astype(np.float32)
    np.testing.assert_array_equal(again.logits(obs), pol.logits(obs))
    assert not np.array_equal(pol.logits(obs), plain.logits(obs))
    x = obs.astype(np.float32)
    added = sum(w * x[:, s : s + 52] for s, w in zip(*PRIOR.values(), strict=True))
    np.testing.assert_allclose(pol.logits(obs), plain.logits(obs) + added, rtol=1e-5, atol=1e-5)
    assert again.to_npz(tmp_path / "b.npz").read_bytes() == path.read_bytes()


def test_the_prior_reads_the_raw_observation(tmp_path: Path) -> None:
    """With obs normalisation the MLP sees the normalised input and the prior the raw one."""
    mean, var = np.full(D, 0.5, np.float32), np.full(D, 4.0, np.float32)
    normed = _mlp(obs_mean=mean, obs_var=var, **PRIOR)
    plain_normed = _mlp(obs_mean=mean, obs_var=var)
    obs = np.random.default_rng(4).uniform(-1, 1, size=(8, D)).astype(np.float32)
    added = sum(w * obs[:, s : s + 52] for s, w in zip(*PRIOR.values(), strict=True))
    np.testing.assert_allclose(
        normed.logits(obs), plain_normed.logits(obs) + added, rtol=1e-5, atol=1e-5
    )
    again = MLPPolicy.from_npz(normed.to_npz(tmp_path / "n.npz"))
    np.testing.assert_array_equal(again.logits(obs), normed.logits(obs))


def test_files_without_a_prior_load_as_before(tmp_path: Path) -> None:
    path = _mlp().to_npz(tmp_path / "plain.npz")
    arrays, _ = load_arrays(path)
    assert int(arrays["format_version"]) == 1 and "prior_starts" not in arrays
    f = read_npz(path)
    assert f.prior_starts is None and f.prior_weights is None
    pol = MLPPolicy.from_npz(path)
    assert pol.prior_starts is None and pol.prior_weights is None
    ref = Path(__file__).resolve().parents[1] / "attgym/data/policies/reference.npz"
    if ref.is_file():
        assert MLPPolicy.from_npz(ref).prior_starts is None


def test_prior_arrays_must_match_the_format_version(tmp_path: Path) -> None:
    arrays, _ = load_arrays(_mlp(**PRIOR).to_npz(tmp_path / "a.npz"))
    bad = {**arrays, "format_version": np.array(1, dtype=np.int64)}
    np.savez(tmp_path / "v1.npz", **bad)
    with pytest.raises(PolicyError, match=r"holds \['prior_starts', 'prior_weights'\].*is 1"):
        MLPPolicy.from_npz(tmp_path / "v1.npz")
    half = {k: v for k, v in arrays.items() if k != "prior_weights"}
    np.savez(tmp_path / "half.npz", **half)
    with pytest.raises(PolicyError, match=r"version 2.*missing \['prior_weights'\]"):
        MLPPolicy.from_npz(tmp_path / "half.npz")
    three = {**arrays, "format_version": np.array(3, dtype=np.int64)}
    np.savez(tmp_path / "v3.npz", **three)
    with pytest.raises(PolicyError, match=r"version 3; this attgym reads .* version 1 or 2"):
        MLPPolicy.from_npz(tmp_path / "v3.npz")
    unversioned = {k: v for k, v in half.items() if k not in ("format", "format_version")}
    np.savez(tmp_path / "old.npz", **unversioned)
    with pytest.raises(PolicyError, match="format_version is absent"):
        MLPPolicy.from_npz(tmp_path / "old.npz")
    layers = [(np.zeros((D, 52), np.float32), np.zeros(52, np.float32))]
    with pytest.raises(ValueError, match="give both"):
        write_npz(
            tmp_path / "w.npz", layers, activation="tanh", output="logits", algo="",
            env_id=ENV_ID_V1, env_kwargs={}, meta={}, prior_starts=np.array([177]),
        )  # fmt: skip


# --------------------------------------------------------------------------- end to end


def test_train_cli_trains_and_exports_the_prior_policy(tmp_path: Path) -> None:
    """``policy: PriorPolicy`` through ``python -m training.train``, then an episode."""
    from training import train as T

    blocks = ", ".join(repr(b) for b in BLOCKS)
    args = [
        "--algo", "maskable_ppo", "--env", ENV_ID_V1, "--log-dir", str(tmp_path), "-n", "128",
        "--n-envs", "4",
        "--hyperparams", "policy:PriorPolicy", "n_steps:32", "batch_size:64", "n_epochs:1",
        "policy_kwargs:dict(net_arch=[32, 32], optimizer_kwargs=dict(fused=True), "
        f"prior_blocks=[{blocks}], prior_init=[-3.0, 0.0, 0.0])",
        "--env-kwargs", "turn_features:True", "suite_size:6", "--eval-suite", "val",
        "--eval-episodes", "3", "--save-freq", "128", "--eval-freq", "64", "--no-progress",
        "--no-tensorboard", "-v", "0",
    ]  # fmt: skip
    assert T.main(args) == 0
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["final_eval"]["n_episodes"] == 3 and record["final_eval"]["use_masks"]
    pol = load_policy(str(tmp_path / "policy.npz"))
    assert isinstance(pol, MLPPolicy) and pol.prior_starts is not None
    final = LeanMaskablePPO.load(tmp_path / "final_model.zip", device="cpu")
    assert isinstance(final.policy, PriorActorCriticPolicy)
    np.testing.assert_array_equal(pol.prior_weights, final.policy.prior_weights.detach().numpy())
    register_envs()
    env = gym.make(ENV_ID_V1, suite="val", suite_size=6, **pol.env_kwargs)
    try:
        pol.check_env(env.unwrapped)
        ep = play_episode(pol, env, options={"index": 0})
    finally:
        env.close()
    assert ep.info["steps"] >= 1 and ep.invalid_actions == 0
