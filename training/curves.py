r"""Learning curves over seeds: each run's checkpoints scored on ``val``, with bootstrap bands.

Every training run writes the policy of each evaluation as
``<run>/eval/policies/policy_<steps>.npz``. This scores each of those on a suite (default
``val``, the training distribution's held-out instances: model selection never sees
``test``) against the stored feasible effort A* reference, as ``attgym evaluate`` does:
feasible success, and the median and IQM of the C1 ratio over the solved instances.
Per group of runs (one configuration, several seeds) and checkpoint it gives the mean
over the seeds with a 95% percentile-bootstrap band over the seeds (rliable's
recommendation: the runs are the unit of resampling), and writes

* ``curves.png``: feasible success, median ratio and IQM ratio against env steps, one
  line and band per group;
* ``curves.json``: every run's score at every checkpoint, the bands, and each run's
  checkpoint selected on the suite (highest feasible success, then lowest median ratio);
* ``curves.md``: the table of the groups at the last checkpoint and at the selected ones.

Scores are cached beside each checkpoint (``policy_<steps>.<suite>.json``, a
:class:`attgym.benchmark.RunResult`), so a rerun scores only new checkpoints.

Usage::

    python -m training.curves --group "slot=runs/slot_0,runs/slot_1" --group \
        "MaskablePPO, default obs=runs/mppo_0,runs/mppo_1" --out docs/results/learning
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from attgym.benchmark.comparison import compare
from attgym.benchmark.references import load_reference
from attgym.benchmark.results import RunResult, atomic_write_text
from attgym.benchmark.runner import run_policy
from attgym.policies import load_policy
from attgym.scenarios import get_suite

#: Checkpoint file names.
_CKPT = re.compile(r"policy_(\d+)\.npz$")

#: The plotted and tabulated statistics: key -> label.
STATS = {
    "success": "feasible success",
    "median_ratio": "median C1 ratio to effort A*",
    "iqm_ratio": "IQM C1 ratio to effort A*",
}


def _steps_label(x: float, _pos: object = None) -> str:
    """Env steps on an axis: 50k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    return f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"


def _safe(name: str) -> str:
    """``name`` as a file name: runs of other characters than ``[A-Za-z0-9._-]`` become ``-``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-") or "baseline"


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """``(steps, path)`` of a run's checkpoint policies, by steps."""
    out = []
    for p in (run_dir / "eval" / "policies").glob("policy_*.npz"):
        m = _CKPT.search(p.name)
        if m:
            out.append((int(m.group(1)), p))
    return sorted(out)


def score(
    policy_path: Path | str, suite: Any, reference: RunResult, cache: Path | None = None
) -> dict[str, float | None]:
    """Feasible success, median and IQM ratio of one policy on ``suite`` (cached).

    ``policy_path``: a checkpoint (cached beside it) or a policy spec of
    :func:`attgym.policies.load_policy` (cached at ``cache``, if given).
    """
    if isinstance(policy_path, Path):
        cache = policy_path.with_name(f"{policy_path.stem}.{suite.name}-v{suite.version}.json")
    run = None
    if cache is not None and cache.is_file():
        run = RunResult.load(cache)
        if len(run) != len(suite):
            run = None
    if run is None:
        run = run_policy(load_policy(str(policy_path)), suite, progress=False)
        if cache is not None:
            run.save(cache)
    c = compare(run, reference, "C1", n_boot=10)
    return {
        "success": c.success_rate.value,
        "median_ratio": c.ratio.median.value,
        "iqm_ratio": c.ratio.iqm.value,
    }


def _mean(values: np.ndarray) -> float | None:
    """Mean of the finite values (None if there is none: no seed solved anything)."""
    v = values[np.isfinite(values)]
    return float(v.mean()) if v.size else None


