"""The text of a benchmark report: the summary table and ``report.md``.

* :func:`format_table` - the summary table as aligned plain text, for the console;
* :func:`report_markdown` - ``report.md``: the same table in Markdown with the
  reference's row, how to read it, the timing sessions, the per-stratum table, the
  figures and the provenance (seeds, versions, machines).

Both read :class:`~attgym.benchmark.comparison.Comparison` records
(:func:`attgym.benchmark.comparison.compare`); :func:`timing_for` picks the run timed
beside a scored run.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from attgym.benchmark.comparison import Comparison, Estimate, ViolationStats
from attgym.benchmark.metrics import feasible_success
from attgym.benchmark.results import RunResult
from attgym.tables import text_table

__all__ = ["format_table", "report_markdown", "timing_for"]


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


def timing_for(run: RunResult, timing_references: Sequence[RunResult]) -> RunResult | None:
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


def report_markdown(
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
    """The text of ``report.md`` (the figures in ``files`` are linked by name)."""
    c0 = compares[0]
    b = c0.bootstrap
    conf = _conf(c0)
    header, rows = _table_rows(compares, gaps)
    rows.append(
        _reference_row(
            reference,
            cost,
            timing_for(runs[0], timing_references),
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
    untimed = [r.solver for r in runs if timing_for(r, timing_references) is None]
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
