"""Waypoint paths shared by the core tests (grid-like steps, inside and across |sigma| = 1)."""

from __future__ import annotations

import numpy as np


def walk(
    rng: np.random.Generator, n: int, step: float = 1.0 / 6.0, start=(0.1, 0.2, 0.0)
) -> np.ndarray:
    """A random walk of ``n`` waypoints with grid-sized steps that stays inside the sphere."""
    pts = [np.asarray(start, dtype=float)]
    while len(pts) < n:
        d = rng.integers(-1, 2, size=3)
        if not d.any():
            continue
        nxt = pts[-1] + step * d
        if np.linalg.norm(nxt) < 0.95:
            pts.append(nxt)
    return np.array(pts)


def crossing(end_in_shadow: bool = True) -> np.ndarray:
    """A path that crosses the boundary |sigma| = 1 (a 180 deg rotation) along +x.

    With ``end_in_shadow`` the path ends after the crossing, so the last waypoint is
    stored as a shadow set.
    """
    a = [
        [0.5, 0.1, 0.0],
        [0.7, 0.1, 0.05],
        [0.85, 0.1, 0.1],
        [0.99, 0.1, 0.1] / np.linalg.norm([0.99, 0.1, 0.1]),
    ]
    b = [[-0.85, -0.1, -0.15], [-0.7, -0.15, -0.15]]
    pts = np.array(a + b)
    return pts if end_in_shadow else pts[:4]


def origin_flip() -> np.ndarray:
    """A path that crosses the boundary, then reaches the origin in shadow mode."""
    pts = [
        [0.7, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [-0.8, 0.0, 0.0],
        [-0.5, 0.0, 0.0],
        [-0.25, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.1, 0.2, 0.0],
    ]
    return np.array(pts, dtype=float)
