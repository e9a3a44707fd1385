"""``attgym reproduce``: the paper's section 5 on attgym's paper cases.

For each case (:func:`attgym.scenarios.paper.paper_case`, (a)-(d); ``--quick``: (a) and
(c), one 3-wheel and one 4-wheel case) effort A* is run under C0, C1 and C2 (eta = 0),
plus C2 at eta = 0.5 and 0.9, with the paper's waypoint-only rule, and the feasible
optima beside them (:func:`section5`). Written into ``--out`` (default
``./attgym-reproduce``) by :func:`reproduce`:

* ``table1.md`` and ``table1.json`` - Table 1's layout: each optimum under C0, C1, C2,
  with the paper's numbers beside attgym's, search statistics, and the claims below;
* ``fig1_grid_paths.png`` - the grid with the three optima of case (a) (paper Fig. 1);
* ``fig2_mrp_obstacles.png`` - the two keep-out cones as obstacles in MRP space (Fig. 2);
* ``fig3_boresight_metric.png`` - the boresight along the metric A* rest-to-rest slew
  (Fig. 3), and ``fig4a_wheels_3.png``, ``fig4b_wheels_4.png`` - wheel speeds, torques and
  power along it with 3 and 4 wheels from rest (Fig. 4);
* ``fig5_boresight_<case>.png`` - the boresight along each optimum (Fig. 5).

The claims checked (:func:`paper_claims`; printed, exit code 1 if one fails):

1. (paper) C1 of the C1 optimum is never above C1 of the C0 optimum.
2. (paper) With 3 wheels the C2 optimum is the same path for eta in {0, 0.5, 0.9}.
3. (docs/design.md §5) The same holds with 4 wheels (every eta < 1 ranks paths identically).
4. (docs/design.md §5) C2(1) equals the change in kinetic energy ``K(T) - K(0)`` on every optimum
   (to 1e-9 of the positive work E+).
5. (paper, docs/design.md §5) With 3 wheels, a rest-to-rest slew from wheels at rest ends with the
   wheels at rest (to 1e-9 rad/s; the paper's RK4 reaches 1e-4).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from attgym.commands import _common as common
from attgym.constants import COST_NAMES
from attgym.io import package_versions
from attgym.planning import ConstraintViolationWarning, PlanningError, plan
from attgym.scenarios.paper import PAPER_TABLE1, paper_case

ORDER = 20

#: C2's extra regeneration efficiencies (claims 2 and 3).
ETAS_EXTRA = (0.5, 0.9)
CASES_FULL = ("a", "b", "c", "d")
CASES_QUICK = ("a", "c")

#: Tolerances of claims 4 and 5.
ENERGY_RTOL = 1e-9
WHEEL_ATOL = 1e-9


_DESCRIPTION = """\
Reproduce the paper's section 5 (Calaon & Schaub, IAC-22) on attgym's paper cases:
effort A* under C0, C1 and C2 (eta = 0) for cases (a)-(d); Table 1 as Markdown and JSON;
Figs. 1-5 as PNG; and a check of the paper's claims (printed; exit code 1 if one fails).

The paper gives neither the start/goal attitudes nor the bright objects' directions;
attgym's choices are documented in attgym.scenarios.paper. Compare patterns, not digits.

examples:
  attgym reproduce
  attgym reproduce --quick --out /tmp/repro --no-plots
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``reproduce`` subcommand."""
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Table 1, figures and claims",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="attgym-reproduce",
        help="output folder (default ./attgym-reproduce)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced setting for CI: cases (a) and (c) only, figures at low resolution",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym reproduce``; returns the exit code."""
    result = reproduce(
        common.output_folder(args.out),
        quick=args.quick,
        plots=not args.no_plots,
        progress=not args.quiet and sys.stderr.isatty(),
    )
    print(result["markdown"])
    print("written:")
    for f in result["files"]:
        print(f"  {f}")
    return 0 if all(c["holds"] for c in result["claims"]) else 1


