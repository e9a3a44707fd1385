"""MaskablePPO's MLP policy with a learnable linear prior on the logits.

:class:`PriorActorCriticPolicy` is sb3-contrib's ``MaskableActorCriticPolicy`` whose
logits are the MLP head's plus a weighted sum of per-action blocks of the observation::

    logits = action_net(latent_pi) + sum_j w_j * obs[:, block_j]      # (B, 52)

where each ``block_j`` is one of the observation's per-action blocks (52 entries, one a
link slot: ``slot_progress``, ``slot_turn``, ``slot_link_margin``, ...) and the ``w_j``
are learned with the rest of the network. With ``w`` starting at ``-3`` on
``slot_progress`` (the change of lattice distance to the goal, smaller is better) the
untrained policy already leans towards the greedy link. In a hyperparameter block::

    policy: 'PriorPolicy'
    policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]),
                         prior_blocks=['slot_progress', 'slot_turn'], prior_init=[-3.0, 0.0])"

(:func:`training.utils.build_model` resolves the name; the observation's layout comes
from the block's ``env_kwargs`` and, for the arguments they leave out, from the
environment's own values, :func:`with_observation`). ``training.export.export_npz``
writes the actor as an ``attgym-mlp-policy`` ``.npz`` of version 2, whose
``prior_starts`` and ``prior_weights`` :class:`attgym.policies.MLPPolicy` adds to its
outputs.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib.common.maskable.distributions import MaskableDistribution
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from attgym.core.grid import N_SLOTS
from attgym.envs.observation import observation_layout
from attgym.model.limits import is_bool, is_real
from attgym.policies.base import OBSERVATION_ENV_KWARGS

__all__ = [
    "DEFAULT_PRIOR_BLOCKS",
    "DEFAULT_PRIOR_INIT",
    "OBSERVATION_KEYS",
    "PER_ACTION_BLOCKS",
    "PriorActorCriticPolicy",
    "prior_layout",
    "with_observation",
]

#: Blocks of the default prior, and their initial weights.
DEFAULT_PRIOR_BLOCKS = ("slot_progress", "slot_link_margin", "slot_turn", "slot_goal_turn")
DEFAULT_PRIOR_INIT = (-3.0, 0.0, 0.0, 0.0)

#: Arguments of :func:`attgym.envs.observation.observation_layout` (they place the blocks).
_LAYOUT_KEYS = tuple(inspect.signature(observation_layout).parameters)

#: The keys ``observation`` may have: the layout's arguments and the other
#: observation-shaping environment arguments (``mask_visited``: kept, not used).
OBSERVATION_KEYS = tuple(dict.fromkeys((*_LAYOUT_KEYS, *OBSERVATION_ENV_KWARGS)))

#: The per-action blocks of the observation: ``N_SLOTS`` entries each, one a link slot
#: (the ``slot_*`` blocks of :func:`~attgym.envs.observation.observation_layout`).
PER_ACTION_BLOCKS = tuple(
    name
    for name, s in observation_layout(**{k: True for k in _LAYOUT_KEYS if k != "max_cones"}).items()
    if name.startswith("slot_") and s.stop - s.start == N_SLOTS
)


def _layout_kwargs(observation: Mapping[str, Any]) -> dict[str, Any]:
    """The layout's arguments of ``observation``, checked (unknown keys refused)."""
    if not isinstance(observation, Mapping):
        raise ValueError(
            f"observation={observation!r} must be a mapping of the observation-shaping "
            f"environment arguments ({', '.join(OBSERVATION_KEYS)})"
        )
    unknown = sorted(str(k) for k in observation if k not in OBSERVATION_KEYS)
    if unknown:
        raise ValueError(
            f"observation has keys {unknown} that do not shape the observation; it takes "
            f"{list(OBSERVATION_KEYS)} (the training environment's arguments)"
        )
    return {k: observation[k] for k in _LAYOUT_KEYS if k in observation}


