"""Figures of plans and trajectories, like the paper's Figs. 1-5 (matplotlib, Agg).

Every function returns a :class:`matplotlib.figure.Figure` made without :mod:`pyplot`
(no global state, no GUI backend; safe in workers and in an environment's ``render``), or
draws into a given axes. Save with ``fig.savefig(path)``, or turn a figure into an image
with :func:`figure_to_rgb` (the environment's ``render_mode="rgb_array"``).

* :func:`plot_grid_paths` - the MRP grid with waypoint paths (Fig. 1);
* :func:`plot_mrp_obstacles` - keep-out/keep-in cones as regions of MRP space (Fig. 2);
* :func:`plot_boresight_sphere` - a boresight's inertial direction along trajectories on
  the unit sphere, with the cones (Figs. 3 and 5);
* :func:`plot_wheels` - wheel speeds, motor torques and powers (Fig. 4).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from attgym.core.mrp import dcm_to_mrp, mrp_switch, mrp_to_dcm
from attgym.model.constraints import Constraint, KeepOut, as_constraints

__all__ = [
    "figure_to_rgb",
    "new_figure",
    "plot_boresight_sphere",
    "plot_grid_paths",
    "plot_mrp_obstacles",
    "plot_wheels",
]

FloatArray = NDArray[np.float64]

#: Dense samples per trajectory drawn by the sphere and grid plots.
CURVE_SAMPLES = 400

_COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
)
_STYLES = ("-", "--", ":", "-.")


def new_figure(figsize: tuple[float, float] = (6.4, 4.8), dpi: float = 100.0) -> Figure:
    """A figure with an Agg canvas attached (no pyplot).

    Parameters
    ----------
    figsize : (float, float)
        Width and height, inches.
    dpi : float
        Dots per inch.

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def figure_to_rgb(fig: Figure) -> NDArray[np.uint8]:
    """Render a figure to an RGB image.

    Parameters
    ----------
    fig : Figure
        Any figure (an Agg canvas is attached if it has none).

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        ``H, W`` = figure size in inches times dpi.
    """
    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])