def reproduce(
    out: Path, quick: bool = False, plots: bool = True, progress: bool = False
) -> dict[str, Any]:
    """Run the reproduction, write its files and return its results.

    Parameters
    ----------
    out : Path
        Output folder (created).
    quick : bool
        Cases (a) and (c) only, low-resolution figures.
    plots : bool
        Write the figures.
    progress : bool
        tqdm bar over the runs (stderr).

    Returns
    -------
    dict
        ``cases`` (per case: initial state, wheel count, ``optima`` {"C0-optimal", ...}
        and ``eta_runs`` {"0.5", "0.9"} with costs, keys, statistics), ``claims`` (list of
        ``{id, claim, source, holds, detail}``), ``paper_table1``, ``environment``,
        ``markdown`` (the Table 1 text) and ``files`` (paths written).
    """
    t_start = time.perf_counter()
    sec5 = section5(quick=quick, progress=progress)
    cases, plans, res_cases, claims = sec5.cases, sec5.plans, sec5.results, sec5.claims
    md = _markdown(cases, res_cases, claims, quick, PAPER_TABLE1)
    env = _environment()
    env["elapsed_s"] = time.perf_counter() - t_start
    doc = {
        "title": "Calaon & Schaub IAC-22, section 5, reproduced by attgym",
        "setting": {
            "quick": quick,
            "cases": list(cases),
            "method": "effort",
            "costs": list(COST_NAMES),
            "etas_extra": list(ETAS_EXTRA),
        },
        "cases": res_cases,
        "claims": claims,
        "paper_table1": PAPER_TABLE1,
        "environment": env,
    }
    files = [
        common.atomic_write_text(out / "table1.md", md),
        common.atomic_write_text(
            out / "table1.json",
            json.dumps(doc, indent=2, default=_json_default, allow_nan=False) + "\n",
        ),
    ]
    if plots:
        files.extend(_figures(out, cases, plans, quick, progress))
    return {**doc, "markdown": md, "files": files}


# --------------------------------------------------------------------------- the runs and claims


def run_summary(p: Any) -> dict[str, Any]:
    """The JSON record of one plan (costs, keys, waypoints, statistics, energies)."""
    return {
        "costs": dict(p.costs),
        "node_keys": p.node_keys.tolist(),
        "waypoints": p.waypoints.tolist(),
        "expansions": p.expansions,
        "evaluations": p.evaluations,
        "search_ms": 1e3 * p.timings["search_s"],
        "wall_time_ms": 1e3 * p.wall_time_s,
        "min_margin_deg": p.min_margin_deg if np.isfinite(p.min_margin_deg) else None,
        "compliant": p.compliant,
        "C2_eta1": p.evaluation.c2(1.0),
        "K0": p.evaluation.K0,
        "KT": p.evaluation.KT,
        "E_plus": p.evaluation.E_plus,
    }


@dataclass(frozen=True)
class Section5:
    """The runs and claims of :func:`section5`.

    Attributes
    ----------
    cases : tuple of str
    plans : dict
        ``(case, cost, eta) -> Plan`` (waypoint-only rule, the paper's columns).
    results : dict
        Per case: initial state, wheel count, ``optima`` {"C0-optimal", ...}, ``eta_runs``
        {"0.5", "0.9"} and ``feasible_optima`` (:func:`run_summary` records).
    claims : list of dict
        :func:`paper_claims`.
    """

    cases: tuple[str, ...]
    plans: dict[tuple[str, str, float], Any]
    results: dict[str, Any]
    claims: list[dict[str, Any]]


def section5(quick: bool = False, progress: bool = False) -> Section5:
    """Run the paper's section 5 on the paper cases and check its claims.

    Parameters
    ----------
    quick : bool
        Cases (a) and (c) only.
    progress : bool
        tqdm bar over the runs (stderr).

    Returns
    -------
    Section5
    """
    from tqdm.auto import tqdm

    cases = CASES_QUICK if quick else CASES_FULL
    cases = CASES_QUICK if quick else CASES_FULL
    jobs = [(c, cost, 0.0) for c in cases for cost in COST_NAMES] + [
        (c, "C2", eta) for c in cases for eta in ETAS_EXTRA
    ]
    plans: dict[tuple[str, str, float], Any] = {}
    bar = tqdm(jobs, desc="effort A*", unit="run", disable=not progress, leave=False)
    for case, cost, eta in bar:
        bar.set_postfix_str(f"({case}) {cost} eta={eta:g}")
        # the paper's columns: its waypoint-only rule (docs/design.md §6.5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            plans[(case, cost, eta)] = plan(
                paper_case(case), method="effort", cost=cost, eta=eta, feasibility="waypoints"
            )
    bar.close()
    feasible: dict[tuple[str, str], Any] = {}
    for case in cases:
        for cost in COST_NAMES:
            try:
                feasible[(case, cost)] = run_summary(
                    plan(paper_case(case), method="effort", cost=cost, eta=0.0)
                )
            except PlanningError as exc:
                feasible[(case, cost)] = {"error": str(exc)}

    res_cases: dict[str, Any] = {}
    for case in cases:
        sc = paper_case(case)
        res_cases[case] = {
            "omega_BN_B_start": list(sc.omega_BN_B_start),
            "Omega_start": list(sc.Omega_start or ()),
            "wheels": sc.spacecraft.M,
            "N": sc.N,
            "optima": {f"{c}-optimal": run_summary(plans[(case, c, 0.0)]) for c in COST_NAMES},
            "eta_runs": {f"{e:g}": run_summary(plans[(case, "C2", e)]) for e in ETAS_EXTRA},
            "feasible_optima": {f"{c}-optimal": feasible[(case, c)] for c in COST_NAMES},
        }

    return Section5(cases, plans, res_cases, paper_claims(cases, plans))


