"""Time attgym's planner against Basilisk's ``constrainedAttitudeManeuver``.

Run ``python bench/bench_vs_basilisk.py [--repeats 7] [--json out.json] [--profile]`` from
the repository root with attgym and Basilisk (``pip install bsk``) importable.

What is timed, on the same problems (all run to the goal by both planners):

* Basilisk: the module's ``Reset()`` (grid build, A*, spline fit, C0 by the trapezoid rule
  over 100 samples), a fresh module each run (:func:`attgym.interop.basilisk.run_basilisk`).
* attgym: ``attgym.plan(scenario, method, cost="C0")`` around the call, with the grid
  cache cleared before every run so that the grid build is included, exactly as Basilisk's
  ``Reset`` includes its own. ``plan`` then also evaluates all three costs, the wheel
  dynamics and the constraint margin of the continuous curve (2001 samples), which
  Basilisk does not.

Both figures are medians of ``--repeats`` runs, after one warm-up run per case (numba's
cached kernels load on the first call). The ratio is attgym / Basilisk (target <= 1).

Expansions: Basilisk does not expose its count. Where a C compiler is available, a small
``LD_PRELOAD`` shim is built that interposes the module's ``NodeList::sort`` (called once
per A* iteration), ``effortEvaluation`` (once per candidate, plus the final cost),
``GenerateGrid`` and ``AStar`` / ``effortBasedAStar``, in a child process; it gives
Basilisk's expansions, evaluations and phase times. The calls are resolved through the
module's PLT, so interposition works for the Python-loaded extension. Without a compiler
the columns read ``-``.

``--profile`` adds attgym's phases (grid build, connected components, ``with_endpoints``,
reachability, search, final evaluation split into spline fit, constraint check and the
rest) and a cProfile listing of one effort plan.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import importlib.metadata
import importlib.util
import io
import json
import os
import platform
import pstats
import shutil
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for _p in (str(ROOT), str(ROOT / "bench")):
    if _p not in sys.path:
        sys.path.insert(0, _p)

from _timing import median, median_time, timed  # noqa: E402
from bench_basilisk import paper_like_problem  # noqa: E402

from attgym import MRPGrid, evaluate_path  # noqa: E402
from attgym.core import bspline  # noqa: E402
from attgym.core.mrp import mrp_distance  # noqa: E402
from attgym.interop.basilisk import (  # noqa: E402
    BasiliskProblem,
    run_basilisk,
    scenario_from_problem,
    unit_test_problem,
)
from attgym.model.costs import CostModel  # noqa: E402
from attgym.model.objective import Objective  # noqa: E402
from attgym.model.problem import ProblemGraph  # noqa: E402
from attgym.model.trajectory import Trajectory  # noqa: E402
from attgym.planning import (  # noqa: E402
    astar,
    clear_grid_cache,
    plan,
)
from tests.test_basilisk_crosscheck import SEEDED, seeded_problem  # noqa: E402

METHODS = ("metric", "effort")

#: Seeded instances of the cross-check tests used here (random keep-out, keep-in, rates).
BENCH_SEEDS = ("seed2-N6-rates", "seed4-N7", "seed5-N7-keepin-rates", "seed6-N8-rates")


def bench_cases() -> dict[str, BasiliskProblem]:
    """Name -> problem (metric A*; :func:`bench_case` switches to effort A*)."""
    cases: dict[str, BasiliskProblem] = {
        "unit_test N=5": unit_test_problem(5),
        "unit_test N=6": unit_test_problem(6),
        "paper_like N=7 rest": paper_like_problem(),
        "paper_like N=7 spin": paper_like_problem(spinning=True),
    }
    for name in BENCH_SEEDS:
        cases[name] = seeded_problem(*SEEDED[name])
    return cases


def path_length(waypoints: np.ndarray) -> float:
    """``sum d`` over consecutive waypoints (shadow-aware distance, docs/design.md §3)."""
    w = np.asarray(waypoints, dtype=np.float64)
    return float(np.sum(mrp_distance(w[:-1], w[1:])))


# --------------------------------------------------------------------------- LD_PRELOAD shim

_SHIM_SOURCE = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static void *cam(void) {
    static void *h = NULL;
    if (h == NULL) {
        h = dlopen(getenv("ATTGYM_CAM_SO"), RTLD_NOW | RTLD_NOLOAD);
        if (h == NULL) { fprintf(stderr, "attgym shim: %s\n", dlerror()); abort(); }
    }
    return h;
}
static void *orig(const char *name) {
    void *f = dlsym(cam(), name);
    if (f == NULL) { fprintf(stderr, "attgym shim: %s\n", dlerror()); abort(); }
    return f;
}
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static long long n_sort = 0, n_eval = 0;
static double t_grid = 0.0, t_search = 0.0;
void attgym_shim_reset(void) { n_sort = 0; n_eval = 0; t_grid = 0.0; t_search = 0.0; }
long long attgym_shim_sorts(void) { return n_sort; }
long long attgym_shim_evals(void) { return n_eval; }
double attgym_shim_t_grid(void) { return t_grid; }
double attgym_shim_t_search(void) { return t_search; }

typedef void (*vfn)(void *);
typedef double (*dfn)(void *);
typedef void (*gfn)(void *, void *, void *);

void _ZN8NodeList4sortEv(void *self) {
    static vfn f = NULL;
    if (f == NULL) f = (vfn)orig("_ZN8NodeList4sortEv");
    n_sort++;
    f(self);
}
double _ZN27ConstrainedAttitudeManeuver16effortEvaluationEv(void *self) {
    static dfn f = NULL;
    if (f == NULL) f = (dfn)orig("_ZN27ConstrainedAttitudeManeuver16effortEvaluationEv");
    n_eval++;
    return f(self);
}
/* Node has a user-declared destructor: passed by value means by invisible reference. */
void _ZN27ConstrainedAttitudeManeuver12GenerateGridE4NodeS0_(void *self, void *s, void *g) {
    static gfn f = NULL;
    if (f == NULL) f = (gfn)orig("_ZN27ConstrainedAttitudeManeuver12GenerateGridE4NodeS0_");
    double t0 = now();
    f(self, s, g);
    t_grid += now() - t0;
}
void _ZN27ConstrainedAttitudeManeuver5AStarEv(void *self) {
    static vfn f = NULL;
    if (f == NULL) f = (vfn)orig("_ZN27ConstrainedAttitudeManeuver5AStarEv");
    double t0 = now();
    f(self);
    t_search += now() - t0;
}
void _ZN27ConstrainedAttitudeManeuver16effortBasedAStarEv(void *self) {
    static vfn f = NULL;
    if (f == NULL) f = (vfn)orig("_ZN27ConstrainedAttitudeManeuver16effortBasedAStarEv");
    double t0 = now();
    f(self);
    t_search += now() - t0;
}
"""


