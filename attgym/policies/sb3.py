"""Stable-Baselines3 ``.zip`` models: their actor weights only (safe), or SB3's own loader.

torch and sb3-contrib are imported only inside the functions that read such files.
"""

from __future__ import annotations

import io
import os
import re
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.policies.base import BoolArray, ExternalModelWarning, Policy, PolicyError, _first_line
from attgym.policies.mlp import ACTIVATIONS, MLPPolicy, _infer_max_cones

#: Oldest torch whose ``torch.load(weights_only=True)`` cannot be made to run code
#: (CVE-2025-32434 was fixed in 2.6.0); the ``train`` extra requires it.
MIN_SAFE_TORCH = (2, 6)


def torch_is_safe(version: str) -> bool:
    """Whether a torch version string is at least :data:`MIN_SAFE_TORCH`.

    Parameters
    ----------
    version : str
        ``torch.__version__``, e.g. ``"2.13.0+cpu"``.

    Returns
    -------
    bool
        False also for a version that can not be read.
    """
    m = re.match(r"(\d+)\.(\d+)", version)
    return m is not None and (int(m.group(1)), int(m.group(2))) >= MIN_SAFE_TORCH


#: Largest ``policy.pth`` read from an SB3 zip (a zip bomb guard), bytes.
_MAX_PTH_BYTES = 1 << 30


_PN = re.compile(r"^mlp_extractor\.policy_net\.(\d+)\.(weight|bias)$")


def mlp_from_state_dict(
    state_dict: Mapping[str, Any], activation: str = "tanh", name: str = "sb3"
) -> MLPPolicy:
    """The actor MLP of an SB3 ``ActorCriticPolicy`` state dict.

    Parameters
    ----------
    state_dict : mapping of str to array-like
        ``mlp_extractor.policy_net.<i>.weight/bias`` (Linear layers) and
        ``action_net.weight/bias``, and ``prior_index`` (k, n_actions) and
        ``prior_weights`` (k,) for the logit prior of ``training.prior_policy``'s
        ``PriorActorCriticPolicy``; value and optimiser entries are ignored.
    activation : {"tanh", "relu"}
        Activation of the hidden layers (not stored in the weights; SB3's default for
        PPO is tanh).
    name : str

    Returns
    -------
    MLPPolicy

    Raises
    ------
    PolicyError
        If the actor has layers other than a flat MLP (a feature extractor with
        parameters, shared layers), the action head is missing, or the prior's entries
        are incomplete or not contiguous blocks.
    """

    def arr(v: Any) -> NDArray[Any]:
        if hasattr(v, "detach"):
            v = v.detach().cpu().numpy()
        a = np.asarray(v)
        if a.dtype.kind != "f":
            raise PolicyError(f"{name}: a weight is not a float tensor ({a.dtype})")
        return a

    keys = list(state_dict)
    odd = [
        k
        for k in keys
        if k.startswith(("features_extractor.", "pi_features_extractor.", "mlp_extractor.shared"))
    ]
    if odd:
        raise PolicyError(
            f"{name}: the actor has parameters outside a flat MLP ({odd[:4]}); only "
            "MlpPolicy actors (Flatten features, mlp_extractor.policy_net, action_net) are "
            "read from weights; export the policy to .npz or pass trust=True"
        )
    layers: dict[int, dict[str, NDArray[Any]]] = {}
    for k in keys:
        m = _PN.match(k)
        if m:
            layers.setdefault(int(m.group(1)), {})[m.group(2)] = arr(state_dict[k])
    if "action_net.weight" not in state_dict or "action_net.bias" not in state_dict:
        raise PolicyError(
            f"{name}: no action_net.weight/bias in the weights (keys {keys[:6]}...); is this a "
            "discrete-action SB3 ActorCriticPolicy?"
        )
    Ws, bs = [], []
    for i in sorted(layers):
        lay = layers[i]
        if set(lay) != {"weight", "bias"}:
            raise PolicyError(f"{name}: mlp_extractor.policy_net.{i} lacks a weight or a bias")
        Ws.append(lay["weight"])
        bs.append(lay["bias"])
    Ws.append(arr(state_dict["action_net.weight"]))
    bs.append(arr(state_dict["action_net.bias"]))
    starts, prior_w = _prior_from_state_dict(state_dict, int(Ws[-1].shape[0]), name)
    return MLPPolicy(
        Ws, bs, activation, name=name, algo="sb3", prior_starts=starts, prior_weights=prior_w
    )