def paper_claims(
    cases: tuple[str, ...], plans: dict[tuple[str, str, float], Any]
) -> list[dict[str, Any]]:
    """The claims of the module docstring, checked on ``plans`` of ``cases``.

    Returns
    -------
    list of dict
        ``{id, source, holds, claim, detail}`` per claim, in order.
    """
    out: list[dict[str, Any]] = []
    # 1. C1(C1-opt) <= C1(C0-opt)
    rows = []
    ok = True
    for c in cases:
        a = plans[(c, "C1", 0.0)].costs["C1"]
        b = plans[(c, "C0", 0.0)].costs["C1"]
        ok &= a <= b
        rows.append(f"({c}) {a:.2f} <= {b:.2f}")
    out.append(
        {
            "id": 1,
            "source": "paper",
            "holds": bool(ok),
            "claim": "C1 of the C1-optimum is never above C1 of the C0-optimum",
            "detail": "; ".join(rows),
        }
    )
    # 2./3. eta invariance
    for cid, wheels, source in ((2, 3, "paper"), (3, 4, "docs/design.md §5")):
        sel = [c for c in cases if paper_case(c).spacecraft.M == wheels]
        rows = []
        ok = True
        for c in sel:
            ref = plans[(c, "C2", 0.0)].node_path.tolist()
            same = all(plans[(c, "C2", e)].node_path.tolist() == ref for e in ETAS_EXTRA)
            ok &= same
            rows.append(f"({c}) {'same' if same else 'DIFFERENT'} path")
        out.append(
            {
                "id": cid,
                "source": source,
                "holds": bool(ok) and bool(sel),
                "claim": f"with {wheels} wheels the C2-optimum is the same path for eta in "
                f"{{0, {', '.join(f'{e:g}' for e in ETAS_EXTRA)}}}",
                "detail": "; ".join(rows) or "no such case in this setting",
            }
        )
    # 4. C2(1) = K(T) - K(0)
    worst = 0.0
    for p in plans.values():
        ev = p.evaluation
        worst = max(worst, abs(ev.c2(1.0) - (ev.KT - ev.K0)) / max(ev.E_plus, 1e-300))
    out.append(
        {
            "id": 4,
            "source": "docs/design.md §5",
            "holds": bool(worst <= ENERGY_RTOL),
            "claim": "C2(eta=1) equals the change in kinetic energy K(T) - K(0)",
            "detail": f"worst |C2(1) - dK| / E+ = {worst:.2e} over {len(plans)} optima "
            f"(tolerance {ENERGY_RTOL:g})",
        }
    )
    # 5. 3 wheels, rest to rest from rest: final wheel speeds zero
    p = rest_to_rest(3)
    final = float(np.max(np.abs(p.evaluation.Omega[-1])))
    out.append(
        {
            "id": 5,
            "source": "paper, docs/design.md §5",
            "holds": bool(final <= WHEEL_ATOL),
            "claim": "with 3 wheels, a rest-to-rest slew from wheels at rest ends with the "
            "wheels at rest",
            "detail": f"max |Omega(T)| = {final:.2e} rad/s on the metric A* slew "
            f"(tolerance {WHEEL_ATOL:g}; the paper's RK4: 1e-4)",
        }
    )
    return out


def rest_to_rest(wheels: int) -> Any:
    """Metric A* slew of the paper's geometry from rest, wheels at rest (Figs. 3-4)."""
    base = paper_case("a" if wheels == 3 else "c")
    sc = base.replace(
        omega_BN_B_start=(0.0, 0.0, 0.0),
        Omega_start=(0.0,) * wheels,
        name=f"rest-to-rest, {wheels} wheels",
    )
    return plan(sc, method="metric")


# --------------------------------------------------------------------------- the files


def _json_default(x: Any) -> Any:
    if isinstance(x, tuple):
        return list(x)
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON-able: {type(x).__name__}")


