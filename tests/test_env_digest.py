"""Digests of whole episodes: observations, rewards, masks and end-of-episode scores.

Optimisations of the instance set-up and of the transition must leave every bit of
what an agent sees unchanged. Each case plays seeded random valid actions on the first
instances of a suite and hashes every observation (float32), reward (float64), action
mask and the scores of the episode's end, quantised (so that the digest is the same on
every CPU) and, on the machine the digests were recorded on, exactly. The digests were computed
with the code before the set-up was compiled; run ``python tests/test_env_digest.py``
to print them.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import attgym.envs  # noqa: F401  (registers the ids)
from attgym.envs import ENV_ID, ENV_ID_V1

SHIPPED = {"turn_features": True, "rollout_features": True, "feasibility_features": True}

#: name -> (env id, suite, instances, env kwargs)
CASES: dict[str, tuple[str, str, int, dict[str, Any]]] = {
    "v0-C1-train": (ENV_ID, "train", 40, {}),
    "v0-metric-test": (ENV_ID, "test", 15, {"cost": "metric"}),
    "v0-C0-hard": (ENV_ID, "hard", 8, {"cost": "C0", "turn_features": True}),
    "v0-C2-train": (ENV_ID, "train", 10, {"cost": "C2", "rollout_features": True}),
    "v1-C1-train": (ENV_ID_V1, "train", 40, {"mask_visited": True}),
    "v1-shipped-train": (ENV_ID_V1, "train", 25, {"mask_visited": True, **SHIPPED}),
    "v1-shipped-hard": (ENV_ID_V1, "hard", 8, {"mask_visited": True, **SHIPPED}),
    "v1-penalty-test": (ENV_ID_V1, "test", 15, {"violation": "penalty"}),
}

#: Digests of the code before the compiled set-up (see the module docstring), of the
#: values quantised (float32 to 20 mantissa bits, float64 to 30): a last-bit difference
#: between CPUs (SIMD, BLAS kernels) does not change them.
DIGESTS: dict[str, str] = {
    "v0-C1-train": "de4a36e66e95e00b",
    "v0-metric-test": "a072bd8caac8c56c",
    "v0-C0-hard": "e08286f851f24960",
    "v0-C2-train": "b9948ad8c8cc0510",
    "v1-C1-train": "ec9c4e9da36605c3",
    "v1-shipped-train": "792f840f91ac5df9",
    "v1-shipped-hard": "9c42668d5a5333d2",
    "v1-penalty-test": "c351a81596edf839",
}

#: The exact bits, by :func:`machine` (the SIMD features and BLAS kernel they were
#: recorded with).
EXACT: dict[str, dict[str, str]] = {
    "dc32878bba90": {
        "v0-C1-train": "0d36f1ee060f9983",
        "v0-metric-test": "b92069bd4846976f",
        "v0-C0-hard": "9c141800d9ca04ab",
        "v0-C2-train": "17421122609d1579",
        "v1-C1-train": "7185bd245d197b02",
        "v1-shipped-train": "02987e913376645b",
        "v1-shipped-hard": "3fe244e95d40fcb2",
        "v1-penalty-test": "651c99e567138c30",
    },
}

_INFO_KEYS = ("is_success", "path_cost", "constraint_cost", "constraint_margin_deg", "dead_end")


def _quantised(x: np.ndarray, bits: int) -> np.ndarray:
    """Mantissas rounded to ``bits`` bits, as integers, with the exponents.

    Magnitudes below ``1e-9`` count as zero: they are rounding noise (the rates of a
    rest-to-rest curve at a node, about 1e-16), different on every CPU.
    """
    x = np.asarray(x, dtype=np.float64)
    m, e = np.frexp(np.where(np.abs(x) < 1e-9, 0.0, x))
    return np.stack([np.round(m * 2.0**bits).astype(np.int64), e.astype(np.int64)])


def _feed(h: Any, value: Any, exact: bool) -> None:
    if isinstance(value, (bool, np.bool_)):
        h.update(b"T" if value else b"F")
    elif value is None:
        h.update(b"N")
    elif isinstance(value, np.ndarray) and value.dtype == bool:
        h.update(value.tobytes())
    elif exact:
        h.update(np.asarray(value).tobytes())
    else:  # float32 observations to 20 bits (~6 digits), float64 values to 30 (~9 digits)
        bits = 20 if np.asarray(value).dtype == np.float32 else 30
        h.update(_quantised(value, bits).tobytes())


def digest(case: str, exact: bool) -> str:
    """sha256 (16 hex digits) of the episodes of one case, exact or quantised."""
    env_id, suite, n, kwargs = CASES[case]
    h = hashlib.sha256()
    for i in range(n):
        env = gym.make(env_id, suite=suite, index=i, **kwargs)
        rng = np.random.default_rng(1000 + i)
        obs, info = env.reset(seed=i)
        _feed(h, obs, exact)
        done = False
        while not done:
            mask = info["action_mask"]
            _feed(h, mask, exact)
            a = int(rng.choice(np.flatnonzero(mask)))
            obs, r, term, trunc, info = env.step(a)
            done = term or trunc
            for v in (obs, np.float64(r), term, trunc):
                _feed(h, v, exact)
        for k in _INFO_KEYS:
            v = info.get(k)
            _feed(h, v if v is None or isinstance(v, bool) else np.float64(v), exact)
        env.close()
    return h.hexdigest()[:16]


def machine() -> str:
    """What decides the last bits: the CPU, numpy's SIMD features and OpenBLAS's kernel."""
    from numpy._core._multiarray_umath import __cpu_features__ as feats

    cpu = platform.processor()
    with contextlib.suppress(OSError):
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        cpu = next((ln for ln in lines if ln.startswith("model name")), cpu)
    simd = sorted(k for k, on in feats.items() if on)
    key = (cpu, simd, os.environ.get("OPENBLAS_CORETYPE"), np.__version__)
    return hashlib.sha256(repr(key).encode()).hexdigest()[:12]


@pytest.mark.parametrize("case", sorted(CASES))
def test_episode_digest_unchanged(case: str) -> None:
    """Quantised values everywhere; the exact bits on the machine they were recorded on."""
    assert digest(case, exact=False) == DIGESTS[case]
    if machine() in EXACT:
        assert digest(case, exact=True) == EXACT[machine()][case]


if __name__ == "__main__":
    print(f"machine {machine()}")
    for exact in (False, True):
        print("exact" if exact else "quantised")
        for c in CASES:
            print(f'    "{c}": "{digest(c, exact)}",', flush=True)
    sys.exit(0)