def prior_layout(
    observation: Mapping[str, Any], blocks: Sequence[str]
) -> tuple[int, tuple[int, ...]]:
    """The observation size and the start of each prior block in it.

    Parameters
    ----------
    observation : mapping
        The observation-shaping environment arguments (keys of :data:`OBSERVATION_KEYS`;
        absent ones take :func:`~attgym.envs.observation.observation_layout`'s defaults).
    blocks : sequence of str
        Names of per-action blocks (:data:`PER_ACTION_BLOCKS`), each once.

    Returns
    -------
    obs_dim : int
        Length of the observation vector.
    starts : tuple of int
        Index of each block's first entry; block ``j`` is ``obs[starts[j] : starts[j] +
        52]``.

    Raises
    ------
    ValueError
        If ``observation`` has a key that does not shape the observation, ``blocks`` is a
        string, empty, or has a name twice, or a block is not a per-action block or is
        empty in this observation (the message names the environment argument that adds
        it).
    """
    kwargs = _layout_kwargs(observation)
    if isinstance(blocks, str) or not isinstance(blocks, Sequence):
        raise ValueError(
            f"prior_blocks={blocks!r} must be a sequence of block names, e.g. "
            f"{list(DEFAULT_PRIOR_BLOCKS)}"
        )
    names = list(blocks)
    if not names:
        raise ValueError("prior_blocks=[] is empty: name at least one block (or use MlpPolicy)")
    twice = sorted({b for b in names if names.count(b) > 1})
    if twice:
        raise ValueError(f"prior_blocks={names} names {twice} more than once")
    lay = observation_layout(**kwargs)
    starts: list[int] = []
    for b in names:
        if b not in PER_ACTION_BLOCKS:
            raise ValueError(
                f"prior block {b!r} is not a per-action block of {N_SLOTS} entries; the "
                f"prior takes {list(PER_ACTION_BLOCKS)}"
            )
        s = lay[b]
        if s.stop - s.start != N_SLOTS:
            needs = [k for k in _LAYOUT_KEYS if k != "max_cones" and not kwargs.get(k, False)]
            raise ValueError(
                f"prior block {b!r} is empty in the observation {kwargs} (its environment "
                f"argument is off; one of {needs} adds it)"
            )
        starts.append(int(s.start))
    return max(s.stop for s in lay.values()), tuple(starts)


def _prior_init(values: Sequence[float], n: int) -> list[float]:
    """``values`` as ``n`` finite floats, or a ValueError naming the bad one."""
    if isinstance(values, str) or not isinstance(values, Sequence):
        raise ValueError(f"prior_init={values!r} must be a sequence of numbers")
    if len(values) != n:
        raise ValueError(
            f"prior_init={list(values)} has {len(values)} weights for {n} prior_blocks: give "
            "one initial weight a block"
        )
    out: list[float] = []
    for j, v in enumerate(values):
        if is_bool(v) or not is_real(v) or not math.isfinite(float(v)):
            raise ValueError(f"prior_init[{j}]={v!r} must be a finite number")
        out.append(float(v))
    return out


