"""Export trained Stable-Baselines3 policies as weights-only ``.npz`` files.

attgym scores learned policies with its own numpy code (``attgym evaluate --policy
policy.npz``), so a shipped policy is a plain :func:`numpy.savez` archive of arrays: no
pickle, no torch, no Stable-Baselines3 at evaluation time. :func:`export_npz` writes it
(atomically) with attgym's one policy writer (:func:`attgym.policies.npz.write_policy_npz`,
through :func:`~attgym.policies.npz.write_npz` for an MLP and
:meth:`attgym.policies.SlotPolicy.to_npz` for the action-scoring policy);
:class:`NpzPolicy` reads it with the one reader and runs the one forward pass
(:class:`attgym.policies.MLPPolicy`).

File format (``format = "attgym-mlp-policy"``, ``format_version = 1`` or ``2``)
---------------------------------------------------------------------------------
Every entry is a numpy array; ``numpy.load(path, allow_pickle=False)`` reads them all.

==================  ===========================  ==============================================
Key                 dtype, shape                 Meaning
==================  ===========================  ==============================================
``W0 .. W{L-1}``    float32, (in, out)           hidden layer ``i``: ``h = act(h @ Wi + bi)``
``b0 .. b{L-1}``    float32, (out,)              hidden biases
``Wout``            float32, (hidden, n_actions) output layer: ``y = h @ Wout + bout``
``bout``            float32, (n_actions,)        output bias
``activation``      str, ()                      ``"tanh"`` or ``"relu"`` (all hidden layers)
``n_hidden``        int64, ()                    ``L``, the number of hidden layers (may be 0)
``obs_dim``         int64, ()                    observation length (checked against the env)
``n_actions``       int64, ()                    number of actions (52)
``output``          str, ()                      ``"logits"`` (PPO, MaskablePPO: actor logits)
                                                 or ``"q_values"`` (DQN)
``algo``            str, ()                      ``"maskable_ppo"``, ``"ppo"`` or ``"dqn"``
``env_id``          str, ()                      e.g. ``"attgym/ConstrainedSlew-v0"``
``env_kwargs_json`` str, ()                      JSON of the training env's keyword arguments
``meta_json``       str, ()                      JSON: seed, timesteps, package versions, ...
``format``          str, ()                      ``"attgym-mlp-policy"``
``format_version``  int64, ()                    1 (2 with ``prior_starts``)
``obs_mean``        float32, (obs_dim,)          optional: observation normalisation (below)
``obs_var``         float32, (obs_dim,)          optional
``obs_clip``        float32, ()                  optional
``obs_epsilon``     float32, ()                  optional
``prior_starts``    int64, (k,)                  version 2: start of each prior block in the
                                                 raw observation
``prior_weights``   float32, (k,)                version 2: weight of each prior block
==================  ===========================  ==============================================

``format_version`` is 1 for a file without ``prior_starts`` and ``prior_weights``, 2 for
a file with them (a model with :class:`training.prior_policy.PriorActorCriticPolicy`;
``meta_json`` then names the blocks, ``prior_blocks``).

Forward pass (``x`` the float32 observation, ``mask`` the bool action mask
``info["action_mask"]`` / ``env.action_masks()``)::

    if "obs_mean" in f:                      # only for runs trained with VecNormalize
        x = clip((x - obs_mean) / sqrt(obs_var + obs_epsilon), -obs_clip, obs_clip)
    h = x
    for i in range(n_hidden):
        h = act(h @ W{i} + b{i})             # act = tanh or relu (max(h, 0))
    y = h @ Wout + bout                      # logits or Q-values
    if "prior_starts" in f:                  # on the raw observation, block order
        y += sum(w * obs[s : s + n_actions] for s, w in zip(prior_starts, prior_weights))
    y[~mask] = -inf
    action = argmax(y)

This is the deterministic action of the exported network: ``model.predict(obs,
action_masks=mask, deterministic=True)`` for MaskablePPO (the tests check that the two
agree), the greedy masked action for PPO and DQN. The layers are the actor path of an
SB3 ``MlpPolicy``: ``mlp_extractor.policy_net`` then ``action_net`` (PPO,
MaskablePPO), or ``q_net.q_net`` (DQN); the value network is not exported. Only
``FlattenExtractor`` features (1-D ``Box`` observations) and ``Tanh``/``ReLU``
activations are supported; anything else is refused.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.constants import ENV_ID
from attgym.io import package_versions as _package_versions
from attgym.policies import MLPPolicy
from attgym.policies.npz import NPZ_FORMAT as FORMAT
from attgym.policies.npz import NPZ_FORMAT_VERSION as FORMAT_VERSION
from attgym.policies.npz import write_npz

__all__ = ["FORMAT", "FORMAT_VERSION", "NpzPolicy", "export_npz", "package_versions"]


#: Activations supported by the format, by torch module class name.
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}

#: Algorithm names by SB3 class name.
_ALGO_NAMES = {
    "MaskablePPO": "maskable_ppo",
    "LeanMaskablePPO": "maskable_ppo",
    "PPO": "ppo",
    "DQN": "dqn",
}

_DISTRIBUTIONS = (
    "attgym",
    "stable-baselines3",
    "sb3-contrib",
    "torch",
    "gymnasium",
    "numpy",
)


def package_versions() -> dict[str, str | None]:
    """Versions of Python and of the packages a training run depends on.

    Returns
    -------
    dict of str to str or None
        ``{"python": ..., "attgym": ..., "stable-baselines3": ..., ...}``; ``None`` for a
        package that is not installed.
    """
    return _package_versions(_DISTRIBUTIONS)


def _sequential_layers(seq: Any, where: str) -> tuple[list[Any], str | None]:
    """Linear layers of an ``nn.Sequential`` of ``Linear, act, Linear, act, ...``."""
    import torch.nn as nn

    linears: list[Any] = []
    acts: set[str] = set()
    expect_linear = True
    for mod in seq:
        if isinstance(mod, nn.Linear):
            if not expect_linear:
                raise ValueError(f"{where}: two Linear layers without an activation between them")
            linears.append(mod)
            expect_linear = False
        elif type(mod).__name__ in _ACTIVATIONS:
            if expect_linear:
                raise ValueError(f"{where}: an activation without a Linear layer before it")
            acts.add(_ACTIVATIONS[type(mod).__name__])
            expect_linear = True
        else:
            raise ValueError(
                f"{where}: unsupported module {type(mod).__name__}; the npz format holds "
                f"Linear layers with activations {sorted(_ACTIVATIONS.values())} only"
            )
    if len(acts) > 1:
        raise ValueError(f"{where}: mixed activations {sorted(acts)}")
    return linears, (acts.pop() if acts else None)


def _actor_layers(model: Any) -> tuple[list[Any], Any, str | None, str, Any]:
    """Hidden Linear layers, output layer, activation, output kind, features extractor."""
    from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy

    policy = model.policy
    if isinstance(policy, ActorCriticPolicy | MaskableActorCriticPolicy):
        seq = policy.mlp_extractor.policy_net
        hidden, act = _sequential_layers(seq, "policy_net")
        # create_mlp puts an activation after every hidden Linear layer of policy_net.
        if sum(type(m).__name__ in _ACTIVATIONS for m in seq) != len(hidden):
            raise ValueError("policy_net: every Linear layer must be followed by an activation")
        return hidden, policy.action_net, act, "logits", policy.pi_features_extractor
    if isinstance(policy, DQNPolicy):
        seq = policy.q_net.q_net
        layers, act = _sequential_layers(seq, "q_net")
        if not layers:
            raise ValueError("q_net has no Linear layer")
        if sum(type(m).__name__ in _ACTIVATIONS for m in seq) != len(layers) - 1:
            raise ValueError("q_net: the output layer must not be followed by an activation")
        return layers[:-1], layers[-1], act, "q_values", policy.q_net.features_extractor
    raise TypeError(
        f"cannot export a {type(policy).__name__}: only ActorCriticPolicy (PPO), "
        "MaskableActorCriticPolicy (MaskablePPO) and DQNPolicy are supported"
    )


def _obs_normalisation(vec_normalize: Any) -> dict[str, NDArray[Any]]:
    if vec_normalize is None or not getattr(vec_normalize, "norm_obs", False):
        return {}
    rms = vec_normalize.obs_rms
    return {
        "obs_mean": np.asarray(rms.mean, dtype=np.float32),
        "obs_var": np.asarray(rms.var, dtype=np.float32),
        "obs_clip": np.asarray(vec_normalize.clip_obs, dtype=np.float32),
        "obs_epsilon": np.asarray(vec_normalize.epsilon, dtype=np.float32),
    }


def export_npz(
    model: Any,
    path: str | os.PathLike[str],
    *,
    env_id: str = ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    algo: str | None = None,
    meta: Mapping[str, Any] | None = None,
    vec_normalize: Any = None,
) -> Path:
    """Write the actor network of an SB3 model as a weights-only ``.npz`` (atomically).

    Parameters
    ----------
    model : stable_baselines3 PPO or DQN, or sb3_contrib MaskablePPO
        A model with an ``MlpPolicy`` (``FlattenExtractor`` features, ``Tanh`` or
        ``ReLU`` activations) on a 1-D ``Box`` observation and ``Discrete`` actions.
    path : path-like
        Destination, conventionally ``policy.npz`` (used as given: no suffix is added).
    env_id : str
        Environment id stored with the weights.
    env_kwargs : mapping, optional
        The training environment's keyword arguments (JSON-able); stored as JSON.
    algo : str, optional
        ``"maskable_ppo"``, ``"ppo"`` or ``"dqn"``; default from the model's class.
    meta : mapping, optional
        Extra JSON-able metadata merged into ``meta_json`` (seed, run id, ...). Package
        versions, ``num_timesteps``, ``seed`` and ``net_arch`` are always recorded.
    vec_normalize : stable_baselines3 VecNormalize, optional
        Observation statistics to store (``obs_mean`` etc.) when the model was trained
        with observation normalisation.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    TypeError, ValueError
        For a policy, observation space or layer structure the format cannot represent,
        or a :class:`~training.prior_policy.PriorActorCriticPolicy` trained with
        observation normalisation (its prior reads the normalised observation, the
        format's the raw one).

    Notes
    -----
    A model with :class:`~training.prior_policy.PriorActorCriticPolicy` is written with
    its prior (``prior_starts``, ``prior_weights``; ``format_version`` 2), the block names
    in ``meta_json["prior_blocks"]``, and the policy's observation arguments merged into
    ``env_kwargs`` (they place the blocks).
    """
    from gymnasium import spaces
    from stable_baselines3.common.torch_layers import FlattenExtractor

    from training.prior_policy import PriorActorCriticPolicy
    from training.slot_policy import SlotScorer

    if isinstance(getattr(model.policy, "mlp_extractor", None), SlotScorer):
        return _export_slot(model, path, env_id, env_kwargs, algo, meta, vec_normalize)
    obs_space, act_space = model.observation_space, model.action_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"the npz format needs a 1-D Box observation space, got {obs_space}")
    if not isinstance(act_space, spaces.Discrete):
        raise ValueError(f"the npz format needs a Discrete action space, got {act_space}")
    hidden, out_layer, activation, output, extractor = _actor_layers(model)
    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(
            f"unsupported features extractor {type(extractor).__name__}; the npz format needs "
            "FlattenExtractor (the MlpPolicy default)"
        )
    if algo is None:
        algo = _ALGO_NAMES.get(type(model).__name__)
        if algo is None:
            raise ValueError(f"unknown algorithm {type(model).__name__}; pass algo=")

    layers = [
        (
            lin.weight.detach().cpu().numpy().astype(np.float32).T.copy(),
            lin.bias.detach().cpu().numpy().astype(np.float32).copy(),
        )
        for lin in [*hidden, out_layer]
    ]
    obs_dim, n_actions = int(obs_space.shape[0]), int(act_space.n)
    n_in = obs_dim
    names = [f"W{i}" for i in range(len(hidden))] + ["Wout"]
    for k, (W, _) in zip(names, layers, strict=True):
        if W.shape[0] != n_in:
            raise ValueError(f"{k} has input size {W.shape[0]}, expected {n_in}")
        n_in = W.shape[1]
    if n_in != n_actions:
        raise ValueError(f"the output layer has {n_in} outputs, expected {n_actions}")

    info: dict[str, Any] = {
        "seed": getattr(model, "seed", None),
        "num_timesteps": int(getattr(model, "num_timesteps", 0)),
        "policy_class": type(model.policy).__name__,
        "hidden_sizes": [int(W.shape[1]) for W, _ in layers[:-1]],
        "versions": package_versions(),
    }
    kw = dict(env_kwargs or {})
    normalisation = _obs_normalisation(vec_normalize)
    prior: dict[str, NDArray[Any]] = {}
    policy = model.policy
    if isinstance(policy, PriorActorCriticPolicy):
        if normalisation:
            raise ValueError(
                "cannot export a PriorActorCriticPolicy trained with observation "
                "normalisation (VecNormalize norm_obs=True): its prior reads the normalised "
                "observation, the npz format's prior the raw one"
            )
        prior = {
            "prior_starts": np.asarray(policy.prior_starts, dtype=np.int64),
            "prior_weights": policy.prior_weights.detach().cpu().numpy().astype(np.float32),
        }
        info["prior_blocks"] = list(policy.prior_blocks)
        kw.update(policy.observation)
    if meta:
        info.update(dict(meta))
    return write_npz(
        path,
        layers,
        activation=activation or "tanh",
        output=output,
        algo=algo,
        env_id=env_id,
        env_kwargs=kw,
        meta=info,
        normalisation=normalisation,
        **prior,
    )


def _export_slot(
    model: Any,
    path: str | os.PathLike[str],
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    algo: str | None,
    meta: Mapping[str, Any] | None,
    vec_normalize: Any,
) -> Path:
    """:func:`export_npz` of an action-scoring policy (format ``attgym-slot-policy``)."""
    from attgym.policies.slot import SlotPolicy

    if vec_normalize is not None:
        raise ValueError("the slot policy format stores no observation normalisation")
    scorer = model.policy.mlp_extractor
    info: dict[str, Any] = {
        "seed": getattr(model, "seed", None),
        "num_timesteps": int(getattr(model, "num_timesteps", 0)),
        "policy_class": type(model.policy).__name__,
        "versions": package_versions(),
        **dict(meta or {}),
    }
    kw = dict(env_kwargs or {})
    kw.update(model.policy._slot_kwargs["observation"])
    pol = SlotPolicy(
        scorer.numpy_weights(),
        kw,
        env_id=env_id,
        algo=algo or _ALGO_NAMES.get(type(model).__name__, ""),
        meta=info,
    )
    return pol.to_npz(path)


class NpzPolicy:
    """An exported policy's forward pass: :class:`attgym.policies.MLPPolicy` (one reader, one MLP).

    Parameters
    ----------
    path : path-like
        A file written by :func:`export_npz`.

    Attributes
    ----------
    weights : list of (ndarray, ndarray)
        ``(W, b)`` of the hidden layers, then of the output layer; ``W`` shaped (in, out).
    activation : str
    obs_dim, n_actions : int
    output : str
        ``"logits"`` or ``"q_values"``.
    algo, env_id : str
    env_kwargs, meta : dict
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        pol = MLPPolicy.from_npz(path)
        self.policy = pol
        self.weights = [(W.T, b) for W, b in zip(pol.weights, pol.biases, strict=True)]
        self.activation = pol.activations[0] if pol.activations else "tanh"
        self.obs_dim = pol.obs_dim
        self.n_actions = pol.n_actions
        self.output = pol.output
        self.algo = pol.algo
        self.env_id = pol.env_id
        self.env_kwargs: dict[str, Any] = dict(pol.training_env_kwargs)
        self.meta: dict[str, Any] = dict(pol.meta)

    def forward(self, obs: ArrayLike) -> NDArray[np.float32]:
        """Logits (or Q-values) of one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``."""
        return np.asarray(self.policy.logits(np.asarray(obs, dtype=np.float32)), dtype=np.float32)

    def predict(self, obs: ArrayLike, action_mask: ArrayLike | None = None) -> NDArray[np.int64]:
        """Greedy action: ``argmax`` of the outputs with masked actions at ``-inf``.

        Parameters
        ----------
        obs : array_like, shape (obs_dim,) or (n, obs_dim)
        action_mask : array_like of bool, shape (n_actions,) or (n, n_actions), optional
            Valid actions; ``None`` = all valid.

        Returns
        -------
        ndarray of int64
            Shape ``()`` for one observation, ``(n,)`` for a batch.
        """
        y = self.forward(obs)
        if action_mask is not None:
            mask = np.asarray(action_mask, dtype=bool)
            y = np.where(mask, y, -np.inf)
        return np.asarray(np.argmax(y, axis=-1), dtype=np.int64)
