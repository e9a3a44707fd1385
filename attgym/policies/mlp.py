"""The actor MLP in NumPy (:class:`MLPPolicy`): the one forward pass of a learned policy."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from attgym.constants import ENV_ID, ENV_ID_V1, ENV_ID_V2
from attgym.model.limits import real_in
from attgym.policies.base import OBSERVATION_ENV_KWARGS, BoolArray, FloatArray, Policy, PolicyError
from attgym.policies.npz import check_floats, read_npz, write_npz

#: Hidden-layer activations of :class:`MLPPolicy` (their definition; the forward pass is
#: the compiled :func:`_dense`, equal to these to the rounding of the sum).
ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
}

#: :func:`_dense`'s code of each activation (0: identity, the action head).
_ACT_CODES = {"tanh": 1, "relu": 2}


def _env_id_of(env: Any) -> str:
    """The id of an environment built directly (no ``spec``): that of its class."""
    from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
    from attgym.envs.constrained_slew_v2 import ConstrainedSlewEnvV2

    e = getattr(env, "unwrapped", env)
    if isinstance(e, ConstrainedSlewEnvV2):
        return ENV_ID_V2
    return ENV_ID_V1 if isinstance(e, ConstrainedSlewEnvV1) else ENV_ID


def _infer_max_cones(obs_dim: int, env_kwargs: Mapping[str, Any] | None = None) -> int | None:
    """``max_cones`` that gives ``obs_dim`` with the feature blocks of ``env_kwargs``."""
    from attgym.envs.observation import CONE_FIELDS, observation_layout

    kw = env_kwargs or {}
    lay = observation_layout(
        0,
        bool(kw.get("turn_features", False)),
        bool(kw.get("rollout_features", False)),
        bool(kw.get("feasibility_features", False)),
        bool(kw.get("link_margin_features", False)),
    )
    n, r = divmod(obs_dim - max(s.stop for s in lay.values()), CONE_FIELDS)
    return n if r == 0 and n >= 0 else None


#: Largest ``obs_clip`` and ``obs_epsilon`` of the observation normalisation (both are
#: cast to the weights' dtype; float32 holds them without overflow).
OBS_CLIP_MAX = 1e6
OBS_EPSILON_MAX = 1.0


def _normaliser_scalar(name: str, value: Any, hi: float, where: str, *, open_lo: bool) -> float:
    """``obs_clip`` in ``(0, hi]`` or ``obs_epsilon`` in ``[0, hi]``, or a PolicyError."""
    try:
        return real_in(name, value, 0.0, hi, open_lo=open_lo)
    except ValueError as exc:
        raise PolicyError(f"{where}: {exc}") from None


class MLPPolicy(Policy):
    """A deterministic actor MLP evaluated in NumPy (masked argmax of the outputs).

    Parameters
    ----------
    weights : sequence of ndarray
        ``W`` of each layer, hidden layers then the action head, shaped (out, in) as
        torch ``Linear`` weights.
    biases : sequence of ndarray
        ``b`` of each layer, shaped (out,).
    activation : str or sequence of str
        ``"tanh"`` or ``"relu"``, for all hidden layers or one per hidden layer.
    name : str
    env_id : str
        Environment id the policy was trained in.
    env_kwargs : mapping, optional
        Observation-shaping environment arguments (:data:`OBSERVATION_ENV_KWARGS`);
        ``max_cones`` is inferred from the input size when absent.
    obs_mean, obs_var : ndarray, optional
        Observation normalisation (VecNormalize statistics): finite float32 or float64
        arrays of shape (obs_dim,), ``obs_var >= 0`` and ``obs_var + obs_epsilon > 0``.
    obs_clip, obs_epsilon : float
        Clip bound, in ``(0, OBS_CLIP_MAX]``, and variance offset, in
        ``[0, OBS_EPSILON_MAX]``, of the normalisation.
    algo : str
    output : {"logits", "q_values"}
        What the last layer gives (the action is its masked argmax either way).
    meta : dict, optional
        Free metadata (training run, seed, ...).
    training_env_kwargs : dict, optional
        All arguments of the training environment, for the record.
    prior_starts : array_like of int, shape (k,), optional
        Logit prior: the start of each per-action block in the raw observation, each in
        ``[0, obs_dim - n_actions]``.
    prior_weights : ndarray, shape (k,), optional
        Logit prior: the weight of each block, finite float32 or float64 that converts
        to the weights' dtype without loss. Give both or neither.

    Notes
    -----
    The arithmetic runs in the weights' dtype (float32 for exported networks), as
    ``h = act(h @ W.T + b)`` with ``W.T`` stored contiguously: ``training.export.NpzPolicy``
    is this class (one forward pass). With a prior the outputs are ``y + p``,
    ``p = w_0 x_0 + w_1 x_1 + ...`` summed in block order, where ``x_j =
    obs[prior_starts[j] : prior_starts[j] + n_actions]`` is read from the raw observation
    (before any normalisation): the logits of ``training.prior_policy``'s
    ``PriorActorCriticPolicy``.

    Raises
    ------
    PolicyError
        If the layer shapes do not chain, an activation is unknown, a weight or
        normaliser array is not finite float32 or float64 (float16 is refused, naming
        the dtype), a normaliser field is out of its range, or the prior's arrays differ
        in length, a start is out of range or a prior weight is not finite.
    """

    def __init__(
        self,
        weights: list[NDArray[Any]],
        biases: list[NDArray[Any]],
        activation: str | list[str] = "tanh",
        *,
        name: str = "mlp",
        env_id: str = ENV_ID,
        env_kwargs: Mapping[str, Any] | None = None,
        obs_mean: NDArray[Any] | None = None,
        obs_var: NDArray[Any] | None = None,
        obs_clip: float = 10.0,
        obs_epsilon: float = 1e-8,
        algo: str = "",
        output: str = "logits",
        meta: dict[str, Any] | None = None,
        training_env_kwargs: dict[str, Any] | None = None,
        prior_starts: Any = None,
        prior_weights: NDArray[Any] | None = None,
    ) -> None:
        super().__init__()
        where = f"policy {name!r}"
        if len(weights) != len(biases) or not weights:
            raise PolicyError(
                f"{where}: needs as many biases as weights and at least one layer, got "
                f"{len(weights)} weights and {len(biases)} biases"
            )
        Ws = [np.asarray(w) for w in weights]
        bs = [np.asarray(b) for b in biases]
        for m, (W, b) in enumerate(zip(Ws, bs, strict=True)):
            check_floats(W, f"layer {m}: W", where)
            check_floats(b, f"layer {m}: b", where)
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise PolicyError(
                    f"{where}: layer {m}: W must be 2-D (out, in) and b (out,), got W "
                    f"{W.shape} and b {b.shape}"
                )
            if m > 0 and W.shape[1] != Ws[m - 1].shape[0]:
                raise PolicyError(
                    f"{where}: layer {m} takes {W.shape[1]} inputs but layer {m - 1} gives "
                    f"{Ws[m - 1].shape[0]} (W is shaped (out, in), as torch Linear weights)"
                )
        n_hidden = len(Ws) - 1
        acts = [activation] * n_hidden if isinstance(activation, str) else list(activation)
        if len(acts) != n_hidden:
            raise PolicyError(
                f"{where}: {len(acts)} activations for {n_hidden} hidden layers; give one "
                "for all or one per hidden layer"
            )
        for a in acts:
            if a not in ACTIVATIONS:
                raise PolicyError(f"{where}: activation {a!r} is not one of {sorted(ACTIVATIONS)}")
        if output not in ("logits", "q_values"):
            raise PolicyError(f"{where}: output {output!r} is not 'logits' or 'q_values'")
        self.dtype = np.result_type(*Ws, *bs)
        #: Layers as (W.T contiguous (in, out), b), in the compute dtype.
        self._layers = [
            (np.ascontiguousarray(W.T, dtype=self.dtype), np.asarray(b, dtype=self.dtype))
            for W, b in zip(Ws, bs, strict=True)
        ]
        self.activations = acts
        #: :func:`_dense`'s activation code of each layer (the action head: identity).
        self._codes = np.array([_ACT_CODES[a] for a in acts] + [0], dtype=np.int64)
        self._Wts = tuple(Wt for Wt, _ in self._layers)  # homogeneous: one compiled call
        self._bs = tuple(b for _, b in self._layers)
        self._width = max(Wt.shape[1] for Wt in self._Wts)
        self.name = name
        self.env_id = env_id
        self.obs_dim = int(Ws[0].shape[1])
        self.n_actions = int(Ws[-1].shape[0])
        self.algo = algo
        self.output = output
        self.meta = dict(meta or {})
        self.training_env_kwargs = dict(training_env_kwargs or {})
        kw = {k: v for k, v in dict(env_kwargs or {}).items() if k in OBSERVATION_ENV_KWARGS}
        if "max_cones" not in kw:
            mc = _infer_max_cones(self.obs_dim, kw)
            if mc is not None and mc != 8:
                kw["max_cones"] = mc
        self.env_kwargs = kw
        self.obs_clip = _normaliser_scalar("obs_clip", obs_clip, OBS_CLIP_MAX, where, open_lo=True)
        self.obs_epsilon = _normaliser_scalar(
            "obs_epsilon", obs_epsilon, OBS_EPSILON_MAX, where, open_lo=False
        )
        self._norm: tuple[NDArray[Any], NDArray[Any], NDArray[Any]] | None = None
        if (obs_mean is None) != (obs_var is None):
            raise PolicyError(f"{where}: give both obs_mean and obs_var, or neither")
        if obs_mean is not None and obs_var is not None:
            mean, var = (
                check_floats(obs_mean, "obs_mean", where),
                check_floats(obs_var, "obs_var", where),
            )
            for nm, arr in (("obs_mean", mean), ("obs_var", var)):
                if arr.shape != (self.obs_dim,):
                    raise PolicyError(
                        f"{where}: {nm} must have shape ({self.obs_dim},), got {arr.shape}"
                    )
            var_eps = var + np.asarray(self.obs_epsilon, dtype=var.dtype)
            if not (np.all(var >= 0) and np.all(var_eps > 0)):
                k = int(np.flatnonzero(~((var >= 0) & (var_eps > 0)))[0])
                raise PolicyError(
                    f"{where}: obs_var must be >= 0 and obs_var + obs_epsilon > 0 (the "
                    f"observation is divided by its square root); entry {k} is {var[k]} with "
                    f"obs_epsilon={self.obs_epsilon}"
                )
            self._norm = (mean, var, np.sqrt(var_eps))
        self.prior_starts: NDArray[np.int64] | None = None
        self.prior_weights: NDArray[Any] | None = None
        if prior_starts is not None or prior_weights is not None:
            self.prior_starts, self.prior_weights = self._check_prior(
                prior_starts, prior_weights, where
            )

    def _check_prior(
        self, starts: Any, weights: Any, where: str
    ) -> tuple[NDArray[np.int64], NDArray[Any]]:
        """The prior's starts (int64) and weights (the weights' dtype), checked."""
        if starts is None or weights is None:
            raise PolicyError(f"{where}: give both prior_starts and prior_weights, or neither")
        s = np.asarray(starts)
        if s.size == 0:
            raise PolicyError(
                f"{where}: prior_starts is empty; give one start and one weight a block "
                "(same length >= 1), or neither for no prior"
            )
        if s.ndim != 1 or s.dtype.kind not in "iu":
            raise PolicyError(
                f"{where}: prior_starts must be a 1-D integer array, got dtype {s.dtype} "
                f"shape {s.shape}"
            )
        w = check_floats(weights, "prior_weights", where)
        if w.ndim != 1:
            raise PolicyError(f"{where}: prior_weights must be 1-D, got shape {w.shape}")
        if s.size != w.size or s.size == 0:
            raise PolicyError(
                f"{where}: prior_starts and prior_weights must have the same length >= 1 "
                f"(one start and one weight a block), got {s.size} and {w.size}"
            )
        hi = self.obs_dim - self.n_actions
        bad = np.flatnonzero((s < 0) | (s > hi))
        if bad.size:
            j = int(bad[0])
            raise PolicyError(
                f"{where}: prior_starts[{j}]={int(s[j])} must be in [0, {hi}] (obs_dim "
                f"{self.obs_dim} - n_actions {self.n_actions}: the block of {self.n_actions} "
                "entries must fit in the observation)"
            )
        if not np.can_cast(w.dtype, self.dtype, casting="safe"):
            raise PolicyError(
                f"{where}: prior_weights of dtype {w.dtype} would lose precision in the "
                f"weights' dtype {self.dtype}; give them as {self.dtype}"
            )
        return s.astype(np.int64), np.ascontiguousarray(w, dtype=self.dtype)

    @property
    def weights(self) -> list[NDArray[Any]]:
        """``W`` of each layer, (out, in) as torch ``Linear`` weights."""
        return [W.T for W, _ in self._layers]

    @property
    def biases(self) -> list[NDArray[Any]]:
        """``b`` of each layer."""
        return [b for _, b in self._layers]

    # -- loading -----------------------------------------------------------------------------
    @classmethod
    def from_npz(cls, path: str | os.PathLike[str], name: str | None = None) -> MLPPolicy:
        """Read a weights-only ``.npz`` policy (format in :mod:`attgym.policies`).

        Parameters
        ----------
        path : path-like
        name : str, optional
            Solver label; default ``"mlp:<file stem>"``.

        Returns
        -------
        MLPPolicy

        Raises
        ------
        PolicyError
            If the file is missing, not an ``.npz``, holds pickled objects, or an array
            is missing or malformed (:func:`attgym.policies.npz.read_npz`); the message
            names the file and the array.
        """
        p = Path(path)
        f = read_npz(p)
        pol = cls(
            f.weights,
            f.biases,
            f.activation,
            name=name or f"mlp:{p.stem}",
            env_id=f.env_id,
            env_kwargs=f.env_kwargs,
            obs_mean=f.obs_mean,
            obs_var=f.obs_var,
            obs_clip=f.obs_clip,
            obs_epsilon=f.obs_epsilon,
            algo=f.algo,
            output=f.output,
            meta=f.meta,
            training_env_kwargs=f.env_kwargs,
            prior_starts=f.prior_starts,
            prior_weights=f.prior_weights,
        )
        if pol.obs_dim != f.obs_dim or pol.n_actions != f.n_actions:
            raise PolicyError(
                f"policy file {str(p)!r}: the layers map {pol.obs_dim} inputs to "
                f"{pol.n_actions} actions, but obs_dim={f.obs_dim} and "
                f"n_actions={f.n_actions} are recorded"
            )
        return pol

    def to_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the policy as an ``attgym-mlp-policy`` ``.npz`` (:func:`write_npz`).

        Version 1 without a logit prior, version 2 with one.
        """
        if len(set(self.activations)) > 1:
            raise PolicyError(
                f"{self.name}: the npz format has one activation for all hidden layers, this "
                f"network has {self.activations}"
            )
        normalisation = None
        if self._norm is not None:
            mean, var, _ = self._norm
            normalisation = {
                "obs_mean": mean,
                "obs_var": var,
                "obs_clip": np.array(self.obs_clip, dtype=var.dtype),
                "obs_epsilon": np.array(self.obs_epsilon, dtype=var.dtype),
            }
        return write_npz(
            path,
            self._layers,
            activation=self.activations[0] if self.activations else "tanh",
            output=self.output,
            algo=self.algo,
            env_id=self.env_id,
            env_kwargs={**self.training_env_kwargs, **self.env_kwargs},
            meta=self.meta,
            normalisation=normalisation,
            prior_starts=self.prior_starts,
            prior_weights=self.prior_weights,
        )

    # -- acting ------------------------------------------------------------------------------
    def logits(self, observation: NDArray[Any]) -> NDArray[Any]:
        """The last layer's output for one observation (or a batch, leading axis).

        Compiled (:func:`_forward`), one call for the network: each output is the bias
        plus the products summed in input order, in the weights' dtype, so the bits do not
        depend on the BLAS build or the CPU's vector width. A logit prior is added last,
        from the raw observation (:func:`_add_prior`, in block order).
        """
        h = np.asarray(observation, dtype=self.dtype)
        if h.shape[-1] != self.obs_dim:
            raise PolicyError(
                f"{self.name}: observation of size {h.shape[-1]}, the network takes {self.obs_dim}"
            )
        lead = h.shape[:-1]
        raw = np.ascontiguousarray(h.reshape(-1, self.obs_dim))
        h = raw
        if self._norm is not None:
            mean, _, std = self._norm
            h = np.clip((h - mean) / std, -self.obs_clip, self.obs_clip).astype(self.dtype)
        out = np.empty((h.shape[0], self.n_actions), dtype=self.dtype)
        _forward(h, self._Wts, self._bs, self._codes, self._width, out)
        if self.prior_starts is not None and self.prior_weights is not None:
            _add_prior(raw, self.prior_starts, self.prior_weights, out)
        return out.reshape(*lead, self.n_actions)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Masked argmax of the outputs (ties to the lower action index)."""
        z = self.logits(observation)
        mask = np.asarray(action_mask, dtype=bool)
        if mask.shape != z.shape:
            raise PolicyError(
                f"{self.name}: action mask of shape {mask.shape} for {self.n_actions} actions"
            )
        a = _masked_argmax(z, mask)  # argmax(where(mask, z, -inf)), compiled: one call a step
        if a < 0:
            raise PolicyError(f"{self.name}: the action mask allows no action")
        return a

    def check_env(self, env: Any) -> None:
        """Check the input and output sizes against ``env``'s spaces.

        Raises
        ------
        PolicyError
            Naming the sizes and the environment argument that would fix them.
        """
        env_id = getattr(getattr(env, "spec", None), "id", None) or _env_id_of(env)
        if self.env_id != env_id and self.env_id != ENV_ID:
            raise PolicyError(
                f"{self.name}: trained in environment {self.env_id!r}, evaluated in {env_id!r}"
            )
        shape = getattr(env.observation_space, "shape", None)
        if shape is None or len(shape) != 1:
            raise PolicyError(f"{self.name}: needs a flat Box observation space, got {shape}")
        if int(shape[0]) != self.obs_dim:
            hint = ""
            mc = _infer_max_cones(self.obs_dim, self.env_kwargs)
            if mc is not None:
                hint = f" (the network's input fits max_cones={mc})"
            raise PolicyError(
                f"{self.name}: the network takes observations of size {self.obs_dim}, the "
                f"environment gives {int(shape[0])}{hint}"
            )
        n = getattr(env.action_space, "n", None)
        if n is None or int(n) != self.n_actions:
            raise PolicyError(
                f"{self.name}: the network has {self.n_actions} actions, the environment's "
                f"action space is {env.action_space}"
            )


@njit(cache=True)
def _masked_argmax(z: NDArray[Any], mask: BoolArray) -> int:  # pragma: no cover - compiled
    """``argmax(where(mask, z, -inf))`` (the first of equal maxima); -1 if nothing is valid."""
    best = -1
    for a in range(z.shape[0]):
        if mask[a] and (best < 0 or z[a] > z[best]):
            best = a
    return best


@njit(cache=True)
def _add_prior(
    x: NDArray[Any], starts: NDArray[np.int64], w: NDArray[Any], out: NDArray[Any]
) -> None:  # pragma: no cover - compiled
    """``out[r] += w[0] x_0 + w[1] x_1 + ...``, ``x_j = x[r, starts[j] : starts[j] + n_out]``.

    The prior term of each output is summed in block order (``w[0] * x_0`` first) and
    then added to the output, in the arrays' dtype: the bits do not depend on the CPU's
    vector width.
    """
    n_out = out.shape[1]
    k = starts.shape[0]
    for r in range(x.shape[0]):
        for o in range(n_out):
            p = w[0] * x[r, starts[0] + o]
            for j in range(1, k):
                p = p + w[j] * x[r, starts[j] + o]
            out[r, o] = out[r, o] + p


@njit(cache=True)
def affine_into(
    h: NDArray[Any], Wt: NDArray[Any], b: NDArray[Any], z: NDArray[Any]
) -> None:  # pragma: no cover - compiled
    """``z[:n_out] = h @ Wt + b`` (``Wt`` shaped (in, out)), each sum in the order of ``i``.

    Each output starts at the bias and adds ``h[i] * Wt[i, o]`` for ``i`` in order (the
    loop over ``o`` is the inner one, so it vectorises without reordering a sum): the
    bits do not depend on a BLAS build or the CPU's vector width. The one dense layer of
    the NumPy policies (:class:`MLPPolicy`, :class:`~attgym.policies.SlotPolicy`).
    """
    n_in, n_out = Wt.shape
    for o in range(n_out):
        z[o] = b[o]
    for i in range(n_in):
        v = h[i]
        if v != 0:
            for o in range(n_out):
                z[o] += v * Wt[i, o]


@njit(cache=True)
def _forward(
    x: NDArray[Any],
    Wts: tuple[NDArray[Any], ...],
    bs: tuple[NDArray[Any], ...],
    codes: NDArray[np.int64],
    width: int,
    out: NDArray[Any],
) -> None:  # pragma: no cover - compiled
    """``out`` = the network's output for a batch ``x`` (n, in): every layer in one call.

    Layer ``m`` is ``h = act_m(h @ Wts[m] + bs[m])`` (``Wts[m]`` shaped (in, out)), with
    ``codes[m]`` 0 identity, 1 tanh, 2 relu; ``width`` is the widest layer; each layer's
    sums in a fixed order (:func:`affine_into`).
    """
    n_layers = len(Wts)
    a = np.empty(width, dtype=out.dtype)
    z = np.empty(width, dtype=out.dtype)
    for r in range(x.shape[0]):
        h = x[r]
        for m in range(n_layers):
            Wt = Wts[m]
            b = bs[m]
            n_out = Wt.shape[1]
            affine_into(h, Wt, b, z)
            code = codes[m]
            if m == n_layers - 1:
                for o in range(n_out):
                    out[r, o] = z[o]
            else:
                for o in range(n_out):
                    if code == 1:
                        a[o] = np.tanh(z[o])
                    elif code == 2:
                        a[o] = max(z[o], 0)
                    else:
                        a[o] = z[o]
                h = a[:n_out]