def band(
    values: np.ndarray, rng: np.random.Generator, n_boot: int = 2000
) -> tuple[float | None, float | None]:
    """95% percentile-bootstrap interval of the mean over seeds (``values``: (n_seeds,))."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return (None, None)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def _selected(per_step: dict[int, dict[str, float | None]]) -> int:
    """The step chosen on the suite: highest success, then lowest median ratio."""

    def key(step: int) -> tuple[float, float]:
        s = per_step[step]
        med = s["median_ratio"]
        return (-(s["success"] or 0.0), med if med is not None else np.inf)

    return min(per_step, key=lambda st: (*key(st), st))


def _aligned(scores: dict[str, dict[int, Any]]) -> dict[str, list[int]]:
    """The checkpoints of each run that the curve puts side by side, run -> steps.

    Runs that checkpoint at the same steps (``training.train`` runs) are compared at the
    steps they share. Runs whose checkpoints fall at other steps in each run (DAgger
    rounds, whose episodes are the student's: :mod:`training.dagger`) are compared
    checkpoint by checkpoint, in order, up to the shortest run; the curve then plots each
    at the mean of the runs' steps.
    """
    common = sorted(set.intersection(*(set(s) for s in scores.values())))
    n = min(len(s) for s in scores.values())
    if len(common) >= n:
        return {r: common for r in scores}
    return {r: sorted(s)[:n] for r, s in scores.items()}


def build(
    groups: dict[str, list[Path]],
    suite_name: str = "val",
    seed: int = 0,
    size: int | None = None,
    baselines: dict[str, str] | None = None,
    cache_dir: Path | None = None,
) -> dict[str, Any]:
    """Score every checkpoint of every run; the curves, bands and selections.

    ``size``: the suite's first ``size`` instances (default all). ``baselines``: name ->
    policy spec of fixed policies scored once (the lines the curves are read against),
    cached in ``cache_dir``.
    """
    suite = get_suite(suite_name, size)
    reference = load_reference(suite, "astar-effort-C1")
    rng = np.random.default_rng(seed)
    doc: dict[str, Any] = {"suite": f"{suite.name}-v{suite.version}", "groups": {}}
    doc["baselines"] = {
        name: score(
            spec,
            suite,
            reference,
            None
            if cache_dir is None
            else cache_dir / f"{_safe(name)}.{suite.name}-v{suite.version}.json",
        )
        for name, spec in (baselines or {}).items()
    }
    for name, runs in groups.items():
        scores: dict[str, dict[int, dict[str, float | None]]] = {}
        for run_dir in runs:
            ck = checkpoints(run_dir)
            if not ck:
                raise SystemExit(f"curves: {run_dir} has no eval/policies/policy_*.npz")
            scores[str(run_dir)] = {st: score(p, suite, reference) for st, p in ck}
            print(f"  {name}: {run_dir} ({len(ck)} checkpoints)", file=sys.stderr)
        at = _aligned(scores)
        steps = [round(float(np.mean(row))) for row in zip(*at.values(), strict=True)]
        curve: dict[str, Any] = {"steps": steps}
        for key in STATS:
            vals = np.array(
                [[np.nan if scores[r][st][key] is None else scores[r][st][key] for st in at[r]]
                 for r in scores],
                dtype=float,
            )  # fmt: skip
            curve[key] = {
                "mean": [_mean(vals[:, j]) for j in range(len(steps))],
                "band": [band(vals[:, j], rng) for j in range(len(steps))],
            }
        selected = {r: _selected(s) for r, s in scores.items()}
        sel = {
            key: [scores[r][selected[r]][key] for r in scores]
            for key in STATS
        }  # fmt: skip
        doc["groups"][name] = {
            "runs": {r: {str(st): v for st, v in s.items()} for r, s in scores.items()},
            "curve": curve,
            "selected": {r: int(st) for r, st in selected.items()},
            "selected_scores": sel,
            "n_seeds": len(runs),
        }
    return doc


def _fmt(mean: float | None, lo: float | None, hi: float | None, pct: bool) -> str:
    if mean is None or lo is None or hi is None:
        return "n/a"
    if pct:
        return f"{100 * mean:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
    return f"{mean:.3f} [{lo:.3f}, {hi:.3f}]"


def markdown(doc: dict[str, Any], seed: int = 0) -> str:
    """The results table: every group at its last checkpoint and at the selected ones."""
    rng = np.random.default_rng(seed)
    lines = [
        f"# Learning curves on {doc['suite']}",
        "",
        "Mean over seeds with a 95% percentile-bootstrap interval over the seeds; ratios are "
        "C1 / C1(feasible effort A*) over the solved instances. *Selected*: each run's "
        "checkpoint with the highest feasible success on this suite (then the lowest median "
        "ratio).",
        "",
        "| group | seeds | steps | feasible success (last) | median ratio (last) | IQM ratio "
        "(last) | feasible success (selected) | median ratio (selected) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, g in doc["groups"].items():
        c = g["curve"]
        last = []
        for key in STATS:
            lo, hi = c[key]["band"][-1]
            last.append(_fmt(c[key]["mean"][-1], lo, hi, key == "success"))
        sel = []
        for key in ("success", "median_ratio"):
            v = np.array([np.nan if x is None else x for x in g["selected_scores"][key]])
            lo, hi = band(v, rng)
            sel.append(_fmt(_mean(v), lo, hi, key == "success"))
        lines.append(
            f"| {name} | {g['n_seeds']} | {c['steps'][-1]:,} | " + " | ".join(last + sel) + " |"
        )
    for name, b in doc.get("baselines", {}).items():
        cells = [
            "n/a" if b[k] is None else (f"{100 * b[k]:.1f}%" if k == "success" else f"{b[k]:.3f}")
            for k in STATS
        ]
        lines.append(f"| {name} (fixed) | - | - | " + " | ".join(cells) + " | | |")
    lines += ["", "![learning curves](curves.png)", ""]
    return "\n".join(lines)


def plot(doc: dict[str, Any], path: Path) -> Path:
    """``curves.png``: one panel per statistic, a line and a band per group."""
    from matplotlib.ticker import FuncFormatter

    from attgym.benchmark.report_figures import new_figure, save_png

    fig = new_figure((13.0, 4.6))
    axes = fig.subplots(1, len(STATS))
    handles = []
    for ax, (key, label) in zip(axes, STATS.items(), strict=True):
        for name, g in doc["groups"].items():
            c = g["curve"]
            x = np.array(c["steps"], dtype=float)
            y = np.array([np.nan if m is None else m for m in c[key]["mean"]])
            lo, hi = np.array(
                [[np.nan if b is None else b for b in pair] for pair in c[key]["band"]]
            ).T
            (ln,) = ax.plot(x, y, marker="o", ms=3, label=f"{name} ({g['n_seeds']} seeds)")
            ax.fill_between(x, lo, hi, color=ln.get_color(), alpha=0.2, lw=0)
            if ax is axes[0]:
                handles.append(ln)
        lines: dict[float, list[str]] = {}  # fixed baselines with equal values share a line
        for name, b in doc.get("baselines", {}).items():
            if b[key] is not None:
                lines.setdefault(round(float(b[key]), 4), []).append(name)
        for v, names in lines.items():
            ax.axhline(v, lw=1.0, ls="--", color="0.4")
            ax.annotate(" = ".join(names), (0.02, v), xycoords=("axes fraction", "data"),
                        fontsize=7, color="0.3", va="bottom")  # fmt: skip
        if key != "success":
            ax.set_yscale("log")
            ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
        ax.set_title(label)
        ax.grid(alpha=0.3, which="both")
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.subplots_adjust(bottom=0.28, wspace=0.25)
    return save_png(fig, path)


def _parse_group(text: str) -> tuple[str, list[Path]]:
    name, sep, dirs = text.partition("=")
    if not sep or not name or not dirs:
        raise argparse.ArgumentTypeError(f"--group {text!r}: use NAME=DIR[,DIR...]")
    paths = [Path(d) for d in dirs.split(",") if d]
    missing = [str(p) for p in paths if not p.is_dir()]
    if missing:
        raise argparse.ArgumentTypeError(f"--group {name!r}: no run directory {missing}")
    return name, paths


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit code."""
    ap = argparse.ArgumentParser(
        prog="python -m training.curves", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--group",
        action="append",
        type=_parse_group,
        required=True,
        metavar="NAME=DIR[,DIR...]",
        help="a configuration and its runs (repeatable)",
    )
    ap.add_argument("--suite", default="val", help="suite scored (default val)")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--size", type=int, default=None, help="first N instances (default all)")
    ap.add_argument(
        "--baseline",
        action="append",
        default=[],
        metavar="NAME=SPEC",
        help="a fixed policy drawn as a line, e.g. rollout-feasible=rollout-feasible",
    )
    ap.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    args = ap.parse_args(argv)
    bases = dict(b.partition("=")[::2] for b in args.baseline)
    args.out.mkdir(parents=True, exist_ok=True)
    doc = build(dict(args.group), args.suite, args.seed, args.size, bases, args.out)
    atomic_write_text(args.out / "curves.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    md = markdown(doc, args.seed)
    atomic_write_text(args.out / "curves.md", md)
    plot(doc, args.out / "curves.png")
    print(md)
    return 0


if __name__ == "__main__":
    from training.run_setup import run_main

    raise SystemExit(
        run_main(
            "python -m training.curves",
            main,
            "the checkpoints scored so far are cached: run the same command again",
        )
    )
