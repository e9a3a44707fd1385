"""Benchmark reports: Markdown + JSON + PNG from stored runs (docs/design.md §8).

:func:`write_report` scores one or more solver runs against the A* reference with
:func:`attgym.benchmark.comparison.compare` and writes, atomically, into one folder:

==========================  ===========================================================
``report.md``               summary table, how to read it, provenance (seeds, versions,
                            machines)
``report.json``             every number of the report (strict JSON; undefined -> null)
``performance_profile.png``  share of instances within a cost ratio tau of A*
``cost_scatter.png``        policy cost against A* cost per instance (log-log)
``examples.png``            a few instances: each solver's path next to A*'s (optional)
==========================  ===========================================================

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, never
through :mod:`pyplot`, so reports can be written from worker processes.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from attgym.benchmark.comparison import Comparison, Estimate, Strata, ViolationStats, compare
from attgym.benchmark.metrics import feasible_success, performance_profile
from attgym.benchmark.results import (
    InstanceKey,
    RunResult,
    atomic_write_bytes,
    atomic_write_text,
)
from attgym.constants import DEFAULT_COST
from attgym.model.objective import Objective, trajectory_cost
from attgym.plotting import _COLORS, _STYLES  # one palette for every figure
from attgym.tables import text_table

__all__ = [
    "REPORT_SCHEMA_VERSION",
    "Example",
    "examples_from_runs",
    "format_table",
    "write_report",
]

#: Version of the layout of ``report.json``.
REPORT_SCHEMA_VERSION = 1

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


# --------------------------------------------------------------------------- formatting


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|")


def _num(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100.0 * x:.1f}%"


def _with_ci(block: Estimate, fmt: Callable[[float | None], str]) -> str:
    v = block.value
    lo, hi = block.ci
    if v is None:
        return "n/a"
    if lo is None or hi is None:
        return fmt(v)
    return f"{fmt(v)} [{fmt(lo)}, {fmt(hi)}]"


def _duration(s: float | None) -> str:
    if s is None:
        return "n/a"
    if s < 1e-3:
        return f"{s * 1e6:.0f} us"
    if s < 1.0:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def _speedup(x: float | None) -> str:
    if x is None:
        return "n/a"
    return f"{x:.3g}x"


def _conf(results: Comparison) -> str:
    alpha = float(results.bootstrap.get("alpha", 0.05))
    return f"{100.0 * (1.0 - alpha):g}% CI"


def _gap(c: Comparison | None) -> str:
    """``median / mean`` gap (%) to the best-known cost, from a comparison against it."""
    if c is None:
        return "n/a"
    med, mean = c.ratio.median.value, c.ratio.mean.value
    if med is None or mean is None:
        return "n/a"
    return f"{100.0 * (med - 1.0):+.1f}% / {100.0 * (mean - 1.0):+.1f}%"


def _as_comparison(c: Comparison | Mapping[str, Any] | None) -> Comparison | None:
    return None if c is None or isinstance(c, Comparison) else Comparison.from_dict(c)


def _table_rows(
    results: Sequence[Comparison], gaps: Sequence[Comparison | None] | None = None
) -> tuple[list[str], list[list[str]]]:
    conf = _conf(results[0]) if results else "95% CI"
    header = [
        "solver",
        "success",
        f"mean ratio [{conf}]",
        f"median ratio [{conf}]",
        f"IQM ratio [{conf}]",
        "beats A*",
        "median planning time",
        "speed-up vs A*",
        "violations (worst margin)",
    ]
    if gaps is not None:
        header.append("gap to best known (median / mean)")
    rows = []
    for k, c in enumerate(results):
        r = c.ratio
        rows.append(
            [
                str(c.solver),
                f"{_pct(c.success_rate.value)} ({c.n_solved}/{c.n_scored})",
                _with_ci(r.mean, _num),
                _with_ci(r.median, _num),
                _with_ci(r.iqm, _num),
                _pct(c.beats.value),
                _duration(c.wall_time_s.policy.median),
                _speedup(c.wall_time_s.speedup_median),
                _violations(c.violations_policy),
            ]
        )
        if gaps is not None:
            rows[-1].append(_gap(gaps[k]))
    return header, rows


def _violations(v: ViolationStats) -> str:
    """``count (share) worst margin`` of a violations block."""
    text = str(v.count)
    if v.share_of_solved:
        text += f" ({_pct(v.share_of_solved)})"
    w = v.worst_margin_deg
    if w is not None and v.count:
        text += f", {w:.3g} deg"
    return text


def _timing_for(run: RunResult, timing_references: Sequence[RunResult]) -> RunResult | None:
    """The timing reference that shares ``run``'s timing session, if any."""
    return next((t for t in timing_references if run.timed_with(t)), None)


