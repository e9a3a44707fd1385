"""The action-scoring network as an SB3 policy that MaskablePPO trains unchanged.

:class:`SlotActorCriticPolicy` is sb3-contrib's ``MaskableActorCriticPolicy`` whose actor
is :class:`SlotScorer`: the 52 logits are the scores of one shared network applied to
each link slot's features and the episode's context (the network of
:mod:`attgym.policies.slot`, which evaluates the exported weights in NumPy). The critic is
an MLP over the whole observation. In a hyperparameter block::

    policy: 'SlotPolicy'
    policy_kwargs: "dict(ctx_width=64, slot_arch=[32, 16], vf_arch=[256, 256])"

(:func:`training.utils.build_model` resolves the name; the observation's layout comes
from the block's ``env_kwargs`` and the environment's defaults,
:func:`training.prior_policy.with_observation`).
``training.export.export_npz`` writes the actor's weights as an ``attgym-slot-policy``
``.npz``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from torch import nn

from attgym.core.grid import N_SLOTS
from attgym.policies.base import OBSERVATION_ENV_KWARGS
from attgym.policies.slot import slot_directions, slot_layout

__all__ = ["SlotActorCriticPolicy", "SlotScorer"]


class SlotScorer(nn.Module):
    """Actor (52 slot scores) and critic latent of the action-scoring policy.

    Parameters
    ----------
    feature_dim : int
        Observation size.
    observation : mapping
        The observation-shaping environment arguments (:func:`attgym.policies.slot.slot_layout`).
    ctx_width : int
        Width ``Hc`` of the context code.
    slot_arch : sequence of two int
        Widths ``H1``, ``H2`` of the shared scorer.
    vf_arch : sequence of int
        The critic MLP's widths.
    """

    def __init__(
        self,
        feature_dim: int,
        observation: Mapping[str, Any],
        ctx_width: int = 64,
        slot_arch: Sequence[int] = (32, 16),
        vf_arch: Sequence[int] = (256, 256),
    ) -> None:
        super().__init__()
        lay = slot_layout(observation)
        if lay.obs_dim != feature_dim:
            raise ValueError(
                f"the observation arguments {dict(observation)} give {lay.obs_dim} entries, "
                f"the environment {feature_dim}: pass the training environment's max_cones, "
                "turn_features, rollout_features and feasibility_features"
            )
        if len(slot_arch) != 2:
            raise ValueError(f"slot_arch={list(slot_arch)} must give two widths (H1, H2)")
        self.register_buffer("ctx_idx", torch.as_tensor(lay.ctx_idx))
        self.register_buffer("slot_idx", torch.as_tensor(lay.slot_idx.T.copy()))  # (52, k)
        self.register_buffer("dirs", torch.as_tensor(slot_directions(), dtype=torch.float32))
        k = lay.slot_idx.shape[0]
        h1, h2 = (int(w) for w in slot_arch)
        self.ctx = nn.Linear(lay.ctx_idx.size, int(ctx_width))
        self.l1 = nn.Linear(k + 4 + int(ctx_width), h1)
        self.l2 = nn.Linear(h1, h2)
        self.out = nn.Linear(h2, 1)
        vf: list[nn.Module] = []
        n = feature_dim
        for w in vf_arch:
            vf += [nn.Linear(n, int(w)), nn.Tanh()]
            n = int(w)
        self.vf = nn.Sequential(*vf)
        self.latent_dim_pi = N_SLOTS
        self.latent_dim_vf = n

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        """Scores of the 52 slots, (B, 52)."""
        hc = torch.tanh(self.ctx(features[:, self.ctx_idx]))
        xs = features[:, self.slot_idx]  # (B, 52, k)
        B = features.shape[0]
        z = torch.cat(
            [xs, self.dirs.expand(B, -1, -1), hc[:, None, :].expand(-1, N_SLOTS, -1)], dim=-1
        )
        h = torch.tanh(self.l2(torch.tanh(self.l1(z))))
        return self.out(h).squeeze(-1)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        """The critic's latent, (B, latent_dim_vf)."""
        return self.vf(features)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actor scores and critic latent."""
        return self.forward_actor(features), self.forward_critic(features)

    def numpy_weights(self) -> dict[str, np.ndarray]:
        """The actor's weights for :class:`attgym.policies.SlotPolicy` (torch layout)."""

        def a(t: torch.Tensor) -> np.ndarray:
            return t.detach().cpu().numpy().astype(np.float64)

        return {
            "ctx_W": a(self.ctx.weight), "ctx_b": a(self.ctx.bias),
            "W1": a(self.l1.weight), "b1": a(self.l1.bias),
            "W2": a(self.l2.weight), "b2": a(self.l2.bias),
            "Wo": a(self.out.weight), "bo": a(self.out.bias),
        }  # fmt: skip


class SlotActorCriticPolicy(MaskableActorCriticPolicy):
    """MaskableActorCriticPolicy with the action-scoring actor (:class:`SlotScorer`).

    Parameters
    ----------
    observation : mapping
        The observation-shaping environment arguments (required).
    ctx_width, slot_arch, vf_arch
        :class:`SlotScorer`'s widths.
    *args, **kwargs
        As ``MaskableActorCriticPolicy`` (``net_arch`` is not used).
    """

    def __init__(
        self,
        *args: Any,
        observation: Mapping[str, Any] | None = None,
        ctx_width: int = 64,
        slot_arch: Sequence[int] = (32, 16),
        vf_arch: Sequence[int] = (256, 256),
        **kwargs: Any,
    ) -> None:
        if observation is None:
            raise ValueError(
                "SlotPolicy needs policy_kwargs observation=dict(max_cones=..., "
                "turn_features=..., rollout_features=..., feasibility_features=...)"
            )
        self._slot_kwargs = {
            "observation": {k: observation[k] for k in OBSERVATION_ENV_KWARGS if k in observation},
            "ctx_width": int(ctx_width),
            "slot_arch": [int(w) for w in slot_arch],
            "vf_arch": [int(w) for w in vf_arch],
        }
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = SlotScorer(self.features_dim, **self._slot_kwargs)  # type: ignore[assignment]

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = nn.Identity()  # the scores are the logits
        if self.ortho_init:  # a small output layer, as SB3's action_net (gain 0.01)
            scorer = self.mlp_extractor
            assert isinstance(scorer, SlotScorer)
            nn.init.orthogonal_(scorer.out.weight, gain=0.01)
            nn.init.zeros_(scorer.out.bias)
        self.optimizer = self.optimizer_class(  # without the replaced action_net's weights
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self._slot_kwargs)
        return data