def _prior_from_state_dict(
    state_dict: Mapping[str, Any], n_actions: int, name: str
) -> tuple[NDArray[np.int64] | None, NDArray[Any] | None]:
    """``prior_starts`` and ``prior_weights`` of a state dict's logit prior (or two None).

    ``prior_index`` holds each block's observation indices, (k, n_actions); every row
    must be consecutive (``start + arange(n_actions)``).
    """
    have = [k for k in ("prior_index", "prior_weights") if k in state_dict]
    if not have:
        return None, None
    if len(have) != 2:
        raise PolicyError(
            f"{name}: the weights hold {have} but not both prior_index and prior_weights"
        )

    def arr(v: Any) -> NDArray[Any]:
        return np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v)

    index, w = arr(state_dict["prior_index"]), arr(state_dict["prior_weights"])
    if index.dtype.kind not in "iu" or index.shape != (w.size, n_actions):
        raise PolicyError(
            f"{name}: prior_index must be an integer array of shape ({w.size}, {n_actions}) "
            f"(prior_weights' length, n_actions), got dtype {index.dtype} shape {index.shape}"
        )
    starts = index[:, 0].astype(np.int64)
    if not np.array_equal(index, starts[:, None] + np.arange(index.shape[1])):
        raise PolicyError(f"{name}: prior_index rows must be consecutive observation indices")
    return starts, w


def load_sb3_zip_weights(path: str | os.PathLike[str], activation: str = "tanh") -> MLPPolicy:
    """Read only the actor weights of an SB3 model ``.zip`` (the safe path).

    Only the zip's ``policy.pth`` entry is read, with ``torch.load(...,
    weights_only=True)``, which refuses anything but tensors and plain containers; the
    zip's ``data`` entry (cloudpickled objects) is never read. Warns
    :class:`ExternalModelWarning`.

    Parameters
    ----------
    path : path-like
        A file written by ``model.save`` of stable-baselines3 / sb3-contrib.
    activation : {"tanh", "relu"}
        Hidden-layer activation (not in the weights; SB3's default is tanh).

    Returns
    -------
    MLPPolicy

    Raises
    ------
    PolicyError
        If torch is not installed, the file is not a zip with ``policy.pth``, the
        weights hold other objects than tensors, or the actor is not a flat MLP.
    """
    p = Path(path)
    where = f"SB3 model {str(p)!r}"
    if activation not in ACTIVATIONS:
        raise PolicyError(f"activation {activation!r} is not one of {sorted(ACTIVATIONS)}")
    if not p.is_file():
        raise PolicyError(f"{where} does not exist")
    try:
        import torch
    except ImportError:
        raise PolicyError(
            f"{where}: reading SB3 weights needs torch (pip install 'attgym[train]'); or "
            "export the policy to a weights-only .npz with the training tools"
        ) from None
    if not torch_is_safe(torch.__version__):
        raise PolicyError(
            f"{where}: torch {torch.__version__} is installed, but torch.load(weights_only=True) "
            f"can be bypassed before torch {'.'.join(map(str, MIN_SAFE_TORCH))} "
            "(CVE-2025-32434), so the weights are not read; upgrade torch "
            "(pip install 'attgym[train]')"
        )
    warnings.warn(
        f"{where} comes from outside attgym; only its actor weights (policy.pth, read with "
        f"torch.load(weights_only=True)) are loaded, assuming activation={activation!r} and "
        "no observation normalisation; its pickled 'data' is not read",
        ExternalModelWarning,
        stacklevel=2,
    )
    try:
        with zipfile.ZipFile(p) as zf:
            try:
                info = zf.getinfo("policy.pth")
            except KeyError:
                raise PolicyError(
                    f"{where}: no 'policy.pth' entry (entries {zf.namelist()}); not an SB3 model"
                ) from None
            if info.file_size > _MAX_PTH_BYTES:
                raise PolicyError(f"{where}: policy.pth is {info.file_size} bytes, too large")
            raw = zf.read(info)
    except zipfile.BadZipFile as exc:
        raise PolicyError(f"{where}: not a zip file: {exc}") from None
    try:
        sd = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch's UnpicklingError and friends
        raise PolicyError(
            f"{where}: policy.pth is not a plain weights file ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); refusing to unpickle it"
        ) from None
    if not isinstance(sd, Mapping):
        raise PolicyError(f"{where}: policy.pth holds a {type(sd).__name__}, not a state dict")
    pol = mlp_from_state_dict(sd, activation, name=f"sb3:{p.stem}")
    return pol


