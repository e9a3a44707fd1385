"""The ``.npz`` policy files: the one writer (:func:`write_policy_npz`) and their readers.

Two formats share the file layout, weights then a header of plain arrays (``format``,
``format_version``, ``env_id``, ``env_kwargs_json``, ``algo``, ``meta_json``):

* ``attgym-mlp-policy`` (:data:`NPZ_FORMAT`, described in :mod:`attgym.policies`):
  written by :func:`write_npz`, read by :func:`read_npz`, the files of
  :meth:`attgym.policies.MLPPolicy.from_npz` / :meth:`~attgym.policies.MLPPolicy.to_npz`
  and of the training export (``training.export.export_npz``); the reader infers the
  layout of a file without ``format`` (weights shaped (out, in)) and refuses an
  ambiguous one; version 1 files hold the MLP, version 2 files also a linear logit
  prior over per-action observation blocks (:data:`PRIOR_ENTRIES`), so that a reader
  of version 1 alone refuses them instead of dropping the prior;
* ``attgym-slot-policy`` (:data:`SLOT_NPZ_FORMAT`): the action-scoring policy
  (:meth:`attgym.policies.SlotPolicy.to_npz` / ``from_npz``).

Every policy file is written by :func:`write_policy_npz` (atomically, in a fixed entry
order per format, so a policy read and written again gives the same bytes), with one
JSON rule: ``env_kwargs_json`` is strict JSON, ``meta_json`` falls back to ``str`` for
values JSON has no type for. :func:`read_header` reads the header of both formats.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.constants import ENV_ID
from attgym.io import atomic_write_bytes, load_json
from attgym.policies.base import PolicyError

#: The ``format`` entry of MLP policy files (``training/export.py`` writes them).
NPZ_FORMAT = "attgym-mlp-policy"

#: The version of an ``attgym-mlp-policy`` file without a logit prior.
NPZ_FORMAT_VERSION = 1

#: The version of an ``attgym-mlp-policy`` file with a logit prior (``prior_starts``,
#: ``prior_weights``): a reader of version 1 alone refuses it instead of dropping the prior.
NPZ_PRIOR_FORMAT_VERSION = 2

#: The optional entries of an ``attgym-mlp-policy`` file of version 2, in file order.
PRIOR_ENTRIES = ("prior_starts", "prior_weights")

#: The ``format`` entry of action-scoring policy files (:class:`attgym.policies.SlotPolicy`).
SLOT_NPZ_FORMAT = "attgym-slot-policy"

SLOT_NPZ_FORMAT_VERSION = 1

#: The version this attgym writes by default, by format.
FORMAT_VERSIONS = {NPZ_FORMAT: NPZ_FORMAT_VERSION, SLOT_NPZ_FORMAT: SLOT_NPZ_FORMAT_VERSION}

#: The versions this attgym reads, by format.
READ_VERSIONS: dict[str, tuple[int, ...]] = {
    NPZ_FORMAT: (NPZ_FORMAT_VERSION, NPZ_PRIOR_FORMAT_VERSION),
    SLOT_NPZ_FORMAT: (SLOT_NPZ_FORMAT_VERSION,),
}

#: Header entries of each format, in the order they follow the weights in its files
#: (``numpy.savez`` keeps the order, and the bytes of a rewritten file with it).
HEADER_ENTRIES = {
    NPZ_FORMAT: (
        "activation", "n_hidden", "obs_dim", "n_actions", "output", "algo", "env_id",
        "env_kwargs_json", "meta_json", "format", "format_version",
    ),
    SLOT_NPZ_FORMAT: ("format", "format_version", "env_id", "env_kwargs_json", "algo", "meta_json"),
}  # fmt: skip

#: Entries every format's header has (:func:`write_policy_npz` makes them).
_COMMON_ENTRIES = ("format", "format_version", "env_id", "env_kwargs_json", "algo", "meta_json")


#: Largest total of the (uncompressed) arrays of a policy ``.npz``, bytes: the same
#: guard, checked on the zip's directory before anything is decompressed.
_MAX_NPZ_BYTES = 1 << 30


#: The dtypes a policy's weight and normaliser arrays may have (those the compiled
#: forward passes run in); float16 or longdouble arrays are refused, not converted.
FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def check_floats(a: Any, name: str, where: str) -> NDArray[Any]:
    """``a`` as an array of finite float32 or float64 numbers.

    Parameters
    ----------
    a : array_like
    name, where : str
        The array and the policy, for messages.

    Returns
    -------
    ndarray

    Raises
    ------
    PolicyError
        Naming the array and its dtype, or its first entry that is not finite.
    """
    arr = np.asarray(a)
    if arr.dtype not in FLOAT_DTYPES:
        hint = " (convert it with .astype(np.float32))" if arr.dtype.kind in "fiu" else ""
        raise PolicyError(
            f"{where}: {name} must be float32 or float64, got dtype {arr.dtype}{hint}"
        )
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        k = int(bad[0])
        raise PolicyError(
            f"{where}: {name} must be finite, entry {k} (flat) is {arr.reshape(-1)[k]}"
        )
    return arr


def _as_str(a: NDArray[Any], name: str, where: str) -> str:
    if a.dtype.kind not in "US":
        raise PolicyError(f"{where}: array {name!r} must be a string, got dtype {a.dtype}")
    if a.size != 1:
        raise PolicyError(f"{where}: array {name!r} must hold one string, got shape {a.shape}")
    v = a.reshape(()).item()
    return v.decode() if isinstance(v, bytes) else str(v)


def _as_int(a: NDArray[Any], name: str, where: str) -> int:
    if a.size != 1 or a.dtype.kind not in "iu":
        raise PolicyError(
            f"{where}: array {name!r} must be one integer, got dtype {a.dtype} shape {a.shape}"
        )
    return int(a.reshape(()).item())


def _infer_in_out(Ws: list[NDArray[Any]], obs_dim: int, n_actions: int, where: str) -> bool:
    """Layout of a file without a ``format`` entry: True for (in, out), False for (out, in)."""

    def chains(shapes: list[tuple[int, int]]) -> bool:
        n = obs_dim
        for a, b in shapes:
            if a != n:
                return False
            n = b
        return n == n_actions

    io_ok = chains([(int(W.shape[0]), int(W.shape[1])) for W in Ws])
    oi_ok = chains([(int(W.shape[1]), int(W.shape[0])) for W in Ws])
    if io_ok and oi_ok:
        raise PolicyError(
            f"{where}: the layer shapes fit both (in, out) and (out, in); add "
            f"format={NPZ_FORMAT!r}, format_version={NPZ_FORMAT_VERSION} ((in, out) layout)"
        )
    if not (io_ok or oi_ok):
        shapes = [tuple(W.shape) for W in Ws]
        raise PolicyError(
            f"{where}: the layer shapes {shapes} do not chain from obs_dim={obs_dim} to "
            f"n_actions={n_actions}"
        )
    return io_ok


@dataclass(frozen=True)
class NpzPolicyFile:
    """What a policy ``.npz`` holds, read and checked (:func:`read_npz`).

    Attributes
    ----------
    weights, biases : list of ndarray
        Hidden layers then the action head; ``W`` shaped (out, in) as torch ``Linear``
        weights (whatever the file's layout).
    activation : str or list of str
    obs_dim, n_actions : int
        As recorded in the file.
    env_id : str
    env_kwargs, meta : dict
    algo, output : str
    obs_mean, obs_var : ndarray or None
    obs_clip, obs_epsilon : float
    prior_starts : ndarray of int, shape (k,), or None
        Start of each logit-prior block in the raw observation (version 2 files).
    prior_weights : ndarray, shape (k,), or None
        Weight of each logit-prior block (version 2 files).
    """

    weights: list[NDArray[Any]]
    biases: list[NDArray[Any]]
    activation: str | list[str]
    obs_dim: int
    n_actions: int
    env_id: str
    env_kwargs: dict[str, Any]
    meta: dict[str, Any]
    algo: str
    output: str
    obs_mean: NDArray[Any] | None
    obs_var: NDArray[Any] | None
    obs_clip: float
    obs_epsilon: float
    prior_starts: NDArray[Any] | None = None
    prior_weights: NDArray[Any] | None = None


def load_arrays(path: str | os.PathLike[str]) -> tuple[dict[str, NDArray[Any]], str]:
    """The arrays of a policy ``.npz``, read safely, and the file's name for messages.

    No pickled object is read (``allow_pickle=False``) and a file whose arrays would
    decompress to more than 1 GiB is refused before anything is decompressed.

    Raises
    ------
    PolicyError
        If the file is missing, not an ``.npz``, too large or holds pickled objects.
    """
    p = Path(path)
    where = f"policy file {str(p)!r}"
    if not p.is_file():
        raise PolicyError(f"{where} does not exist")
    try:
        with zipfile.ZipFile(p) as zf:
            total = sum(info.file_size for info in zf.infolist())
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise PolicyError(f"{where}: not a readable .npz file: {exc}") from None
    if total > _MAX_NPZ_BYTES:
        raise PolicyError(
            f"{where}: its arrays hold {total} bytes uncompressed, more than the "
            f"{_MAX_NPZ_BYTES} bytes (1 GiB) a policy may have; not loaded"
        )
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}, where
    except ValueError as exc:
        raise PolicyError(
            f"{where}: cannot read it without unpickling ({exc}); a policy .npz holds "
            "only numeric and string arrays"
        ) from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise PolicyError(f"{where}: not a readable .npz file: {exc}") from None


def npz_format(path: str | os.PathLike[str]) -> str | None:
    """The ``format`` entry of a policy ``.npz`` (None without one), read safely."""
    arrays, where = load_arrays(path)
    return _as_str(arrays["format"], "format", where) if "format" in arrays else None


def check_format(
    arrays: Mapping[str, NDArray[Any]], where: str, expect: str, *, unversioned: bool = False
) -> str | None:
    """The file's ``format`` entry, checked to be ``expect`` at a version this attgym reads.

    Parameters
    ----------
    arrays : mapping of str to ndarray
        The file's arrays (:func:`load_arrays`).
    where : str
        The file, for messages.
    expect : str
        A key of :data:`READ_VERSIONS`.
    unversioned : bool
        Accept a file without ``format`` (an early ``attgym-mlp-policy`` file); None is
        then returned.

    Raises
    ------
    PolicyError
        Naming the file's format and version and the ones expected.
    """
    fmt = _as_str(arrays["format"], "format", where) if "format" in arrays else None
    if fmt is None and unversioned:
        return None
    version = _as_int(arrays.get("format_version", np.array(-1)), "format_version", where)
    readable = READ_VERSIONS[expect]
    if fmt != expect or version not in readable:
        versions = " or ".join(str(v) for v in readable)
        raise PolicyError(
            f"{where}: format {fmt!r} version {version}; this attgym reads {expect!r} version "
            f"{versions} here"
        )
    return fmt


@dataclass(frozen=True)
class PolicyHeader:
    """The entries of a policy ``.npz`` that every format has, decoded (:func:`read_header`).

    Attributes
    ----------
    env_id : str
        ``attgym/ConstrainedSlew-v0`` for a file without one.
    env_kwargs, meta : dict
        ``env_kwargs_json`` and ``meta_json`` (empty where absent or empty).
    algo : str
        ``""`` for a file without one.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    meta: dict[str, Any]
    algo: str


def read_header(arrays: Mapping[str, NDArray[Any]], where: str) -> PolicyHeader:
    """Decode ``env_id``, ``env_kwargs_json``, ``meta_json`` and ``algo`` (both formats).

    Raises
    ------
    PolicyError
        If an entry is not one string, or a JSON entry is not valid JSON (a key given
        twice included) or not a JSON object; the message names the file and the entry.
    """
    objects: dict[str, dict[str, Any]] = {}
    for key in ("env_kwargs_json", "meta_json"):
        objects[key] = {}
        if key not in arrays:
            continue
        text = _as_str(arrays[key], key, where)
        try:
            val = load_json(text) if text else {}
        except ValueError as exc:  # invalid JSON, a duplicate key
            raise PolicyError(f"{where}: {key} is not valid JSON: {exc}") from None
        if not isinstance(val, dict):
            raise PolicyError(f"{where}: {key} must be a JSON object")
        objects[key] = val
    return PolicyHeader(
        env_id=_as_str(arrays["env_id"], "env_id", where) if "env_id" in arrays else ENV_ID,
        env_kwargs=objects["env_kwargs_json"],
        meta=objects["meta_json"],
        algo=_as_str(arrays["algo"], "algo", where) if "algo" in arrays else "",
    )


def read_npz(path: str | os.PathLike[str]) -> NpzPolicyFile:
    """Read a weights-only policy ``.npz`` (the one reader; format in :mod:`attgym.policies`).

    A file without ``format`` may store ``W`` shaped (out, in); the layout is then
    inferred from ``obs_dim`` and ``n_actions`` (an ambiguous file is refused). A file of
    version 2 (:data:`NPZ_PRIOR_FORMAT_VERSION`) also holds the logit prior
    (:data:`PRIOR_ENTRIES`); a file of version 1, or without ``format``, holds none.

    Raises
    ------
    PolicyError
        If the file is missing, not an ``.npz``, holds pickled objects, or an array
        is missing or malformed, or the prior arrays do not match the file's version;
        the message names the file and the array.
    """
    arrays, where = load_arrays(path)
    for k in ("Wout", "bout", "activation", "obs_dim", "n_actions"):
        if k not in arrays:
            raise PolicyError(
                f"{where}: missing array {k!r} (has {sorted(arrays)}); expected W0, b0, "
                "..., Wout, bout, activation, obs_dim, n_actions, env_id, env_kwargs_json"
            )
    fmt = check_format(arrays, where, NPZ_FORMAT, unversioned=True)
    version = NPZ_FORMAT_VERSION
    if fmt is not None:
        version = _as_int(arrays["format_version"], "format_version", where)
    prior = [k for k in PRIOR_ENTRIES if k in arrays]
    if version == NPZ_PRIOR_FORMAT_VERSION and len(prior) != len(PRIOR_ENTRIES):
        missing = [k for k in PRIOR_ENTRIES if k not in arrays]
        raise PolicyError(
            f"{where}: format_version {version} files hold the logit prior "
            f"{list(PRIOR_ENTRIES)}; missing {missing}"
        )
    if version != NPZ_PRIOR_FORMAT_VERSION and prior:
        raise PolicyError(
            f"{where}: holds {prior}, the logit prior of format_version "
            f"{NPZ_PRIOR_FORMAT_VERSION} files, but its format_version is "
            f"{version if fmt is not None else 'absent'}"
        )
    n_hidden = 0
    while f"W{n_hidden}" in arrays:
        if f"b{n_hidden}" not in arrays:
            raise PolicyError(f"{where}: has W{n_hidden} but no b{n_hidden}")
        n_hidden += 1
    stray = sorted(k for k in arrays if re.fullmatch(r"[Wb]\d+", k) and int(k[1:]) >= n_hidden)
    if stray:
        raise PolicyError(
            f"{where}: layer arrays {stray} do not follow W0..W{n_hidden - 1} consecutively"
        )
    if "n_hidden" in arrays and _as_int(arrays["n_hidden"], "n_hidden", where) != n_hidden:
        raise PolicyError(
            f"{where}: n_hidden={int(arrays['n_hidden'])} but {n_hidden} hidden layers stored"
        )
    obs_dim = _as_int(arrays["obs_dim"], "obs_dim", where)
    n_actions = _as_int(arrays["n_actions"], "n_actions", where)
    Ws = [arrays[f"W{m}"] for m in range(n_hidden)] + [arrays["Wout"]]
    bs = [arrays[f"b{m}"] for m in range(n_hidden)] + [arrays["bout"]]
    for m, W in enumerate(Ws):
        if W.ndim != 2:
            raise PolicyError(f"{where}: layer {m} weights must be 2-D, got {W.shape}")
    if fmt is not None:
        in_out = True  # the attgym-mlp-policy layout: h @ W + b
    else:
        in_out = _infer_in_out(Ws, obs_dim, n_actions, where)
    if in_out:
        Ws = [W.T for W in Ws]
    act = arrays["activation"]
    if act.dtype.kind not in "US":
        raise PolicyError(f"{where}: array 'activation' must hold strings, got {act.dtype}")
    acts = [a.decode() if isinstance(a, bytes) else str(a) for a in act.reshape(-1).tolist()]
    activation: str | list[str] = acts[0] if len(acts) == 1 else acts
    header = read_header(arrays, where)

    def scalar(k: str, default: float) -> float:  # its range: MLPPolicy's
        if k not in arrays:
            return default
        a = arrays[k]
        if a.size != 1 or a.dtype.kind not in "fiu":
            raise PolicyError(
                f"{where}: array {k!r} must be one number, got dtype {a.dtype} shape {a.shape}"
            )
        return float(a.reshape(()).item())

    return NpzPolicyFile(
        weights=Ws,
        biases=bs,
        activation=activation,
        obs_dim=obs_dim,
        n_actions=n_actions,
        env_id=header.env_id,
        env_kwargs=header.env_kwargs,
        meta=header.meta,
        algo=header.algo,
        output=_as_str(arrays["output"], "output", where) if "output" in arrays else "logits",
        obs_mean=arrays.get("obs_mean"),
        obs_var=arrays.get("obs_var"),
        obs_clip=scalar("obs_clip", 10.0),
        obs_epsilon=scalar("obs_epsilon", 1e-8),
        prior_starts=arrays.get("prior_starts"),
        prior_weights=arrays.get("prior_weights"),
    )


def _json_entry(obj: Mapping[str, Any], name: str, *, fallback: bool) -> NDArray[Any]:
    """``obj`` as a sorted JSON string array (``fallback``: ``str`` of what JSON cannot hold)."""
    obj = dict(obj)
    try:
        text = json.dumps(obj, sort_keys=True, default=str if fallback else None)
    except TypeError as exc:
        bad = [k for k, v in obj.items() if not _is_json(v)]
        raise TypeError(
            f"{name}[{bad[0] if bad else '?'}]: {exc}; {name} must hold only JSON values "
            "(str, int, float, bool, None, and lists and objects of them)"
        ) from None
    return np.array(text)


def _is_json(value: Any) -> bool:
    try:
        json.dumps(value)
    except TypeError:
        return False
    return True


def write_policy_npz(
    path: str | os.PathLike[str],
    fmt: str,
    weights: Mapping[str, NDArray[Any]],
    *,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    algo: str,
    meta: Mapping[str, Any],
    entries: Mapping[str, NDArray[Any]] | None = None,
    extra: Mapping[str, NDArray[Any]] | None = None,
    version: int | None = None,
) -> Path:
    """Write a weights-only policy ``.npz`` atomically: the one writer of policy files.

    The file holds ``weights`` (in their order), then the header entries of ``fmt`` in
    :data:`HEADER_ENTRIES` order, then ``extra``; no pickled object.

    Parameters
    ----------
    path : path-like
        Destination (used as given: no suffix is added).
    fmt : str
        :data:`NPZ_FORMAT` or :data:`SLOT_NPZ_FORMAT`.
    weights : mapping of str to ndarray
        The network's arrays, stored as given.
    env_id, algo : str
    env_kwargs : mapping
        The training environment's arguments, stored as sorted strict JSON
        (``env_kwargs_json``).
    meta : mapping
        Free metadata, stored as sorted JSON (``meta_json``); a value JSON has no type for
        is stored as its ``str``.
    entries : mapping of str to ndarray, optional
        The format's own header entries (``attgym-mlp-policy``: ``activation``,
        ``n_hidden``, ``obs_dim``, ``n_actions``, ``output``).
    extra : mapping of str to ndarray, optional
        Optional entries after the header (the MLP's ``obs_mean`` ...).
    version : int, optional
        ``format_version``, one of the format's :data:`READ_VERSIONS`; default its
        :data:`FORMAT_VERSIONS` entry.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    TypeError
        If ``env_kwargs`` holds a value that is not JSON, naming its key.
    ValueError
        If ``fmt`` is not a known format, ``version`` is not one of its versions or
        ``entries`` are not the format's own header entries.
    """
    if fmt not in HEADER_ENTRIES:
        raise ValueError(f"fmt={fmt!r} is not a policy format (one of {sorted(HEADER_ENTRIES)})")
    if version is None:
        version = FORMAT_VERSIONS[fmt]
    if version not in READ_VERSIONS[fmt]:
        raise ValueError(
            f"version={version!r} is not a version of format {fmt!r} (one of "
            f"{list(READ_VERSIONS[fmt])})"
        )
    header: dict[str, NDArray[Any]] = {
        "format": np.array(fmt),
        "format_version": np.array(version, dtype=np.int64),
        "env_id": np.array(env_id),
        "env_kwargs_json": _json_entry(env_kwargs, "env_kwargs", fallback=False),
        "algo": np.array(algo),
        "meta_json": _json_entry(meta, "meta", fallback=True),
    }
    own = set(HEADER_ENTRIES[fmt]) - set(_COMMON_ENTRIES)
    if set(entries or {}) != own:
        raise ValueError(
            f"format {fmt!r} has the header entries {sorted(own)} besides the common ones; "
            f"got {sorted(entries or {})}"
        )
    header.update(entries or {})
    arrays: dict[str, NDArray[Any]] = dict(weights)
    arrays.update((k, header[k]) for k in HEADER_ENTRIES[fmt])
    arrays.update(extra or {})
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return atomic_write_bytes(path, buf.getvalue())


def write_npz(
    path: str | os.PathLike[str],
    layers: Sequence[tuple[NDArray[Any], NDArray[Any]]],
    *,
    activation: str,
    output: str,
    algo: str,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    meta: Mapping[str, Any],
    normalisation: Mapping[str, NDArray[Any]] | None = None,
    prior_starts: NDArray[Any] | None = None,
    prior_weights: NDArray[Any] | None = None,
) -> Path:
    """Write an ``attgym-mlp-policy`` ``.npz`` atomically (:func:`write_policy_npz`).

    Version 1 (:data:`NPZ_FORMAT_VERSION`) without a logit prior, version 2
    (:data:`NPZ_PRIOR_FORMAT_VERSION`) with one.

    Parameters
    ----------
    path : path-like
        Destination (used as given: no suffix is added).
    layers : sequence of (W, b)
        Hidden layers then the action head, ``W`` shaped (in, out): ``h = act(h @ W + b)``.
    activation : str
        Of all hidden layers.
    output : {"logits", "q_values"}
    algo, env_id : str
    env_kwargs, meta : mapping
        Stored as sorted JSON (``env_kwargs_json``, ``meta_json``; see
        :func:`write_policy_npz`).
    normalisation : mapping, optional
        ``obs_mean``, ``obs_var``, ``obs_clip``, ``obs_epsilon`` arrays.
    prior_starts : ndarray of int, shape (k,), optional
        Start of each logit-prior block in the raw observation (stored as int64).
    prior_weights : ndarray, shape (k,), optional
        Weight of each block (stored as given): the outputs are ``y + sum_j
        prior_weights[j] * obs[prior_starts[j] : prior_starts[j] + n_actions]``. Give
        both or neither.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        If only one of ``prior_starts`` and ``prior_weights`` is given.
    """
    if (prior_starts is None) != (prior_weights is None):
        raise ValueError("give both prior_starts and prior_weights, or neither")
    if prior_starts is not None and np.asarray(prior_starts).dtype.kind not in "iu":
        raise ValueError(
            f"prior_starts must be integers, got dtype {np.asarray(prior_starts).dtype}"
        )
    weights: dict[str, NDArray[Any]] = {}
    for m, (W, b) in enumerate(layers[:-1]):
        weights[f"W{m}"], weights[f"b{m}"] = W, b
    weights["Wout"], weights["bout"] = layers[-1]
    entries = {
        "activation": np.array(activation),
        "n_hidden": np.array(len(layers) - 1, dtype=np.int64),
        "obs_dim": np.array(int(layers[0][0].shape[0]), dtype=np.int64),
        "n_actions": np.array(int(layers[-1][0].shape[1]), dtype=np.int64),
        "output": np.array(output),
    }
    extra = dict(normalisation or {})
    version = NPZ_FORMAT_VERSION
    if prior_starts is not None and prior_weights is not None:
        extra["prior_starts"] = np.asarray(prior_starts, dtype=np.int64)
        extra["prior_weights"] = np.asarray(prior_weights)
        version = NPZ_PRIOR_FORMAT_VERSION
    return write_policy_npz(
        path,
        NPZ_FORMAT,
        weights,
        env_id=env_id,
        env_kwargs=env_kwargs,
        algo=algo,
        meta=meta,
        entries=entries,
        extra=extra,
        version=version,
    )