def _reference_row(
    reference: RunResult,
    cost: str,
    timing_reference: RunResult | None = None,
    gap_column: bool = False,
    gap: Comparison | None = None,
) -> list[str]:
    n = len(reference.results)
    ok = [r for r in reference.results if feasible_success(r)]
    # planning time only from a run timed beside the solvers (same run), never the stored times
    timed = () if timing_reference is None else timing_reference.results
    t = np.array([r.wall_time_s for r in timed], dtype=float)
    reached = [r for r in reference.results if r.success]
    bad = sum(1 for r in reached if r.min_margin_deg is not None and r.min_margin_deg <= 0.0)
    return [
        f"{reference.solver} (reference)",
        f"{_pct(len(ok) / n if n else None)} ({len(ok)}/{n})",
        "1 (by definition)",
        "1",
        "1",
        "-",
        _duration(float(np.median(t)) if t.size else None),
        "1x" if t.size else "n/a",
        str(bad),
    ] + ([_gap(gap)] if gap_column else [])


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(_md_escape(h) for h in header) + " |"]
    out.append("|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|")
    out += ["| " + " | ".join(_md_escape(x) for x in row) + " |" for row in rows]
    return "\n".join(out)


def format_table(
    compare_results: Comparison | Mapping[str, Any] | Sequence[Comparison | Mapping[str, Any]],
    gaps: Sequence[Comparison | Mapping[str, Any] | None] | None = None,
) -> str:
    """The summary table as aligned plain text, for the console.

    Parameters
    ----------
    compare_results : Comparison or sequence of Comparison
        Output(s) of :func:`attgym.benchmark.comparison.compare`, or their
        :meth:`~attgym.benchmark.comparison.Comparison.to_dict` (a report's
        ``runs[*].compare``).
    gaps : sequence of Comparison, optional
        Each solver's comparison against the best-known costs (a report's
        ``runs[*].best_known_compare``; None where there is none): adds the column of
        the median and mean gap to the best known.

    Returns
    -------
    str
        A header line, a rule and one line per solver (the columns of ``report.md``).
    """
    items: list[Any] = (
        [compare_results]
        if isinstance(compare_results, Comparison | Mapping)
        else list(compare_results)
    )
    results = [c if isinstance(c, Comparison) else Comparison.from_dict(c) for c in items]
    gap_list = None if gaps is None else [_as_comparison(g) for g in gaps]
    header, rows = _table_rows(results, gap_list)
    title = ""
    if results:
        c0 = results[0]
        title = f"{c0.cost} cost ratio vs {c0.reference_solver} on {c0.suite}-v{c0.suite_version}\n"
    return title + text_table(rows, header, align="l" + "r" * (len(header) - 1))


# --------------------------------------------------------------------------- figures