def _cam_so() -> str | None:
    spec = importlib.util.find_spec("Basilisk.fswAlgorithms._constrainedAttitudeManeuver")
    return None if spec is None else spec.origin


def build_shim(workdir: str) -> str | None:
    """Compile the counting shim; return its path, or None without a C compiler."""
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None or _cam_so() is None:
        return None
    src = Path(workdir) / "attgym_bsk_shim.c"
    out = Path(workdir) / "attgym_bsk_shim.so"
    src.write_text(_SHIM_SOURCE)
    proc = subprocess.run(
        [cc, "-O2", "-shared", "-fPIC", "-o", str(out), str(src), "-ldl"],
        capture_output=True,
        text=True,
        check=False,
    )
    return str(out) if proc.returncode == 0 else None


def _count_worker(repeats: int) -> None:
    """Child process (under LD_PRELOAD): Basilisk's counts and phase times as JSON."""
    import ctypes

    shim = ctypes.CDLL(os.environ["ATTGYM_SHIM"])
    shim.attgym_shim_sorts.restype = ctypes.c_longlong
    shim.attgym_shim_evals.restype = ctypes.c_longlong
    shim.attgym_shim_t_grid.restype = ctypes.c_double
    shim.attgym_shim_t_search.restype = ctypes.c_double
    out: dict[str, dict[str, Any]] = {}
    for name, prob in bench_cases().items():
        for method in METHODS:
            p = dataclasses.replace(prob, effort=method == "effort")
            runs = []
            for _ in range(repeats):
                shim.attgym_shim_reset()
                res = run_basilisk(p)
                runs.append(
                    (
                        int(shim.attgym_shim_sorts()),
                        int(shim.attgym_shim_evals()),
                        float(shim.attgym_shim_t_grid()),
                        float(shim.attgym_shim_t_search()),
                        res.wall_time_s,
                    )
                )
            sorts, evals = runs[0][0], runs[0][1]
            out[f"{name}|{method}"] = {
                "expansions": sorts,
                "evaluations": evals - 1,  # the last one is Reset's final cost
                "grid_s": median(r[2] for r in runs),
                "search_s": median(r[3] for r in runs),
                "rest_s": median(r[4] - r[2] - r[3] for r in runs),
                "reset_s": median(r[4] for r in runs),
            }
    json.dump(out, sys.stdout)


