"""The figures of a benchmark report, drawn without :mod:`pyplot`.

* :func:`plot_profile` - ``performance_profile.png``: the share of instances within a
  cost ratio tau of the reference, per solver (taus from :func:`profile_taus`);
* :func:`plot_scatter` - ``cost_scatter.png``: policy cost against the reference's per
  instance (log-log), failures on a line of their own;
* :func:`plot_examples` - ``examples.png``: a few instances (:class:`Example`, e.g. from
  :func:`examples_from_runs`), each solver's path in MRP space next to the boresight on
  the unit sphere.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas
(:func:`new_figure`), never through :mod:`pyplot`, so reports can be written from worker
processes; :func:`save_png` writes one atomically.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from attgym.benchmark.comparison import Comparison
from attgym.benchmark.results import InstanceKey, RunResult, atomic_write_bytes
from attgym.plotting import _COLORS, _STYLES  # one palette for every figure

__all__ = [
    "Example",
    "examples_from_runs",
    "new_figure",
    "plot_examples",
    "plot_profile",
    "plot_scatter",
    "profile_taus",
    "resolve_examples",
    "save_png",
]

_REF_COLOR = "k"


@dataclass(frozen=True)
class Example:
    """One instance to draw in ``examples.png``.

    Parameters
    ----------
    title : str
        Panel title, e.g. ``"test[3]"``.
    paths : mapping of str to array_like
        Solver label -> waypoints ``(k, 3)`` (MRPs). The reference's path is drawn in
        black, the others in colour.
    scenario : Scenario, optional
        The instance. With it, the continuous trajectories are fitted and the boresight
        is drawn on the unit sphere with the constraint cones
        (:func:`attgym.plotting.plot_boresight_sphere`).
    reference : str, optional
        Which label of ``paths`` is the reference.
    """

    title: str
    paths: Mapping[str, ArrayLike]
    scenario: Any = None
    reference: str | None = None


ExamplesArg = (
    Sequence[Example]
    | Mapping[InstanceKey, Any]
    | Callable[[Sequence[RunResult], RunResult], Sequence[Example]]
)


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A figure of ``figsize`` inches at 110 dpi on the Agg canvas (no :mod:`pyplot`)."""
    fig = Figure(figsize=figsize, dpi=110)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` as PNG, atomically; returns ``path``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def profile_taus(ratios: Mapping[str, np.ndarray]) -> np.ndarray:
    """The performance profile's thresholds: 400 log-spaced taus over the ratios, and 1."""
    fin = np.concatenate([r[np.isfinite(r)] for r in ratios.values()] + [np.ones(1)])
    lo = max(float(fin[fin > 0].min()) if np.any(fin > 0) else 1.0, 1e-6)
    hi = float(fin.max())
    lo, hi = min(lo, 1.0) / 1.02, max(hi, 1.0) * 1.05
    return np.unique(np.concatenate([np.geomspace(lo, hi, 400), [1.0]]))


def plot_profile(
    path: Path,
    taus: np.ndarray,
    prof: Mapping[str, np.ndarray],
    success: Mapping[str, float | None],
    cost: str,
    ref: str,
) -> Path:
    """Draw ``performance_profile.png``: ``rho(tau)`` per solver against ``ref``."""
    fig = new_figure((6.4, 4.4))
    ax = fig.add_subplot()
    for m, (name, rho) in enumerate(prof.items()):
        s = success.get(name)
        label = name if s is None else f"{name} (success {100 * s:.0f}%)"
        ax.step(taus, rho, where="post", color=_COLORS[m % len(_COLORS)], label=label)
    ax.axvline(1.0, color=_REF_COLOR, linestyle="--", linewidth=1.0, label=f"{ref} (tau = 1)")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(f"tau: {cost} cost ratio to {ref}")
    ax.set_ylabel("share of instances with ratio <= tau")
    ax.set_title(f"Performance profile ({cost})")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), fontsize="small", ncol=2)
    return save_png(fig, path)


def plot_scatter(path: Path, compares: Sequence[Comparison], cost: str, ref: str) -> Path:
    """Draw ``cost_scatter.png``: each solver's cost against ``ref``'s per instance."""
    fig = new_figure((5.6, 5.2))
    ax = fig.add_subplot()
    xs_all: list[float] = []
    ys_all: list[float] = []
    for c in compares:
        for i in c.instances:
            if i.reference_cost is not None and i.reference_cost > 0:
                xs_all.append(i.reference_cost)
                if i.policy_cost is not None and i.policy_cost > 0:
                    ys_all.append(i.policy_cost)
    if not xs_all:
        xs_all = [1.0]
    lo = min(xs_all + ys_all) / 1.3
    hi = max(xs_all + ys_all) * 1.3
    fail_y = hi * 1.25
    for m, c in enumerate(compares):
        color = _COLORS[m % len(_COLORS)]
        inst = [i for i in c.instances if i.reference_cost is not None and i.reference_cost > 0]
        ok = [i for i in inst if i.policy_cost is not None and i.policy_cost > 0]
        bad = [i for i in inst if i.policy_cost is None]
        ax.scatter(
            [float(i.reference_cost or 0.0) for i in ok],
            [float(i.policy_cost or 0.0) for i in ok],
            s=14,
            color=color,
            alpha=0.75,
            label=f"{c.solver} ({len(ok)} solved)",
        )
        if bad:
            ax.scatter(
                [float(i.reference_cost or 0.0) for i in bad],
                [fail_y] * len(bad),
                s=24,
                marker="x",
                color=color,
                label=f"{c.solver}: {len(bad)} failed",
            )
    ax.plot([lo, hi], [lo, hi], color=_REF_COLOR, linewidth=1.0, label=f"policy = {ref}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, fail_y * 1.3)
    ax.set_xlabel(f"{ref} {cost}")
    ax.set_ylabel(f"policy {cost}")
    if any(i.policy_cost is None for c in compares for i in c.instances):
        ax.axhline(hi, color="0.5", linestyle=":", linewidth=1.0)
        ax.text(lo * 1.05, fail_y, "failed", va="center", fontsize="small", color="0.3")
    ax.set_title(f"{cost} per instance (below the diagonal: cheaper than {ref})", fontsize="medium")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize="small", ncol=2)
    return save_png(fig, path)


def examples_from_runs(
    runs: Sequence[RunResult], reference: RunResult, scenarios: Mapping[InstanceKey, Any]
) -> list[Example]:
    """Examples from the waypoints stored in the runs.

    Parameters
    ----------
    runs : sequence of RunResult
    reference : RunResult
    scenarios : mapping of (suite, index) to Scenario or None
        The instances to draw.

    Returns
    -------
    list of Example
        One per key; each holds the stored waypoints of every run (and the reference)
        that solved the instance and stored its path.
    """
    out = []
    for key, sc in scenarios.items():
        key = (str(key[0]), int(key[1]))
        paths: dict[str, ArrayLike] = {}
        for run in (reference, *runs):
            res = run.by_key().get(key)
            if res is not None and res.success and res.waypoints:
                paths[run.solver] = res.waypoints
        out.append(Example(f"{key[0]}[{key[1]}]", paths, sc, reference.solver))
    return out


def resolve_examples(
    examples: ExamplesArg, runs: Sequence[RunResult], reference: RunResult
) -> list[Example]:
    """The :class:`Example` objects of a ``write_report(examples=...)`` argument."""
    if callable(examples):
        got = list(examples(runs, reference))
    elif isinstance(examples, Mapping):
        got = examples_from_runs(runs, reference, examples)
    else:
        got = list(examples)
    for e in got:
        if not isinstance(e, Example):
            raise TypeError(f"examples must give Example objects, got {type(e).__name__}")
    return got


def _fit_paths(ex: Example) -> dict[str, Any]:
    """Continuous trajectories where the scenario allows, else the raw waypoints."""
    out: dict[str, Any] = {}
    for label, wp in ex.paths.items():
        w = np.asarray(wp, dtype=float)
        if ex.scenario is not None:
            try:
                from attgym.model.trajectory import Trajectory

                sc = ex.scenario
                out[label] = Trajectory.for_scenario(sc, w)
                continue
            except Exception:  # a path that can not be fitted is drawn raw
                pass
        out[label] = w
    return out


def _mrp_panel(ax: Any, ex: Example) -> None:
    u = np.linspace(0.0, 2.0 * np.pi, 24)
    v = np.linspace(0.0, np.pi, 12)
    ax.plot_wireframe(
        np.outer(np.cos(u), np.sin(v)),
        np.outer(np.sin(u), np.sin(v)),
        np.outer(np.ones_like(u), np.cos(v)),
        color="0.88",
        linewidth=0.4,
    )
    # colours and line styles by position, as in attgym.plotting, so that the MRP panel and
    # the boresight panel of an example agree
    for m, (label, wp) in enumerate(ex.paths.items()):
        w = np.asarray(wp, dtype=float)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) == 0:
            raise ValueError(f"example {ex.title!r}: path {label!r} must have shape (k, 3)")
        color = _COLORS[m % len(_COLORS)]
        style = _STYLES[m % len(_STYLES)]
        tag = f"{label} (reference)" if label == ex.reference else label
        # break the polyline where it jumps across |sigma| = 1 (the same attitude)
        jumps = np.flatnonzero(np.linalg.norm(np.diff(w, axis=0), axis=1) > 1.0) + 1
        for k, piece in enumerate(np.split(w, jumps)):
            ax.plot(
                *piece.T,
                color=color,
                linewidth=max(3.0 - 0.5 * m, 1.0),
                linestyle=style,
                marker="o",
                markersize=2.5,
                label=tag if k == 0 else None,
            )
        ax.scatter(*w[0], color="k", marker="s", s=20)
        ax.scatter(*w[-1], color="k", marker="*", s=50)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_zlim(-1, 1)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    for set_ticks in (ax.set_xticks, ax.set_yticks, ax.set_zticks):
        set_ticks([-1.0, 0.0, 1.0])
    ax.set_xlabel("sigma_1")
    ax.set_ylabel("sigma_2")
    ax.set_zlabel("sigma_3")
    ax.set_title(f"{ex.title}: waypoints in MRP space", fontsize="medium")
    ax.legend(loc="upper left", fontsize="x-small")


def _sphere_plotter() -> Callable[..., Any] | None:
    try:
        from attgym.plotting import plot_boresight_sphere
    except ImportError:
        return None
    return plot_boresight_sphere


def plot_examples(path: Path, examples: Sequence[Example]) -> Path:
    """Draw ``examples.png``: each example's paths in MRP space and its boresight."""
    sphere = _sphere_plotter()
    with_sphere = sphere is not None and any(e.scenario is not None for e in examples)
    ncol = 2 if with_sphere else 1
    n = max(len(examples), 1)
    fig = new_figure((5.2 * ncol, 4.8 * n))
    for row, ex in enumerate(examples):
        ax = fig.add_subplot(n, ncol, row * ncol + 1, projection="3d")
        _mrp_panel(ax, ex)
        if with_sphere and sphere is not None:
            ax2 = fig.add_subplot(n, ncol, row * ncol + 2, projection="3d")
            if ex.scenario is not None and ex.paths:
                sphere(
                    _fit_paths(ex),
                    constraints=ex.scenario.constraints,
                    ax=ax2,
                    title=f"{ex.title}: boresight in N",
                )
            else:
                ax2.set_axis_off()
                ax2.set_title(f"{ex.title}: no scenario given", fontsize="medium")
    if not examples:
        fig.text(0.5, 0.5, "no examples", ha="center")
    return save_png(fig, path)
