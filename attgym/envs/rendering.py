"""Frames of the environment's ``render_mode="rgb_array"`` (matplotlib Agg, no pyplot).

Draws with :func:`attgym.plotting.plot_boresight_sphere`: the first constraint's boresight
along the visited nodes and along the intermediate trajectory to the goal (the one that
defines the reward), with the keep-out and keep-in cones on the unit sphere.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.model.scenario import Scenario
from attgym.model.trajectory import Trajectory
from attgym.plotting import figure_to_rgb, plot_boresight_sphere

__all__ = ["FRAME_DPI", "FRAME_INCHES", "render_rgb"]

#: Frame size: ``FRAME_INCHES * FRAME_DPI`` pixels square.
FRAME_INCHES = 4.8
FRAME_DPI = 100.0


def render_rgb(
    scenario: Scenario,
    sigma_nodes: NDArray[np.float64],
    sigma_goal: NDArray[np.float64],
    title: str,
) -> NDArray[np.uint8]:
    """One RGB frame of an episode.

    Parameters
    ----------
    scenario : Scenario
        The instance (constraints, end rates, time law).
    sigma_nodes : ndarray, shape (k, 3)
        Attitudes ``sigma_BN`` of the visited nodes, start first.
    sigma_goal : ndarray, shape (3,)
        Goal attitude.
    title : str

    Returns
    -------
    ndarray of uint8, shape (480, 480, 3)
    """
    wp = np.asarray(sigma_nodes, dtype=np.float64)
    if np.linalg.norm(wp[-1] - sigma_goal) > 0.0:
        wp = np.vstack([wp, sigma_goal[None, :]])
    traj = Trajectory.for_scenario(scenario, wp)
    paths: dict[str, Any] = {"trajectory to goal": traj}
    if sigma_nodes.shape[0] > 1:
        paths["visited nodes"] = np.asarray(sigma_nodes, dtype=np.float64)
    fig = plot_boresight_sphere(
        paths,
        scenario.constraints,
        title=title,
        figsize=(FRAME_INCHES, FRAME_INCHES),
        dpi=FRAME_DPI,
    )
    fig.axes[0].title.set_fontsize("small")
    return figure_to_rgb(fig)