def _markdown(
    cases: tuple[str, ...],
    res: dict[str, Any],
    claims: list[dict[str, Any]],
    quick: bool,
    paper: dict[str, Any],
) -> str:
    lines = [
        "# Table 1, reproduced by attgym (effort A*, eta = 0)",
        "",
        "attgym's paper cases (`attgym.scenarios.paper`): the paper's spacecraft, wheels and "
        "initial states; start/goal attitudes and object directions chosen by attgym (the paper "
        "gives none), so the paper's numbers are a reference of magnitude and pattern. "
        "C0, C1 in N m s, C2 in J. Rows without a suffix use the paper's waypoint-only rule "
        "(`feasibility='waypoints'`); rows marked *feasible* are attgym's default, whose whole "
        "continuous curve keeps every constraint. *margin* is the certified worst margin of "
        "the continuous curve (negative: the curve violates a constraint)."
        + (" Quick setting: cases (a) and (c)." if quick else ""),
        "",
    ]
    for c in cases:
        r = res[c]
        lines += [
            f"## ({c}) omega0 = {r['omega_BN_B_start']} rad/s, Omega0 = {r['Omega_start']} rad/s, "
            f"{r['wheels']} wheels, N = {r['N']}",
            "",
            "| optimum | C0 | C1 | C2 | paper C0 | paper C1 | paper C2 | expansions | search [ms] "
            "| margin [deg] |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        rows = [(n, o) for n, o in r["optima"].items()]
        rows += [(f"{n}, feasible", o) for n, o in r["feasible_optima"].items()]
        for name, o in rows:
            pc = paper[c][name.split(",")[0]]
            if "error" in o:
                lines.append(f"| {name} | no feasible trajectory: {o['error'][:80]} |")
                continue
            m = o["min_margin_deg"]
            lines.append(
                f"| {name} | {o['costs']['C0']:.2f} | {o['costs']['C1']:.2f} | "
                f"{o['costs']['C2']:.2f} | {pc['C0']:.2f} | {pc['C1']:.2f} | {pc['C2']:.2f} | "
                f"{o['expansions']} | {o['search_ms']:.1f} | "
                f"{'inf' if m is None else f'{m:.2f}'} |"
            )
        lines.append("")
    lines += ["## Claims", ""]
    for cl in claims:
        mark = "holds" if cl["holds"] else "FAILS"
        lines.append(f"{cl['id']}. **{mark}** ({cl['source']}): {cl['claim']}. {cl['detail']}")
    return "\n".join(lines) + "\n"


def _environment() -> dict[str, Any]:
    versions = package_versions(("numpy", "scipy", "numba"))
    return {
        "attgym": common.version(),
        **versions,
        "machine": platform.machine(),
        "platform": platform.platform(),
        "processor": platform.processor(),
    }


def _figures(
    out: Path,
    cases: tuple[str, ...],
    plans: dict[tuple[str, str, float], Any],
    quick: bool,
    progress: bool,
) -> list[Path]:
    from tqdm.auto import tqdm

    from attgym import plotting
    from attgym.model.mrp_grid import MRPGrid

    dpi = 70.0 if quick else 120.0
    sc_a = paper_case(cases[0])
    grid = MRPGrid(sc_a.N, sc_a.constraints)
    r3, r4 = rest_to_rest(3), rest_to_rest(4)
    tasks: list[tuple[str, Any]] = [
        (
            "fig1_grid_paths.png",
            lambda: plotting.plot_grid_paths(
                grid,
                {f"{c}-optimal": plans[(cases[0], c, 0.0)] for c in COST_NAMES},
                title=f"Case ({cases[0]}): effort A* optima on the N = {sc_a.N} grid",
            ),
        ),
        (
            "fig2_mrp_obstacles.png",
            lambda: plotting.plot_mrp_obstacles(
                sc_a.constraints, grid, title="The two keep-out cones in MRP space"
            ),
        ),
        (
            "fig3_boresight_metric.png",
            lambda: plotting.plot_boresight_sphere(
                {"metric A*, rest to rest": r3},
                sc_a.constraints,
                title="Metric A*, N = 7: star tracker boresight",
            ),
        ),
        (
            "fig4a_wheels_3.png",
            lambda: plotting.plot_wheels(r3, title="Metric A* slew, 3 wheels from rest"),
        ),
        (
            "fig4b_wheels_4.png",
            lambda: plotting.plot_wheels(r4, title="Metric A* slew, 4 wheels from rest"),
        ),
    ]
    for c in cases:
        tasks.append((f"fig5_boresight_{c}.png", _fig5(c, plans, plotting)))
    files = []
    for name, make in tqdm(tasks, desc="figures", unit="fig", disable=not progress, leave=False):
        files.append(common.atomic_savefig(make(), out / name, dpi=dpi))
    return files


def _fig5(case: str, plans: dict[tuple[str, str, float], Any], plotting: Any) -> Any:
    def make() -> Any:
        sc = paper_case(case)
        return plotting.plot_boresight_sphere(
            {f"{c}-optimal": plans[(case, c, 0.0)] for c in COST_NAMES},
            sc.constraints,
            title=f"Case ({case}): star tracker boresight along the optima",
        )

    return make