def basilisk_counts(repeats: int) -> dict[str, dict[str, Any]] | None:
    """Run :func:`_count_worker` in a child under the shim; None if it cannot be built."""
    with tempfile.TemporaryDirectory() as tmp:
        shim = build_shim(tmp)
        cam = _cam_so()
        if shim is None or cam is None:
            return None
        env = dict(os.environ, LD_PRELOAD=shim, ATTGYM_SHIM=shim, ATTGYM_CAM_SO=cam)
        proc = subprocess.run(
            [sys.executable, __file__, "--count-worker", "--repeats", str(repeats)],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        if proc.returncode != 0:
            print(f"(Basilisk counting shim failed: {proc.stderr.strip()[-300:]})")
            return None
        counts: dict[str, dict[str, Any]] = json.loads(proc.stdout)
        return counts


# --------------------------------------------------------------------------- timing


@dataclass
class Row:
    """One case and method: both planners' figures."""

    case: str
    N: int
    method: str
    attgym_ms: float
    basilisk_ms: float
    ratio: float
    ratio_min: float
    attgym_expansions: int
    basilisk_expansions: int | None
    attgym_evaluations: int
    basilisk_evaluations: int | None
    attgym_waypoints: int
    basilisk_waypoints: int
    attgym_length: float
    basilisk_length: float
    attgym_C0: float
    basilisk_C0: float
    basilisk_own_C0: float
    basilisk_reached_goal: bool
    same_path: bool
    attgym_phases_ms: dict[str, float] = field(default_factory=dict)
    basilisk_phases_ms: dict[str, float] = field(default_factory=dict)


def time_case(
    name: str,
    prob: BasiliskProblem,
    method: str,
    repeats: int,
    counts: dict[str, dict[str, Any]] | None,
) -> Row:
    """Time both planners on one problem and method; compare their paths by one evaluator."""
    p = dataclasses.replace(prob, effort=method == "effort")
    sc = scenario_from_problem(p)
    run_basilisk(p)  # warm-up
    plan(sc, method=method, cost="C0")  # warm-up (numba cache load, imports)
    bsk, wall, phases = [], [], []
    for _ in range(repeats):  # interleaved, so that drifts in machine load hit both
        bsk.append(run_basilisk(p))
        clear_grid_cache()
        t, ours = timed(lambda: plan(sc, method=method, cost="C0"))
        wall.append(t)
        phases.append(ours.timings)
    res = bsk[0]
    t_ours, t_bsk = 1e3 * median(wall), 1e3 * median(r.wall_time_s for r in bsk)
    c = None if counts is None else counts.get(f"{name}|{method}")
    # the same attitudes (a boundary node and its antipodal twin are one attitude)
    same = ours.waypoints.shape == res.path.shape and bool(
        np.all(mrp_distance(ours.waypoints, res.path) <= 1e-12)
    )
    bsk_phases: dict[str, float] = {}
    if c is not None:
        bsk_phases = {
            "grid": 1e3 * c["grid_s"],
            "search": 1e3 * c["search_s"],
            "spline+cost": 1e3 * c["rest_s"],
        }
    return Row(
        case=name,
        N=p.N,
        method=method,
        attgym_ms=t_ours,
        basilisk_ms=t_bsk,
        ratio=t_ours / t_bsk,
        ratio_min=min(wall) / min(r.wall_time_s for r in bsk),
        attgym_expansions=ours.expansions,
        basilisk_expansions=None if c is None else int(c["expansions"]),
        attgym_evaluations=ours.evaluations - 1,
        basilisk_evaluations=None if c is None else int(c["evaluations"]),
        attgym_waypoints=int(ours.waypoints.shape[0]),
        basilisk_waypoints=int(res.path.shape[0]),
        attgym_length=path_length(ours.waypoints),
        basilisk_length=path_length(res.path),
        attgym_C0=float(ours.costs["C0"]),
        basilisk_C0=float(evaluate_path(sc, res.path).costs["C0"]),
        basilisk_own_C0=float(res.path_cost),
        basilisk_reached_goal=res.reached_goal,
        same_path=same,
        attgym_phases_ms={
            "grid": 1e3 * median(t["grid_s"] for t in phases),
            "search": 1e3 * median(t["search_s"] for t in phases),
            "evaluation": 1e3 * median(t["evaluation_s"] for t in phases),
        },
        basilisk_phases_ms=bsk_phases,
    )


# --------------------------------------------------------------------------- profile


def attgym_phases(prob: BasiliskProblem, method: str, repeats: int) -> dict[str, float]:
    """Time attgym's planning phases one by one (ms, medians), as :func:`attgym.plan` runs them.

    Uses attgym's internals (the steps of ``plan`` and of ``evaluate_path``); profiling only.
    The time per evaluation of an effort search is in us.
    """
    from attgym.model.costs import _series, quadrature_nodes

    p = dataclasses.replace(prob, effort=method == "effort")
    sc = scenario_from_problem(p)
    out: dict[str, float] = {}  # s
    out["MRPGrid build"], base = median_time(lambda: MRPGrid(sc.N, sc.constraints), repeats)
    out["component_labels"], labels = median_time(lambda: astar.component_labels(base), repeats)
    out["with_endpoints"], (grid, i0, i1) = median_time(
        lambda: base.with_endpoints(sc.sigma_start, sc.sigma_goal), repeats
    )
    out["check_reachable"], _ = median_time(
        lambda: astar.check_reachable(grid, i0, i1, labels), repeats
    )
    pg = ProblemGraph(grid, int(i0), int(i1), labels)
    if method == "metric":
        cap = 4 * len(grid)
        problem = astar.SearchProblem(pg, Objective("metric"))
        out["search"], res = median_time(lambda: astar.metric_astar(problem, cap, "angle"), repeats)
    else:

        def search() -> Any:
            c0 = Objective("C0")
            problem = astar.SearchProblem(pg, c0, CostModel.for_objective(sc, c0))
            return astar.effort_astar(problem, 2000)

        out["search"], res = median_time(search, repeats)
        out["  per evaluation (us)"] = out["search"] / max(res.evaluations, 1)
    wp = grid.sigma[res.node_path]
    out["evaluate_path (total)"], _ = median_time(lambda: evaluate_path(sc, wp), repeats)
    out["  Trajectory.fit"], traj = median_time(
        lambda: Trajectory.fit(
            wp, sc.omega_BN_B_start, sc.omega_BN_B_goal, sc.omega_avg, sc.time_law, sc.fit
        ),
        repeats,
    )
    out["  worst_margin (2001 samples)"], _ = median_time(
        lambda: traj.worst_margin(sc.constraints, 2001), repeats
    )
    tt = traj.uniform_times(2001)
    out["    of which traj.states(2001)"], _ = median_time(lambda: traj.states(tt), repeats)
    spl = bspline.spline_of(traj.knots, traj.ctrl, traj.degree)
    out["    (spline value alone, 2001)"], _ = median_time(lambda: spl(tt / traj.T), repeats)
    om0 = np.array(sc.Omega_start)
    out["  series + wheels, 100 uniform"], _ = median_time(
        lambda: _series(sc, traj, traj.uniform_times(sc.samples), "exact", om0), repeats
    )
    tq, _w = quadrature_nodes(traj.knots, sc.samples, traj.T)
    out["  series + wheels, GL nodes"], _ = median_time(
        lambda: _series(sc, traj, tq, "exact", om0), repeats
    )
    out["  C0 alone (CostModel, compiled)"], _ = median_time(
        lambda: CostModel(sc, alone="C0").costs(np.ascontiguousarray(wp)), repeats
    )
    return {k: (1e6 if k.endswith("(us)") else 1e3) * v for k, v in out.items()}


def cprofile_plan(prob: BasiliskProblem, method: str, top: int = 18) -> str:
    """Profile 20 attgym plans, grid build included (cProfile, cumulative time)."""
    p = dataclasses.replace(prob, effort=method == "effort")
    sc = scenario_from_problem(p)
    plan(sc, method=method)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(20):
        clear_grid_cache()
        plan(sc, method=method, cost="C0")
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(top)
    return buf.getvalue()


# --------------------------------------------------------------------------- main


def _fmt_opt(v: int | None) -> str:
    return "-" if v is None else str(v)


def print_table(rows: list[Row]) -> None:
    """Print the comparison table (times in ms)."""
    head = (
        f"{'case':22s} {'method':6s} {'attgym':>8s} {'Basilisk':>8s} {'ratio':>6s} {'(min)':>6s} "
        f"{'exp a/B':>9s} {'evals a/B':>11s} {'wpts a/B':>8s} {'length a/B':>15s} "
        f"{'C0 attgym':>10s} {'C0 Basil.':>10s} {'same':>4s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        goal = "" if r.basilisk_reached_goal else " (Basilisk: goal NOT reached)"
        print(
            f"{r.case:22s} {r.method:6s} {r.attgym_ms:8.2f} {r.basilisk_ms:8.2f} "
            f"{r.ratio:6.2f} {r.ratio_min:6.2f} "
            f"{r.attgym_expansions:>4d}/{_fmt_opt(r.basilisk_expansions):<4s} "
            f"{r.attgym_evaluations:>5d}/{_fmt_opt(r.basilisk_evaluations):<5s} "
            f"{r.attgym_waypoints:>3d}/{r.basilisk_waypoints:<4d} "
            f"{r.attgym_length:7.4f}/{r.basilisk_length:<7.4f} "
            f"{r.attgym_C0:10.5g} {r.basilisk_C0:10.5g} {'yes' if r.same_path else 'no':>4s}{goal}"
        )
    print()
    print(
        "phases (ms, medians)      attgym: grid / search / final evaluation   "
        "Basilisk: grid / search / spline+cost"
    )
    for r in rows:
        a, b = r.attgym_phases_ms, r.basilisk_phases_ms
        bs = f"{b['grid']:7.2f} / {b['search']:7.2f} / {b['spline+cost']:6.2f}" if b else "-"
        print(
            f"{r.case:22s} {r.method:6s} {a['grid']:7.2f} / {a['search']:7.2f} / "
            f"{a['evaluation']:6.2f}          {bs}"
        )
    for method in METHODS:
        ratios = [r.ratio for r in rows if r.method == method]
        gm = float(np.exp(np.mean(np.log(ratios))))
        sel = [r for r in rows if r.method == method]
        gm_min = float(np.exp(np.mean(np.log([r.ratio_min for r in sel]))))
        # what the ratio would be without plan()'s final evaluate_path (a lazy evaluation)
        lean = [(r.attgym_ms - r.attgym_phases_ms["evaluation"]) / r.basilisk_ms for r in sel]
        gm_lean = float(np.exp(np.mean(np.log(lean))))
        print(
            f"{method} A*: ratio attgym/Basilisk of medians: geometric mean {gm:.2f}, "
            f"range {min(ratios):.2f}-{max(ratios):.2f}; of minima: geometric mean {gm_min:.2f}; "
            f"without the final evaluation: {gm_lean:.2f} ({min(lean):.2f}-{max(lean):.2f})"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per median (>= 5)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    parser.add_argument("--profile", action="store_true", help="attgym phases and cProfile")
    parser.add_argument("--no-count", action="store_true", help="skip the LD_PRELOAD shim")
    parser.add_argument("--count-worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.count_worker:
        _count_worker(args.repeats)
        return 0
    if args.repeats < 5:
        parser.error("--repeats must be >= 5")
    warnings.filterwarnings("ignore", message="the planned trajectory violates a constraint")
    counts = None if args.no_count else basilisk_counts(args.repeats)
    cases = bench_cases()
    rows = [
        time_case(name, prob, method, args.repeats, counts)
        for name, prob in cases.items()
        for method in METHODS
    ]
    print(
        f"attgym {importlib.metadata.version('attgym')}, Basilisk (bsk) "
        f"{importlib.metadata.version('bsk')}, Python {platform.python_version()}, "
        f"{platform.machine()} ({os.cpu_count()} CPUs); medians of {args.repeats} runs, ms; "
        "C0 of both paths by attgym's evaluate_path (Gauss-Legendre)"
    )
    if counts is None:
        print("(Basilisk's expansions unavailable: no C compiler for the counting shim)")
    print()
    print_table(rows)
    if args.profile:
        for name in ("unit_test N=5", "paper_like N=7 rest", "seed6-N8-rates"):
            for method in METHODS:
                print(f"\nattgym phases, {name}, {method} A* (ms, medians):")
                for k, v in attgym_phases(cases[name], method, args.repeats).items():
                    print(f"  {k:34s} {v:8.3f}")
        print("\ncProfile of 20 x plan(paper_like N=7 rest, effort, C0), grid build included:")
        print(cprofile_plan(cases["paper_like N=7 rest"], "effort"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump([dataclasses.asdict(r) for r in rows], fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