def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save_png(fig: Figure, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def _taus(ratios: Mapping[str, np.ndarray]) -> np.ndarray:
    fin = np.concatenate([r[np.isfinite(r)] for r in ratios.values()] + [np.ones(1)])
    lo = max(float(fin[fin > 0].min()) if np.any(fin > 0) else 1.0, 1e-6)
    hi = float(fin.max())
    lo, hi = min(lo, 1.0) / 1.02, max(hi, 1.0) * 1.05
    return np.unique(np.concatenate([np.geomspace(lo, hi, 400), [1.0]]))


def _plot_profile(
    path: Path,
    taus: np.ndarray,
    prof: Mapping[str, np.ndarray],
    success: Mapping[str, float | None],
    cost: str,
    ref: str,
) -> Path:
    fig = _new_figure((6.4, 4.4))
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
    return _save_png(fig, path)


def _plot_scatter(path: Path, compares: Sequence[Comparison], cost: str, ref: str) -> Path:
    fig = _new_figure((5.6, 5.2))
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
    return _save_png(fig, path)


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


def _resolve_examples(
    examples: ExamplesArg, runs: Sequence[RunResult], reference: RunResult
) -> list[Example]:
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


def _plot_examples(path: Path, examples: Sequence[Example]) -> Path:
    sphere = _sphere_plotter()
    with_sphere = sphere is not None and any(e.scenario is not None for e in examples)
    ncol = 2 if with_sphere else 1
    n = max(len(examples), 1)
    fig = _new_figure((5.2 * ncol, 4.8 * n))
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
    return _save_png(fig, path)


# --------------------------------------------------------------------------- markdown


def _machine_line(m: Mapping[str, Any]) -> str:
    return (
        f"{m.get('cpu', '?')} ({m.get('cpu_count', '?')} CPUs), {m.get('system', '?')} "
        f"{m.get('machine', '')}, Python {m.get('python', '?')}, numpy {m.get('numpy', '?')}, "
        f"scipy {m.get('scipy', '?')}"
    )


def _reads(c: Comparison) -> str:
    s = c.success_rate.value
    med = c.ratio.median
    iq = c.ratio.iqm
    parts = [
        f"**{_md_escape(c.solver)}** solves {_pct(s)} of the {c.n_scored} instances "
        f"{_md_escape(c.reference_solver)} solves"
    ]
    if med.value is not None:
        parts.append(
            f"; where it succeeds its {c.cost} is a median {_num(med.value)} times "
            f"A*'s ({_conf(c)} [{_num(med.ci[0])}, {_num(med.ci[1])}]), "
            f"IQM {_with_ci(iq, _num)}"
        )
    parts.append(f"; it is cheaper than A* on {_pct(c.beats.value)} of the instances")
    sp = c.wall_time_s.speedup_median
    if sp is not None:
        if sp >= 1.0:
            parts.append(f" and plans a median {_speedup(sp)} faster than A*")
        else:
            parts.append(f" and plans a median {_speedup(1.0 / sp)} slower than A*")
    viol = c.violations_policy.count
    if viol:
        parts.append(
            f"; {viol} of its trajectories reach the goal through a continuous curve that "
            f"violates a constraint (worst margin "
            f"{c.violations_policy.worst_margin_deg:.3g} deg): failures"
        )
    return "".join(parts) + "."


def _markdown(
    compares: Sequence[Comparison],
    runs: Sequence[RunResult],
    reference: RunResult,
    cost: str,
    files: Mapping[str, Path],
    n_strata: int | None,
    timing_references: Sequence[RunResult] = (),
    gaps: Sequence[Comparison | None] | None = None,
    reference_gap: Comparison | None = None,
    best_known: RunResult | None = None,
) -> str:
    c0 = compares[0]
    b = c0.bootstrap
    conf = _conf(c0)
    header, rows = _table_rows(compares, gaps)
    rows.append(
        _reference_row(
            reference,
            cost,
            _timing_for(runs[0], timing_references),
            gaps is not None,
            reference_gap,
        )
    )
    n_inst = c0.n_instances
    lines = [
        f"# attgym benchmark: {reference.suite}-v{reference.suite_version}, cost {cost}",
        "",
        f"Reference: **{_md_escape(reference.solver)}** on {n_inst} instances "
        f"({c0.n_reference_failed} unsolved by the reference and left out of the ratios). "
        f"Ratios are C(solver) / C(reference) per instance over the instances the solver "
        f"solved; intervals are {conf}s from a stratified percentile bootstrap.",
        "",
        _markdown_table(header, rows),
        "",
        "## How to read this",
        "",
        f"*Success* is feasible success: the share of the instances the reference solved "
        "that the solver also solved with a trajectory whose whole continuous curve keeps "
        "every constraint (certified, docs/design.md §5.7); instances where the "
        "reference found no feasible trajectory are left out for every solver and counted "
        f"above (its interval is a bootstrap {conf}). The *ratio* columns compare the "
        f"{cost} of the solver's trajectory with the reference's on the same instance, over "
        "the instances the solver solved, so read them together with the success rate: a "
        "solver that gives up on hard instances can show good ratios. A ratio of 1 ties "
        "A*, above 1 is worse, below 1 is cheaper than A*; the last is possible because "
        "effort A* ranks nodes by the cost of a trajectory fitted through the partial path "
        "and the goal, which is not an admissible heuristic, so A* is not provably optimal "
        "(docs/design.md §6). *Mean* is pulled by outliers, *median* ignores them, *IQM* (the "
        "mean of the middle 50%) is robust like the median and less noisy (Agarwal et al., "
        "NeurIPS 2021). *Beats A** counts ratios below 1 - 1e-9 "
        "among all scored instances (failures never beat). *Planning time* is the wall time "
        "per instance of policy inference and of the A* search; *speed-up* is the median "
        "over instances of t(A*) / t(solver), both timed in this run (see Timing below; "
        "n/a where a run was not timed beside A*). *Violations* counts instances where the "
        "solver reached the goal but the continuous trajectory (the fitted spline, checked "
        "with a certified bound to 1e-3 deg) leaves a keep-in cone or enters a keep-out "
        "cone, even where all waypoints comply; they count as failures, and the worst "
        "margin is their depth.",
        "",
    ]
    if best_known is not None:
        lines += [
            f"*Gap to best known* is C(solver) / C(best known) - 1 per instance (median / "
            f"mean over the instances both solved), against `{_md_escape(best_known.solver)}`:"
            " the cheapest feasible trajectory found by an expensive search over the same "
            "graph (effort A* and a beam of width 64, each path then improved by local "
            "moves of its waypoints; stored with the suite), as combinatorial-optimisation "
            "benchmarks report the gap to the best known tour. It is an upper bound on the "
            "optimum, not the optimum; a negative gap means the solver found a cheaper "
            "path than every stored search.",
            "",
        ]
    lines += ["- " + _reads(c) for c in compares]
    lines.append("")
    m = re.search(r"\bC[012]\b", reference.solver)
    if m and m.group(0) != cost:
        lines += [
            f"> Note: the reference `{reference.solver}` optimises {m.group(0)}, but the "
            f"ratios compare {cost}.",
            "",
        ]
    lines += ["## Timing", ""]
    for t in timing_references:
        if t.timing is None:
            continue
        timed = [r.solver for r in runs if r.timed_with(t)]
        lines += [
            f"Session `{t.timing['session'][:12]}` timed "
            f"{', '.join(f'`{_md_escape(x)}`' for x in timed) or 'no run'} beside "
            f"`{_md_escape(t.solver)}` on {_md_escape(_machine_line(t.machine))}. "
            f"Protocol: {t.timing.get('protocol', '?')}.",
            "",
        ]
    untimed = [r.solver for r in runs if _timing_for(r, timing_references) is None]
    if untimed:
        lines += [
            f"Not timed beside A*, so no speed-up: "
            f"{', '.join(f'`{_md_escape(x)}`' for x in untimed)} (a speed-up divides two "
            "timings from one run on one machine, never a fresh time by a stored one; "
            "`attgym benchmark` and `attgym evaluate` time side by side).",
            "",
        ]
    lines += [
        "The stored reference supplies the costs and paths; its stored times are not used.",
        "",
    ]
    if any(c.strata for c in compares):
        lines += [
            "## By stratum",
            "",
            "| solver | stratum | n | success | median ratio | IQM ratio |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for c in compares:
            for lab, st in c.strata.items():
                lines.append(
                    f"| {_md_escape(c.solver)} | {_md_escape(lab)} | {st.n} | "
                    f"{_pct(st.success_rate)} | {_num(st.median_ratio)} | "
                    f"{_num(st.iqm_ratio)} |"
                )
        lines.append("")
    lines += ["## Figures", ""]
    captions = {
        "performance_profile": "Performance profile: share of instances with ratio <= tau",
        "cost_scatter": f"{cost} per instance, solver against reference",
        "examples": "Example instances: each solver's path next to the reference's",
    }
    for key, cap in captions.items():
        if key in files:
            lines.append(f"![{cap}]({files[key].name})")
            lines.append("")
    strata_txt = "one stratum" if not n_strata or n_strata <= 1 else f"{n_strata} strata"
    lines += [
        "## Provenance",
        "",
        f"Bootstrap: {b['n_boot']} resamples, seed {b['seed']}, alpha {b['alpha']}, "
        f"{strata_txt} (resampling within strata keeps their sizes fixed).",
        "",
        "| run | suite | env | attgym | seed | created | machine |",
        "|---|---|---|---|---:|---|---|",
    ]
    for run in (reference, *runs, *([] if best_known is None else [best_known])):
        tag = " (reference)" if run is reference else (" (best known)" if run is best_known else "")
        lines.append(
            f"| {_md_escape(run.solver)}{tag} | {run.suite}-v{run.suite_version} | {run.env_id} | "
            f"{run.package_version} | {run.seed if run.seed is not None else '-'} | "
            f"{run.created} | {_md_escape(_machine_line(run.machine))} |"
        )
    lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- entry point


def write_report(
    out_dir: str | os.PathLike[str],
    runs: Sequence[RunResult],
    reference: RunResult,
    cost: str | Objective = DEFAULT_COST,
    strata: Strata | None = None,
    examples: ExamplesArg | None = None,
    *,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int = 0,
    timing_references: Sequence[RunResult] = (),
    best_known: RunResult | None = None,
) -> dict[str, Path]:
    """Score runs against the reference and write the report files.

    Parameters
    ----------
    out_dir : path-like
        Folder for the files (created if missing). Every file is written atomically.
    runs : sequence of RunResult
        The solvers to score, with distinct ``solver`` names, on the reference's instances.
    reference : RunResult
        The A* reference run.
    cost : {"C0", "C1", "C2"} or Objective
        The cost compared (an objective's cost; default
        :data:`~attgym.constants.DEFAULT_COST`, ``"C1"``).
    strata : mapping or callable, optional
        Bootstrap strata (see :func:`attgym.benchmark.comparison.compare`), e.g.
        :func:`attgym.benchmark.comparison.wheel_cone_strata`.
    examples : sequence of Example, mapping or callable, optional
        Instances to draw in ``examples.png``: :class:`Example` objects; a mapping
        ``{(suite, index): scenario or None}`` (paths from the runs' stored waypoints,
        :func:`examples_from_runs`); or a callable ``f(runs, reference)`` returning
        :class:`Example` objects. No file without it.
    n_boot, alpha, seed
        Bootstrap settings.
    timing_references : sequence of RunResult
        Runs of the reference solver timed side by side with the scored runs
        (:func:`attgym.benchmark.runner.run_side_by_side`): a run's speed-up divides the
        times of the one that shares its timing session; a run with none shows n/a
        (a stored reference's times are never divided by fresh ones).
    best_known : RunResult, optional
        The stored best-known costs of the instances
        (:data:`attgym.benchmark.references.BEST_KNOWN_SOLVERS`): the table then gives every
        solver's, the reference's included, gap to them, and ``report.json`` each run's
        ``best_known_compare`` (a comparison against them, without the per-instance
        list) and ``reference_best_known_compare``.

    Returns
    -------
    dict of str to Path
        ``"markdown"`` (report.md), ``"json"`` (report.json), ``"performance_profile"``,
        ``"cost_scatter"`` and, with examples, ``"examples"``.

    Raises
    ------
    ValueError
        Without runs, with duplicate solver names, an unknown cost, or runs on other
        instances than the reference (see :func:`attgym.benchmark.metrics.paired_costs`).
    """
    runs = list(runs)
    if not runs:
        raise ValueError("write_report needs at least one run to score")
    cost = trajectory_cost(cost, "a report")
    names = [r.solver for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"solver names must be distinct, repeated: {dup}")
    if reference.solver in names:
        raise ValueError(f"a run has the reference's solver name {reference.solver!r}")

    compares = [
        compare(
            r,
            reference,
            cost,
            strata,
            n_boot=n_boot,
            alpha=alpha,
            seed=seed,
            timing_reference=_timing_for(r, timing_references),
        )
        for r in runs
    ]
    gaps: list[Comparison | None] | None = None
    reference_gap: Comparison | None = None
    if best_known is not None:
        gaps = [compare(r, best_known, cost, n_boot=n_boot, alpha=alpha, seed=seed) for r in runs]
        reference_gap = compare(reference, best_known, cost, n_boot=n_boot, alpha=alpha, seed=seed)
    ratios = {
        c.solver: np.array(
            [np.inf if i.ratio is None else i.ratio for i in c.instances], dtype=float
        )
        for c in compares
    }
    if any(r.size == 0 for r in ratios.values()):
        raise ValueError("the reference solved none of the instances: there is nothing to score")
    example_list = None if examples is None else _resolve_examples(examples, runs, reference)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    taus = _taus(ratios)
    prof = performance_profile(ratios, taus)
    files: dict[str, Path] = {}
    success = {c.solver: c.success_rate.value for c in compares}
    files["performance_profile"] = _plot_profile(
        out / "performance_profile.png", taus, prof, success, cost, reference.solver
    )
    files["cost_scatter"] = _plot_scatter(
        out / "cost_scatter.png", compares, cost, reference.solver
    )
    if example_list is not None:
        files["examples"] = _plot_examples(out / "examples.png", example_list)
    n_strata = compares[0].bootstrap["n_strata"]

    def prov(run: RunResult) -> dict[str, Any]:
        d = run.to_dict()
        d.pop("results")
        return d

    def brief(c: Comparison | None) -> dict[str, Any] | None:
        if c is None:
            return None
        d = c.to_dict()
        d["instances"] = []
        return d

    doc = {
        "schema": REPORT_SCHEMA_VERSION,
        "cost": cost,
        "suite": reference.suite,
        "suite_version": reference.suite_version,
        "reference": prov(reference),
        "timing_references": [prov(t) for t in timing_references],
        "runs": [
            {
                **prov(run),
                "compare": c.to_dict(),
                **({} if gaps is None else {"best_known_compare": brief(gaps[k])}),
            }
            for k, (run, c) in enumerate(zip(runs, compares, strict=True))
        ],
        "performance_profile": {
            "taus": [float(t) for t in taus],
            "rho": {k: [float(x) for x in v] for k, v in prof.items()},
        },
        "files": {k: p.name for k, p in files.items()},
    }
    if best_known is not None:
        doc["best_known"] = prov(best_known)
        doc["reference_best_known_compare"] = brief(reference_gap)
    files["json"] = atomic_write_text(
        out / "report.json", json.dumps(_jsonable(doc), indent=1, allow_nan=False) + "\n"
    )
    files["markdown"] = atomic_write_text(
        out / "report.md",
        _markdown(
            compares,
            runs,
            reference,
            cost,
            files,
            n_strata,
            timing_references,
            gaps,
            reference_gap,
            best_known,
        ),
    )
    return files


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
