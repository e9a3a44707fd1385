"""An action-scoring policy (:class:`SlotPolicy`): one shared network scores every link.

The MLP policy (:class:`~attgym.policies.MLPPolicy`) maps the whole observation to 52
logits with a separate output weight per link slot, so what it learns about one slot
does not carry to another. :class:`SlotPolicy` scores each of the 52 candidate links
with the *same* weights, from that link's own features and the episode's context:

* context ``c``: every observation entry that is not a per-slot block nor the mask
  (attitudes, rates, wheels, inertia, cone rows, progress), encoded once,
  ``h_c = tanh(W_c c + b_c)`` (width ``Hc``);
* per link ``a``: its entries of every per-slot block the observation has
  (:data:`SLOT_BLOCKS`: progress, turns, rollout cost, rank, hints and link margin), and a fixed
  description of the slot, the unit lattice offset and whether it leads into the
  antipodal key (:func:`slot_directions`);
* ``score_a = w_o . tanh(W_2 tanh(W_1 [x_a, d_a, h_c] + b_1) + b_2) + b_o``; the action is
  the masked argmax (ties to the lower index).

The forward pass is one compiled call for a batch of observations, each sum in a fixed
order, so a batch gives exactly the actions of the rows one at a time and the bits do
not depend on the BLAS build. ``training/slot_policy.py`` holds the same network as an
SB3 policy that MaskablePPO trains; ``training.export.export_npz`` writes its
weights-only ``.npz`` (format ``attgym-slot-policy``), read here by
:meth:`SlotPolicy.from_npz`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from attgym.constants import ENV_ID
from attgym.core.grid import N_SLOTS, OFFSETS
from attgym.policies.base import OBSERVATION_ENV_KWARGS, BoolArray, Policy, PolicyError
from attgym.policies.mlp import affine_into
from attgym.policies.npz import (
    SLOT_NPZ_FORMAT,
    SLOT_NPZ_FORMAT_VERSION,
    check_floats,
    check_format,
    load_arrays,
    read_header,
    write_policy_npz,
)

__all__ = [
    "SLOT_BLOCKS",
    "SLOT_NPZ_FORMAT",
    "SLOT_NPZ_FORMAT_VERSION",
    "SlotLayout",
    "SlotPolicy",
    "slot_directions",
    "slot_layout",
]

#: The per-slot blocks of the observation that the scorer reads, in this order (those
#: the environment's arguments leave empty are skipped).
SLOT_BLOCKS = (
    "slot_progress",
    "slot_turn",
    "slot_goal_turn",
    "slot_rollout",
    "slot_rollout_rank",
    "slot_rollout_best",
    "slot_rollout_feasible_best",
    "slot_link_margin",
)

#: Names of the weight arrays, torch ``Linear`` layout (out, in).
_WEIGHTS = ("ctx_W", "ctx_b", "W1", "b1", "W2", "b2", "Wo", "bo")


def slot_directions() -> NDArray[np.float64]:
    """Fixed description of each link slot, shape (52, 4).

    Columns 0-2: the unit lattice offset of the slot (slots ``s`` and ``s + 26`` share
    it); column 3: 1 for the slots that lead into the antipodal key (26..51), else 0.
    """
    off = OFFSETS.astype(np.float64)
    unit = off / np.linalg.norm(off, axis=1, keepdims=True)
    d = np.zeros((N_SLOTS, 4))
    d[:26, :3] = unit
    d[26:, :3] = unit
    d[26:, 3] = 1.0
    return d


@dataclass(frozen=True)
class SlotLayout:
    """Where the scorer's inputs are in the observation.

    Attributes
    ----------
    obs_dim : int
    ctx_idx : ndarray of int64, shape (C,)
        The context entries.
    slot_idx : ndarray of int64, shape (k, 52)
        ``slot_idx[i, a]``: the entry of block ``blocks[i]`` for slot ``a``.
    blocks : tuple of str
        The per-slot blocks present (a subsequence of :data:`SLOT_BLOCKS`).
    """

    obs_dim: int
    ctx_idx: NDArray[np.int64]
    slot_idx: NDArray[np.int64]
    blocks: tuple[str, ...]


def slot_layout(env_kwargs: Mapping[str, Any]) -> SlotLayout:
    """The :class:`SlotLayout` of the observation shaped by ``env_kwargs``.

    Parameters
    ----------
    env_kwargs : mapping
        The observation-shaping arguments (:data:`OBSERVATION_ENV_KWARGS`;
        ``max_cones`` defaults to 8).
    """
    from attgym.envs.observation import observation_layout

    lay = observation_layout(
        int(env_kwargs.get("max_cones", 8)),
        bool(env_kwargs.get("turn_features", False)),
        bool(env_kwargs.get("rollout_features", False)),
        bool(env_kwargs.get("feasibility_features", False)),
        bool(env_kwargs.get("link_margin_features", False)),
    )
    blocks = tuple(b for b in SLOT_BLOCKS if lay[b].stop > lay[b].start)
    D = max(s.stop for s in lay.values())
    per_slot = np.zeros(D, dtype=bool)
    for b in (*blocks, "action_mask"):
        per_slot[lay[b]] = True
    slot_idx = np.stack([np.arange(lay[b].start, lay[b].stop) for b in blocks]).astype(np.int64)
    return SlotLayout(D, np.flatnonzero(~per_slot).astype(np.int64), slot_idx, blocks)


@njit(cache=True)
def _dense_into(
    h: NDArray[np.float64],
    Wt: NDArray[np.float64],
    b: NDArray[np.float64],
    out: NDArray[np.float64],
    act: bool,
) -> None:  # pragma: no cover - compiled
    """``out = act(h @ Wt + b)`` (``Wt`` (in, out)), sums in input order (:func:`affine_into`)."""
    affine_into(h, Wt, b, out)
    n_out = Wt.shape[1]
    if act:
        for o in range(n_out):
            out[o] = np.tanh(out[o])


@njit(cache=True)
def _slot_scores(
    X: NDArray[np.float64],
    ctx_idx: NDArray[np.int64],
    slot_idx: NDArray[np.int64],
    dirs: NDArray[np.float64],
    ctx_Wt: NDArray[np.float64],
    ctx_b: NDArray[np.float64],
    W1t: NDArray[np.float64],
    b1: NDArray[np.float64],
    W2t: NDArray[np.float64],
    b2: NDArray[np.float64],
    wo: NDArray[np.float64],
    bo: float,
    mask: NDArray[np.bool_],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """``out[r, a]`` = the score of slot ``a`` for observation ``X[r]`` (module doc).

    ``W1t`` (in, out) has the rows of the slot inputs first (``k`` block entries, 4
    direction entries), then those of the context code. Only the slots where
    ``mask[r, a]`` are scored (the others get ``-inf``): a slot's score does not depend on
    the others', so the valid ones cost the same with or without the rest.
    """
    k = slot_idx.shape[0]
    n_ctx = ctx_idx.shape[0]
    Hc = ctx_Wt.shape[1]
    H1 = W1t.shape[1]
    H2 = W2t.shape[1]
    c = np.empty(n_ctx)
    hc = np.empty(Hc)
    base = np.empty(H1)
    z1 = np.empty(H1)
    z2 = np.empty(H2)
    n_in = k + dirs.shape[1]
    for r in range(X.shape[0]):
        x = X[r]
        for i in range(n_ctx):
            c[i] = x[ctx_idx[i]]
        _dense_into(c, ctx_Wt, ctx_b, hc, True)
        # the context's part of layer 1, common to every slot
        _dense_into(hc, W1t[n_in:], b1, base, False)
        for a in range(N_SLOTS):
            if not mask[r, a]:
                out[r, a] = -np.inf
                continue
            for o in range(H1):
                z1[o] = base[o]
            for i in range(n_in):
                v = x[slot_idx[i, a]] if i < k else dirs[a, i - k]
                if v != 0.0:
                    for o in range(H1):
                        z1[o] += v * W1t[i, o]
            for o in range(H1):
                z1[o] = np.tanh(z1[o])
            _dense_into(z1, W2t, b2, z2, True)
            s = bo
            for o in range(H2):
                s += z2[o] * wo[o]
            out[r, a] = s


@njit(cache=True)
def _masked_argmax_rows(
    z: NDArray[np.float64], mask: NDArray[np.bool_], out: NDArray[np.int64]
) -> None:  # pragma: no cover - compiled
    """Per row, the index of the largest ``z`` where ``mask`` (-1 if none); ties to the lower."""
    for r in range(z.shape[0]):
        best = -1
        for a in range(z.shape[1]):
            if mask[r, a] and (best < 0 or z[r, a] > z[r, best]):
                best = a
        out[r] = best


class SlotPolicy(Policy):
    """The action-scoring policy in NumPy (compiled; module doc).

    Parameters
    ----------
    weights : mapping of str to ndarray
        ``ctx_W`` (Hc, C), ``ctx_b`` (Hc,), ``W1`` (H1, k + 4 + Hc), ``b1``, ``W2``
        (H2, H1), ``b2``, ``Wo`` (1, H2), ``bo`` (1,): torch ``Linear`` layout; finite
        float32 or float64 (the scores are computed in float64).
    env_kwargs : mapping
        The observation-shaping arguments of the training environment.
    env_id : str
    name, algo : str
    meta : dict, optional

    Raises
    ------
    PolicyError
        If a weight array is missing, not finite float32 or float64 (float16 is
        refused, naming the dtype), or does not fit the observation.
    """

    def __init__(
        self,
        weights: Mapping[str, NDArray[Any]],
        env_kwargs: Mapping[str, Any],
        *,
        env_id: str = ENV_ID,
        name: str = "slot",
        algo: str = "",
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__()
        missing = [k for k in _WEIGHTS if k not in weights]
        if missing:
            raise PolicyError(f"{name}: missing weight arrays {missing}")
        self.name = name
        self.env_id = env_id
        self.algo = algo
        self.meta = dict(meta or {})
        self.env_kwargs = {k: env_kwargs[k] for k in OBSERVATION_ENV_KWARGS if k in env_kwargs}
        self.layout = slot_layout(self.env_kwargs)
        w = {k: check_floats(weights[k], k, name).astype(np.float64) for k in _WEIGHTS}
        k, C = self.layout.slot_idx.shape[0], self.layout.ctx_idx.size
        Hc, H1, H2 = w["ctx_W"].shape[0], w["W1"].shape[0], w["W2"].shape[0]
        want = {
            "ctx_W": (Hc, C), "ctx_b": (Hc,), "W1": (H1, k + 4 + Hc), "b1": (H1,),
            "W2": (H2, H1), "b2": (H2,), "Wo": (1, H2), "bo": (1,),
        }  # fmt: skip
        bad = [f"{n} {w[n].shape} (needs {s})" for n, s in want.items() if w[n].shape != s]
        if bad:
            raise PolicyError(
                f"{name}: weight shapes do not fit the observation of {self.env_kwargs} "
                f"({C} context entries, {k} per-slot blocks): {', '.join(bad)}"
            )
        self.weights = w
        self._args = (
            self.layout.ctx_idx,
            self.layout.slot_idx,
            slot_directions(),
            np.ascontiguousarray(w["ctx_W"].T),
            w["ctx_b"],
            np.ascontiguousarray(w["W1"].T),
            w["b1"],
            np.ascontiguousarray(w["W2"].T),
            w["b2"],
            np.ascontiguousarray(w["Wo"][0]),
            float(w["bo"][0]),
        )

    # -- inference -------------------------------------------------------------------------
    def scores(
        self, observations: NDArray[Any], action_masks: NDArray[Any] | None = None
    ) -> NDArray[np.float64]:
        """Scores of the 52 slots, shape (52,) for one observation or (n, 52) for n.

        With ``action_masks`` (the same leading shape, bool (..., 52)) only the valid
        slots are scored and the others are ``-inf`` (the valid scores are the same).
        """
        X = np.asarray(observations, dtype=np.float64)
        one = X.ndim == 1
        X = np.ascontiguousarray(X.reshape(1, -1) if one else X)
        if X.ndim != 2 or X.shape[1] != self.layout.obs_dim:
            raise PolicyError(
                f"{self.name}: observations of shape {np.shape(observations)}; the policy "
                f"reads {self.layout.obs_dim} entries (environment {self.env_kwargs})"
            )
        if action_masks is None:
            m = np.ones((X.shape[0], N_SLOTS), dtype=bool)
        else:
            m = np.ascontiguousarray(np.asarray(action_masks, dtype=bool).reshape(-1, N_SLOTS))
            if m.shape[0] != X.shape[0]:
                raise PolicyError(
                    f"{self.name}: {m.shape[0]} action masks for {X.shape[0]} observations"
                )
        out = np.empty((X.shape[0], N_SLOTS))
        _slot_scores(X, *self._args, m, out)
        return out[0] if one else out

    def act_batch(
        self, observations: NDArray[Any], action_masks: NDArray[Any]
    ) -> NDArray[np.int64]:
        """Masked argmax of the scores of every row, shape (n,) (the batched environment)."""
        m = np.ascontiguousarray(np.atleast_2d(action_masks), dtype=bool)
        X = np.atleast_2d(observations)
        if m.shape != (X.shape[0], N_SLOTS):
            raise PolicyError(
                f"{self.name}: action masks of shape {m.shape} for {X.shape[0]} observations "
                f"(needs ({X.shape[0]}, {N_SLOTS}))"
            )
        z = self.scores(X, m)
        a = np.empty(z.shape[0], dtype=np.int64)
        _masked_argmax_rows(z, m, a)
        if (a < 0).any():
            r = int(np.flatnonzero(a < 0)[0])
            raise PolicyError(f"{self.name}: the action mask of row {r} allows no action")
        return a

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Masked argmax of the 52 scores (ties to the lower action index)."""
        return int(self.act_batch(np.asarray(observation)[None], np.asarray(action_mask)[None])[0])

    def check_env(self, env: Any) -> None:
        """Check the observation size against ``env``'s."""
        shape = getattr(env.observation_space, "shape", None)
        if shape != (self.layout.obs_dim,):
            raise PolicyError(
                f"{self.name}: reads observations of {self.layout.obs_dim} entries, the "
                f"environment gives {shape}; build it with {self.env_kwargs}"
            )

    # -- files -----------------------------------------------------------------------------
    def to_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the weights-only ``.npz`` (format ``attgym-slot-policy`` v1) atomically.

        Through the one policy writer (:func:`attgym.policies.npz.write_policy_npz`).
        """
        return write_policy_npz(
            path,
            SLOT_NPZ_FORMAT,
            self.weights,
            env_id=self.env_id,
            env_kwargs=self.env_kwargs,
            algo=self.algo,
            meta=self.meta,
        )

    @classmethod
    def from_npz(cls, path: str | os.PathLike[str], name: str | None = None) -> SlotPolicy:
        """Read a weights-only ``.npz`` written by :meth:`to_npz` (no code runs).

        Raises
        ------
        PolicyError
            For a missing or malformed file, another format, or weights that do not fit
            the recorded observation; the message names the file and the array.
        """
        arrays, where = load_arrays(path)
        check_format(arrays, where, SLOT_NPZ_FORMAT)
        header = read_header(arrays, where)
        try:
            return cls(
                {k: arrays[k] for k in _WEIGHTS if k in arrays},
                header.env_kwargs,
                env_id=header.env_id,
                name=name or Path(path).stem,
                algo=header.algo,
                meta=header.meta,
            )
        except PolicyError as exc:
            raise PolicyError(f"{where}: {exc}") from None