def _sigma_series(obj: Any) -> FloatArray:
    """Attitude samples (S, 3) of a trajectory-like object, dense where possible."""
    traj = getattr(obj, "trajectory", obj)
    if hasattr(traj, "sigma_short") and hasattr(traj, "uniform_times"):
        return np.asarray(traj.sigma_short(traj.uniform_times(CURVE_SAMPLES)), dtype=np.float64)
    s = np.asarray(obj, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 3:
        raise ValueError(
            f"a path must be an (S, 3) array of MRPs, a Trajectory, an Evaluation or a Plan; "
            f"got an array of shape {s.shape}"
        )
    return s


def _waypoints(obj: Any) -> FloatArray:
    w = getattr(obj, "waypoints", obj)
    s = np.asarray(w, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (k, 3), got {s.shape}")
    return mrp_switch(s)


def _polyline_breaks(s: FloatArray, jump: float = 1.0) -> list[FloatArray]:
    """Split a short-set MRP polyline where it jumps across the unit sphere."""
    if len(s) < 2:
        return [s]
    cut = np.flatnonzero(np.linalg.norm(np.diff(s, axis=0), axis=1) > jump) + 1
    return [p for p in np.split(s, cut) if len(p)]


def _unit_sphere(ax: Any, color: str = "0.85", n: int = 24) -> None:
    u = np.linspace(0.0, 2.0 * np.pi, n)
    v = np.linspace(0.0, np.pi, n // 2)
    x = np.outer(np.cos(u), np.sin(v))
    y = np.outer(np.sin(u), np.sin(v))
    z = np.outer(np.ones_like(u), np.cos(v))
    ax.plot_wireframe(x, y, z, color=color, linewidth=0.4)


def _figure_of(ax: Axes) -> Figure:
    """The root figure of an axes (through sub-figures)."""
    fig: Any = ax.figure
    while not isinstance(fig, Figure):
        fig = fig.figure
    return fig


def _axes3d(fig: Figure, ax: Axes | None) -> Any:
    if ax is not None:
        if getattr(ax, "name", "") != "3d":
            raise ValueError("ax must be a 3-D axes (projection='3d')")
        return ax
    return fig.add_subplot(projection="3d")


def _box(ax: Any, r: float = 1.05) -> None:
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_zlim(-r, r)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def _labels(paths: Mapping[str, Any] | Sequence[Any]) -> list[tuple[str, Any]]:
    if isinstance(paths, Mapping):
        return [(str(k), v) for k, v in paths.items()]
    return [(f"path {m + 1}", v) for m, v in enumerate(paths)]


def plot_grid_paths(
    grid: Any,
    paths: Mapping[str, Any] | Sequence[Any] = (),
    ax: Axes | None = None,
    title: str | None = None,
    show_blocked: bool = True,
) -> Figure:
    """The MRP grid and waypoint paths through it (paper Fig. 1, in 3-D).

    Parameters
    ----------
    grid : MRPGrid
        Free nodes are drawn as small grey dots, constrained ones as red crosses.
    paths : mapping of label to path, or sequence of paths
        A path is an array of waypoints (k, 3) or an object with ``.waypoints`` (a
        :class:`~attgym.planning.Plan`). Segments that cross the unit sphere (a jump of
        more than 1 between short sets, docs/design.md §4) are not drawn as lines.
    ax : 3-D Axes, optional
        Draw into it instead of a new figure.
    title : str, optional
    show_blocked : bool
        Draw the nodes that violate a constraint.

    Returns
    -------
    Figure
    """
    fig = new_figure((6.4, 6.0)) if ax is None else _figure_of(ax)
    a3 = _axes3d(fig, ax)
    s = np.asarray(grid.sigma)
    free = np.asarray(grid.free)
    a3.scatter(*s[free].T, s=2, c="0.6", alpha=0.35, depthshade=False, label="free node")
    if show_blocked and np.any(~free):
        a3.scatter(*s[~free].T, s=10, c="tab:red", marker="x", alpha=0.7, label="constrained node")
    for m, (label, p) in enumerate(_labels(paths)):
        w = _waypoints(p)
        color = _COLORS[m % len(_COLORS)]
        style = _STYLES[m % len(_STYLES)]
        width = max(3.0 - 0.5 * m, 1.0)
        for piece in _polyline_breaks(w):
            a3.plot(
                *piece.T, color=color, linewidth=width, linestyle=style, marker="o", markersize=3
            )
        a3.plot([], [], color=color, linewidth=width, linestyle=style, label=label)
        a3.scatter(*w[0], color="k", marker="s", s=25)
        a3.scatter(*w[-1], color="k", marker="*", s=60)
    a3.set_xlabel(r"$\sigma_1$")
    a3.set_ylabel(r"$\sigma_2$")
    a3.set_zlabel(r"$\sigma_3$")
    _box(a3)
    a3.legend(loc="upper left", fontsize="small")
    a3.set_title(title or f"MRP grid, N = {grid.N} (square: start, star: goal)")
    return fig


def _cone_attitudes(c: Constraint, n_circle: int, n_roll: int) -> FloatArray:
    """Attitudes whose boresight lies on the cone's edge: the obstacle's surface in MRP space."""
    d = np.asarray(c.direction_N)
    beta = c.half_angle
    bores = [np.asarray(b) for b in c.boresights_B]
    # orthonormal frame around d
    t = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, t)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_circle, endpoint=False)
    edge = np.cos(beta) * d + np.sin(beta) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    out = []
    psi = np.linspace(0.0, 2.0 * np.pi, n_roll, endpoint=False)
    for b in bores:
        for v in edge:
            R0 = _align(b, v)  # [NB]: b -> v
            for ang in psi:
                R = _axis_rotation(v, ang) @ R0
                out.append(R.T)  # [BN]
    return dcm_to_mrp(np.array(out))


def _axis_rotation(e: FloatArray, ang: float) -> FloatArray:
    """Active rotation matrix by ``ang`` about unit axis ``e`` (Rodrigues), (3, 3)."""
    K = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return np.eye(3) + np.sin(ang) * K + (1.0 - np.cos(ang)) * (K @ K)


def _align(a: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest active rotation taking unit ``a`` to unit ``b``, (3, 3)."""
    v = np.cross(a, b)
    s = float(np.linalg.norm(v))
    c = float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        t = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e = np.cross(a, t)
        return _axis_rotation(e / np.linalg.norm(e), np.pi)
    return _axis_rotation(v / s, float(np.arctan2(s, c)))


def plot_mrp_obstacles(
    constraints: Sequence[Constraint],
    grid: Any | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    n_circle: int = 48,
    n_roll: int = 72,
) -> Figure:
    """Constraint cones as regions of MRP space (paper Fig. 2).

    Each cone's surface is the set of attitudes whose boresight lies on the cone edge,
    ``([BN]^T b_B) . d_N = cos(beta)``: ``n_circle`` edge directions times ``n_roll``
    rotations about them, drawn as points (short MRP sets). With a grid, its
    constrained nodes are drawn too.

    Parameters
    ----------
    constraints : sequence of KeepOut / KeepIn
    grid : MRPGrid, optional
    ax : 3-D Axes, optional
    title : str, optional
    n_circle, n_roll : int
        Surface sampling.

    Returns
    -------
    Figure
    """
    cons = as_constraints(constraints)
    fig = new_figure((6.4, 6.0)) if ax is None else _figure_of(ax)
    a3 = _axes3d(fig, ax)
    _unit_sphere(a3)
    for m, c in enumerate(cons):
        pts = _cone_attitudes(c, n_circle, n_roll)
        kind = "keep-out" if isinstance(c, KeepOut) else "keep-in"
        a3.scatter(
            *pts.T,
            s=1,
            color=_COLORS[m % len(_COLORS)],
            alpha=0.4,
            depthshade=False,
            label=f"{kind} {m + 1} ({c.half_angle_deg:g} deg)",
        )
    if grid is not None:
        s = np.asarray(grid.sigma)
        blocked = ~np.asarray(grid.free)
        if np.any(blocked):
            a3.scatter(*s[blocked].T, s=12, c="k", marker="x", label="constrained grid node")
    a3.set_xlabel(r"$\sigma_1$")
    a3.set_ylabel(r"$\sigma_2$")
    a3.set_zlabel(r"$\sigma_3$")
    _box(a3)
    a3.legend(loc="upper left", fontsize="small", markerscale=6)
    a3.set_title(title or "Constraint boundaries in MRP space")
    return fig


def boresight_directions(sigma_BN: ArrayLike, boresight_B: ArrayLike) -> FloatArray:
    """Inertial direction ``[BN]^T b_B`` of a body-fixed boresight.

    Parameters
    ----------
    sigma_BN : array_like, shape (S, 3)
        Attitudes (any MRP set).
    boresight_B : array_like, shape (3,)
        Boresight in B (normalised here).

    Returns
    -------
    ndarray, shape (S, 3)
        Unit vectors in N.
    """
    b = np.asarray(boresight_B, dtype=np.float64)
    b = b / np.linalg.norm(b)
    C = mrp_to_dcm(np.asarray(sigma_BN, dtype=np.float64))
    return np.asarray(np.einsum("...ji,j->...i", C, b), dtype=np.float64)


def _cone_circle(c: Constraint, n: int = 181) -> FloatArray:
    d = np.asarray(c.direction_N)
    t = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, t)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, n)
    beta = c.half_angle
    return np.cos(beta) * d + np.sin(beta) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)


def plot_boresight_sphere(
    paths: Mapping[str, Any] | Sequence[Any],
    constraints: Sequence[Constraint] = (),
    boresight_B: ArrayLike | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (6.0, 6.0),
    dpi: float = 100.0,
    view: tuple[float, float] | None = None,
) -> Figure:
    """A boresight's inertial direction along trajectories, on the unit sphere (Figs. 3, 5).

    Parameters
    ----------
    paths : mapping of label to path, or sequence of paths
        A path is an attitude series (S, 3) of MRPs ``sigma_BN``, a
        :class:`~attgym.model.trajectory.Trajectory`, or an object with ``.trajectory``
        (:class:`~attgym.model.costs.Evaluation`, :class:`~attgym.planning.Plan`), sampled
        at :data:`CURVE_SAMPLES` times. Start: square; end: star.
    constraints : sequence of KeepOut / KeepIn
        Drawn as circles of half-angle ``beta`` around ``d_N`` (keep-out red, keep-in green).
    boresight_B : array_like, shape (3,), optional
        Body-frame boresight; default the first constraint's (first) boresight, else ``b_x``.
    ax : 3-D Axes, optional
        Draw into it instead of a new figure.
    title : str, optional
    figsize : (float, float)
        Inches, for a new figure.
    dpi : float
        For a new figure (``figure_to_rgb`` gives ``figsize * dpi`` pixels).
    view : (elev, azim), optional
        Camera angles, deg; default looking at the mean of the drawn directions.

    Returns
    -------
    Figure
    """
    cons = as_constraints(constraints)
    if boresight_B is None:
        if cons:
            c0 = cons[0]
            boresight_B = c0.boresight_B if isinstance(c0, KeepOut) else c0.boresights_B[0]
        else:
            boresight_B = (1.0, 0.0, 0.0)
    fig = new_figure(figsize, dpi) if ax is None else _figure_of(ax)
    a3 = _axes3d(fig, ax)
    _unit_sphere(a3, color="0.88")
    drawn = []
    for m, c in enumerate(cons):
        circ = _cone_circle(c)
        color = "tab:red" if isinstance(c, KeepOut) else "tab:green"
        kind = "keep-out" if isinstance(c, KeepOut) else "keep-in"
        a3.plot(*circ.T, color=color, linewidth=1.5, label=f"{kind} {m + 1}")
        a3.scatter(*c.direction_N, color=color, marker="+", s=40)
        drawn.append(np.asarray(c.direction_N)[None, :])
    for m, (label, p) in enumerate(_labels(paths)):
        b_N = boresight_directions(_sigma_series(p), boresight_B)
        color = _COLORS[m % len(_COLORS)]
        style = _STYLES[m % len(_STYLES)]
        a3.plot(
            *b_N.T, color=color, linewidth=max(3.0 - 0.5 * m, 1.0), linestyle=style, label=label
        )
        a3.scatter(*b_N[0], color=color, marker="s", s=25)
        a3.scatter(*b_N[-1], color=color, marker="*", s=60)
        drawn.append(b_N)
    if view is None and drawn:
        mean = np.mean([d.mean(axis=0) for d in drawn], axis=0)  # each object weighs the same
        nrm = float(np.linalg.norm(mean))
        if nrm > 1e-9:
            mean /= nrm
            view = (
                float(np.degrees(np.arcsin(mean[2]))),
                float(np.degrees(np.arctan2(mean[1], mean[0]))),
            )
    if view is not None:
        a3.view_init(elev=view[0], azim=view[1])
    for k, name in enumerate((r"$\hat n_1$", r"$\hat n_2$", r"$\hat n_3$")):
        axis = np.zeros(3)
        axis[k] = 1.25
        a3.plot(*np.stack([np.zeros(3), axis]).T, color="0.4", linewidth=0.8)
        a3.text(*(axis * 1.05), name, color="0.3")
    _box(a3, 1.0)
    a3.set_axis_off()
    a3.legend(loc="upper left", fontsize="small")
    b = np.asarray(boresight_B, dtype=np.float64)
    a3.set_title(title or f"Boresight b_B = {np.round(b / np.linalg.norm(b), 3).tolist()} in N")
    return fig


def plot_wheels(
    evaluation: Any, title: str | None = None, wheel_labels: Sequence[str] | None = None
) -> Figure:
    """Wheel speeds, motor torques and powers along a trajectory (paper Fig. 4).

    Parameters
    ----------
    evaluation : Evaluation
        From :func:`attgym.model.costs.evaluate_path` (or an object with ``.evaluation``,
        a Plan): ``t`` (S,) s, ``Omega`` (S, M) rad/s, ``u_s`` (S, M) N m, ``W`` (S, M) W.
    title : str, optional
    wheel_labels : sequence of str, optional
        One per wheel; default ``RW1..RWM``.

    Returns
    -------
    Figure
        Three stacked panels sharing the time axis.
    """
    ev = getattr(evaluation, "evaluation", evaluation)
    t = np.asarray(ev.t)
    series = (
        (np.asarray(ev.Omega), r"$\Omega$ [rad/s]"),
        (np.asarray(ev.u_s), r"$u_s$ [N m]"),
        (np.asarray(ev.W), r"$W$ [W]"),
    )
    M = series[0][0].shape[1]
    names = list(wheel_labels) if wheel_labels is not None else [f"RW{m + 1}" for m in range(M)]
    if len(names) != M:
        raise ValueError(f"wheel_labels has {len(names)} names for {M} wheels")
    fig = new_figure((7.0, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    for a, (y, ylabel) in zip(axes, series, strict=True):
        for m in range(M):
            a.plot(t, y[:, m], color=_COLORS[m % len(_COLORS)], label=names[m])
        a.set_ylabel(ylabel)
        a.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small", ncol=M)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or f"Reaction wheels ({M})")
    fig.tight_layout()
    return fig