class SB3Policy(Policy):
    """An SB3 model loaded with its own ``load`` (``trust=True``); deterministic predict."""

    def __init__(self, model: Any, name: str) -> None:
        super().__init__()
        self.model = model
        self.name = name
        shape = getattr(model.observation_space, "shape", None)
        if shape is not None and len(shape) == 1:
            mc = _infer_max_cones(int(shape[0]))
            if mc is not None and mc != 8:
                self.env_kwargs["max_cones"] = mc

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """``model.predict(obs, action_masks=mask, deterministic=True)``."""
        try:
            a, _ = self.model.predict(observation, action_masks=action_mask, deterministic=True)
        except TypeError:  # a model without masking
            a, _ = self.model.predict(observation, deterministic=True)
        return int(np.asarray(a).reshape(()))

    def check_env(self, env: Any) -> None:
        """Compare the model's observation and action spaces with ``env``'s."""
        ms, es = self.model.observation_space.shape, env.observation_space.shape
        if tuple(ms) != tuple(es):
            raise PolicyError(f"{self.name}: model observations {ms}, environment {es}")
        if int(self.model.action_space.n) != int(env.action_space.n):
            raise PolicyError(
                f"{self.name}: model has {self.model.action_space.n} actions, environment "
                f"{env.action_space.n}"
            )


def load_sb3_zip_trusted(path: str | os.PathLike[str]) -> SB3Policy:
    """Load an SB3 model with ``MaskablePPO.load`` (UNPICKLES the file: runs its code).

    Only for files you made yourself or trust completely. Warns
    :class:`ExternalModelWarning` (shown on stderr).
    """
    p = Path(path)
    if not p.is_file():
        raise PolicyError(f"SB3 model {str(p)!r} does not exist")
    msg = (
        f"!!! trust=True: loading {str(p)!r} with sb3_contrib.MaskablePPO.load, which "
        "UNPICKLES the file and can run arbitrary code from it. Do this only for files you "
        "made or fully trust; without --trust only the weights are read. !!!"
    )
    warnings.warn(msg, ExternalModelWarning, stacklevel=2)
    try:
        from sb3_contrib import MaskablePPO
    except ImportError:
        raise PolicyError("trust=True needs sb3-contrib (pip install 'attgym[train]')") from None
    try:
        model = MaskablePPO.load(str(p), device="cpu")
    except Exception as exc:  # a malformed file: SB3 / zipfile / pickle errors
        raise PolicyError(
            f"SB3 model {str(p)!r}: MaskablePPO.load failed ({type(exc).__name__}: "
            f"{_first_line(exc)}); not a model saved by sb3-contrib"
        ) from None
    return SB3Policy(model, name=f"sb3:{p.stem}")
