"""Hashes and discrete results survive a change of CPU code path (docs/design.md 6.4).

Another CPU computes some floats one ulp apart (another BLAS kernel, SIMD width or
fused multiply-add). attgym promises that this never changes what it decides: instance
hashes, suite digests, A* paths node for node, nearest free nodes, the rollout "best"
one-hot. The probe (``tests/portability_probe.py``) computes them in fresh interpreters
under other code paths on this machine - numpy's SIMD dispatch switched off level by
level (``NPY_DISABLE_CPU_FEATURES``), other OpenBLAS kernels (``OPENBLAS_CORETYPE``)
and numba compiling for a generic x86-64 (``NUMBA_CPU_NAME``) - and the results must be
identical. Floats (costs) are not promised bit for bit and are not compared here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from attgym.scenarios import get_suite

PROBE = Path(__file__).with_name("portability_probe.py")
ROOT = PROBE.parent.parent


def _cpu() -> tuple[dict[str, bool], list[str]]:
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return dict(__cpu_features__), list(__cpu_dispatch__)


def _variants() -> dict[str, dict[str, str]]:
    """Environment settings that change the code paths this CPU can take."""
    features, dispatch = _cpu()
    present = [f for f in dispatch if features.get(f)]
    out: dict[str, dict[str, str]] = {"native": {}}
    wide = [f for f in present if "512" in f or f in ("X86_V4",)]
    if wide:
        out["no-avx512"] = {"NPY_DISABLE_CPU_FEATURES": " ".join(wide)}
        if features.get("AVX2"):
            out["no-avx512"]["OPENBLAS_CORETYPE"] = "Haswell"
    # numba compiled for a generic x86-64 is another code path on every CPU
    out["baseline-simd"] = {"NUMBA_CPU_NAME": "generic"}
    if present:
        out["baseline-simd"]["NPY_DISABLE_CPU_FEATURES"] = " ".join(present)
    if features.get("AVX"):
        out["baseline-simd"]["OPENBLAS_CORETYPE"] = "Sandybridge"
    return out


def _probe(extra: dict[str, str]) -> dict:
    env = {**os.environ, **extra, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, str(PROBE)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, f"probe failed under {extra}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def probes() -> dict[str, dict]:
    return {name: _probe(extra) for name, extra in _variants().items()}


def test_there_is_another_code_path_to_compare(probes):
    # on any x86-64 numpy dispatches SIMD beyond its baseline; numba can target generic
    assert len(probes) >= 2, f"only {list(probes)}: no other CPU code path to compare"


def test_discrete_results_are_identical_under_every_code_path(probes):
    base = probes["native"]
    assert len(base["paths"]) >= 50 and len(base["nearest"]) > 100
    assert sum(len(b) for b in base["rollout_best"]) > 20
    for name, got in probes.items():
        for key in base:
            assert got[key] == base[key], f"{key} differs under {name} ({_variants()[name]})"


def test_probe_matches_this_process_and_the_shipped_manifests(probes):
    base = probes["native"]
    paper = get_suite("paper")
    assert base["paper_hashes"] == list(paper.hashes())
    assert base["test_digest"] == get_suite("test", 40).digest()
    root = ROOT / "attgym" / "data" / "references"
    for sid in ("paper-v1", "test-v2", "hard-v2", "val-v1"):
        mf = json.loads((root / sid / "manifest.json").read_text(encoding="utf-8"))
        suite = get_suite(sid)
        n = len(suite)
        assert mf["suite"]["size"] == n
        # the first instances' hashes, drawn here, are the shipped ones
        k = min(n, 25)
        assert mf["suite"]["hashes"][:k] == [suite.hash_of(i) for i in range(k)], sid


def test_tie_keys_are_exact_and_monotone():
    from attgym.core.ties import TIE_BITS, tie_round, tie_round_array

    rng = np.random.default_rng(0)
    x = np.sort(rng.lognormal(0.0, 3.0, 2000))
    k = tie_round_array(x)
    assert np.all(np.diff(k) >= 0)  # monotone
    assert np.all(np.abs(k - x) <= x * 2.0**-TIE_BITS)  # within half a quantum
    assert [tie_round(float(v)) for v in x[:50]] == k[:50].tolist()
    # one ulp apart: the same key (away from a rounding boundary)
    y = np.nextafter(x, np.inf)
    assert np.mean(tie_round_array(y) == k) > 0.999
    assert tie_round(0.0) == 0.0 and tie_round(float("inf")) == float("inf")