class PriorActorCriticPolicy(MaskableActorCriticPolicy):
    """``MaskableActorCriticPolicy`` whose logits add a learned linear prior.

    The logits are ``action_net(latent_pi) + prior_logits(obs)``
    (:meth:`prior_logits`) in every path of the policy: :meth:`forward` (rollouts),
    :meth:`evaluate_actions` (the update), :meth:`get_distribution` (``predict``,
    imitation).

    Parameters
    ----------
    *args
        As ``MaskableActorCriticPolicy``: ``observation_space`` (a 1-D ``Box``),
        ``action_space`` (``Discrete(52)``), ``lr_schedule``.
    observation : mapping
        The observation-shaping environment arguments of the training environment
        (required; keys of :data:`OBSERVATION_KEYS`): they place the blocks.
    prior_blocks : sequence of str
        The per-action blocks of the prior (:data:`PER_ACTION_BLOCKS`), each once; each
        must be present in the observation. The default needs ``link_margin_features``
        and ``turn_features``.
    prior_init : sequence of float
        Initial weight of each block (finite; as many as ``prior_blocks``).
    **kwargs
        As ``MaskableActorCriticPolicy`` (``net_arch``, ``activation_fn``, ...).

    Attributes
    ----------
    prior_weights : torch.nn.Parameter, shape (k,)
        The prior's weights, float32, in the optimiser with the other parameters.
    prior_index : torch.Tensor of int64, shape (k, 52)
        Buffer: the observation indices of each block (``start + arange(52)``).

    Raises
    ------
    ValueError
        If ``observation`` is missing or has a key that does not shape the observation,
        a block is not a per-action block, is empty in the observation or is named twice,
        ``prior_init`` does not give one finite weight a block, or the observation
        arguments do not give the observation space's size.
    """

    prior_index: torch.Tensor
    prior_weights: nn.Parameter

    def __init__(
        self,
        *args: Any,
        observation: Mapping[str, Any] | None = None,
        prior_blocks: Sequence[str] = DEFAULT_PRIOR_BLOCKS,
        prior_init: Sequence[float] = DEFAULT_PRIOR_INIT,
        **kwargs: Any,
    ) -> None:
        if observation is None:
            raise ValueError(
                "PriorPolicy needs policy_kwargs observation=dict(max_cones=..., "
                "turn_features=..., rollout_features=..., feasibility_features=..., "
                "link_margin_features=...): the training environment's arguments"
            )
        self._obs_dim, starts = prior_layout(observation, prior_blocks)
        self._prior_starts = starts
        self._prior_kwargs: dict[str, Any] = {
            "observation": {k: observation[k] for k in OBSERVATION_KEYS if k in observation},
            "prior_blocks": [str(b) for b in prior_blocks],
            "prior_init": _prior_init(prior_init, len(starts)),
        }
        super().__init__(*args, **kwargs)

    # -- construction ------------------------------------------------------------------------
    def _build(self, lr_schedule: Any) -> None:
        """Create the prior, then sb3-contrib's networks and the optimiser (with the prior)."""
        space, act = self.observation_space, self.action_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"PriorPolicy needs a 1-D Box observation space, got {space}")
        if not isinstance(act, spaces.Discrete) or int(act.n) != N_SLOTS:
            raise ValueError(f"PriorPolicy needs the Discrete({N_SLOTS}) actions, got {act}")
        if int(space.shape[0]) != self._obs_dim:
            raise ValueError(
                f"the observation arguments {self._prior_kwargs['observation']} give "
                f"{self._obs_dim} entries, the environment {int(space.shape[0])}: pass the "
                "training environment's max_cones, turn_features, rollout_features, "
                "feasibility_features and link_margin_features"
            )
        index = torch.as_tensor(self._prior_starts, dtype=torch.int64)[:, None] + torch.arange(
            N_SLOTS, dtype=torch.int64
        )
        self.register_buffer("prior_index", index)
        self.prior_weights = nn.Parameter(
            torch.tensor(self._prior_kwargs["prior_init"], dtype=torch.float32)
        )
        super()._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self._prior_kwargs)
        return data

    @property
    def observation(self) -> dict[str, Any]:
        """The observation-shaping environment arguments the blocks were placed with."""
        return dict(self._prior_kwargs["observation"])

    @property
    def prior_blocks(self) -> tuple[str, ...]:
        """Names of the prior's blocks, in weight order."""
        return tuple(self._prior_kwargs["prior_blocks"])

    @property
    def prior_starts(self) -> tuple[int, ...]:
        """Start of each block in the raw observation, in weight order."""
        return tuple(int(s) for s in self.prior_index[:, 0].tolist())

    # -- the logits --------------------------------------------------------------------------
    def prior_logits(self, obs: torch.Tensor) -> torch.Tensor:
        """The prior's term of the logits, ``sum_j w_j * obs[:, block_j]``.

        Parameters
        ----------
        obs : torch.Tensor, shape (B, obs_dim)
            Observations as the policy receives them.

        Returns
        -------
        torch.Tensor, shape (B, 52)
            ``w_0 x_0 + w_1 x_1 + ...`` summed in block order, in the weights' dtype (the
            order of :class:`attgym.policies.MLPPolicy`'s prior, elementwise operations
            only).

        Raises
        ------
        TypeError
            If ``obs`` is not a tensor (a dict observation).
        ValueError
            If ``obs`` is not (B, obs_dim).
        """
        if not isinstance(obs, torch.Tensor):
            raise TypeError(f"prior_logits takes a tensor observation, got {type(obs).__name__}")
        if obs.ndim != 2 or int(obs.shape[1]) != self._obs_dim:
            raise ValueError(
                f"prior_logits takes observations of shape (B, {self._obs_dim}), got "
                f"{tuple(obs.shape)}"
            )
        w = self.prior_weights
        x = obs[:, self.prior_index].to(w.dtype)  # (B, k, 52)
        acc = x[:, 0] * w[0]
        for j in range(1, int(w.shape[0])):
            acc = acc + x[:, j] * w[j]
        return acc

    def _distribution(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> MaskableDistribution:
        """The action distribution of the logits ``action_net(latent_pi) + prior_logits(obs)``."""
        logits = self.action_net(latent_pi) + self.prior_logits(obs)
        return self.action_dist.proba_distribution(action_logits=logits)

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor) -> MaskableDistribution:
        """Refused: the prior needs the observation (:meth:`forward`, :meth:`get_distribution`)."""
        raise TypeError(
            "PriorActorCriticPolicy's logits need the observation (the prior); use forward, "
            "evaluate_actions or get_distribution"
        )

    def _latents(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actor and critic latents (sb3-contrib's order of operations)."""
        features = self.extract_features(obs)
        if self.share_features_extractor:
            latent_pi, latent_vf = self.mlp_extractor(features)
        else:
            pi_features, vf_features = features
            latent_pi = self.mlp_extractor.forward_actor(pi_features)
            latent_vf = self.mlp_extractor.forward_critic(vf_features)
        return latent_pi, latent_vf

    def forward(
        self,
        obs: torch.Tensor,
        deterministic: bool = False,
        action_masks: np.ndarray | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Actions, values and log-probabilities (sb3-contrib's ``forward`` with the prior).

        Parameters
        ----------
        obs : torch.Tensor, shape (B, obs_dim)
        deterministic : bool
            The most likely action instead of a sample.
        action_masks : ndarray of bool, shape (B, 52), optional

        Returns
        -------
        actions : torch.Tensor, shape (B,)
        values : torch.Tensor, shape (B, 1)
        log_prob : torch.Tensor, shape (B,)
        """
        latent_pi, latent_vf = self._latents(obs)
        values = self.value_net(latent_vf)
        distribution = self._distribution(latent_pi, obs)
        if action_masks is not None:
            distribution.apply_masking(action_masks)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        return actions, values, log_prob

    def evaluate_actions(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        action_masks: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Values, log-probabilities and entropies of ``actions`` (with the prior).

        Parameters
        ----------
        obs : torch.Tensor, shape (B, obs_dim)
        actions : torch.Tensor, shape (B,)
        action_masks : torch.Tensor or ndarray of bool, shape (B, 52), optional

        Returns
        -------
        values : torch.Tensor, shape (B, 1)
        log_prob : torch.Tensor, shape (B,)
        entropy : torch.Tensor, shape (B,)
        """
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(latent_pi, obs)
        if action_masks is not None:
            distribution.apply_masking(action_masks)
        log_prob = distribution.log_prob(actions)
        values = self.value_net(latent_vf)
        return values, log_prob, distribution.entropy()

    def get_distribution(
        self, obs: PyTorchObs, action_masks: np.ndarray | None = None
    ) -> MaskableDistribution:
        """The masked action distribution of ``obs`` (with the prior; ``predict`` uses it).

        Parameters
        ----------
        obs : torch.Tensor, shape (B, obs_dim)
        action_masks : ndarray of bool, shape (B, 52), optional

        Returns
        -------
        MaskableDistribution
        """
        features = super(MaskableActorCriticPolicy, self).extract_features(
            obs, self.pi_features_extractor
        )
        latent_pi = self.mlp_extractor.forward_actor(features)
        distribution = self._distribution(latent_pi, obs)  # type: ignore[arg-type]
        if action_masks is not None:
            distribution.apply_masking(action_masks)
        return distribution


def with_observation(
    policy_kwargs: Mapping[str, Any], env_kwargs: Mapping[str, Any], env: VecEnv | None = None
) -> dict[str, Any]:
    """``policy_kwargs`` with ``observation`` taken from ``env_kwargs`` if absent.

    The layout both ``PriorPolicy`` and ``SlotPolicy`` are built for
    (:func:`training.utils.build_model`).

    Parameters
    ----------
    policy_kwargs : mapping
        The hyperparameter block's ``policy_kwargs``.
    env_kwargs : mapping
        The training environment's arguments; those of :data:`OBSERVATION_KEYS` are kept.
    env : VecEnv, optional
        The training environments: a layout argument absent from ``env_kwargs`` is read
        from their attributes (the environment's default, e.g. ``turn_features`` of an
        environment id that turns it on), where they have it.

    Returns
    -------
    dict
    """
    out = dict(policy_kwargs)
    if "observation" not in out:
        obs = {k: env_kwargs[k] for k in OBSERVATION_KEYS if k in env_kwargs}
        for k in _LAYOUT_KEYS:
            if k in obs or env is None or not env.has_attr(k):  # has_attr: safe in subprocs
                continue
            value = env.get_attr(k, indices=[0])[0]
            obs[k] = int(value) if k == "max_cones" else bool(value)
        out["observation"] = obs
    return out
