"""The environment's per-node observation block (:func:`node_block`) against NumPy.

The block is ``[sigma_BN, sigma_GB, [BN] d_N of every cone row]`` of every node, clipped
to ``[-1, 1]`` and stored as float32, and the distance of every node to the goal. The
NumPy definition (``mrp_to_dcm``, ``dcm_to_mrp``, ``mrp_switch``, ``mrp_distance``) sums
the DCM's matrix products in another order, so the block is held to it within a few
float64 rounding errors (a float32 entry may round the other way, and a relative
rotation of 180 deg, ``|sigma_GB| = 1``, may come out as either of its two equal sets);
the distance is the same bits. The episodes' digests (``tests/test_env_digest.py``)
hold the block's exact bits.
"""

from __future__ import annotations

import numpy as np
import pytest

from attgym.core.mrp import dcm_to_mrp, mrp_distance, mrp_switch, mrp_to_dcm
from attgym.envs.observation_kernels import node_block
from attgym.model.mrp_grid import MRPGrid


def _reference(sigma: np.ndarray, i_goal: int, d_N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    C = mrp_to_dcm(sigma)  # (K, 3, 3)
    rel = mrp_switch(dcm_to_mrp(C[i_goal] @ np.swapaxes(C, 1, 2)))
    cones = np.einsum("kij,rj->kri", C, d_N).reshape(len(sigma), -1)
    block = np.clip(np.concatenate([sigma, rel, cones], axis=1), -1.0, 1.0)
    return block, mrp_distance(sigma, sigma[i_goal])


@pytest.mark.parametrize("N", [2, 4, 6, 9])
@pytest.mark.parametrize("rows", [0, 1, 5])
def test_node_block_equals_numpy_definition(N: int, rows: int) -> None:
    rng = np.random.default_rng(10 * N + rows)
    sigma = np.array(MRPGrid(N).sigma)
    k = rng.integers(0, len(sigma), size=2)
    sigma[k] = rng.uniform(-0.5, 0.5, size=(2, 3))  # exact endpoints
    d_N = rng.normal(size=(rows, 3))
    d_N /= np.linalg.norm(d_N, axis=1, keepdims=True)
    for i_goal in (int(k[1]), 0, len(sigma) // 2):
        block = np.empty((len(sigma), 6 + 3 * rows), dtype=np.float32)
        d_goal = np.empty(len(sigma))
        node_block(sigma, i_goal, d_N, block, d_goal)
        want, want_d = _reference(sigma, i_goal, d_N)
        half_turn = np.abs(np.linalg.norm(want[:, 3:6], axis=1) - 1.0) < 1e-6
        flip = half_turn & (np.abs(block[:, 3:6] + want[:, 3:6]).max(axis=1) < 1e-6)
        want[flip, 3:6] *= -1.0
        np.testing.assert_allclose(block, want, rtol=0.0, atol=1e-6)
        np.testing.assert_array_equal(d_goal, want_d)
