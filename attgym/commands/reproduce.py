"""``attgym reproduce``: the paper's section 5 on attgym's paper cases.

For each case (:func:`attgym.scenarios.paper.paper_case`, (a)-(d); ``--quick``: (a) and
(c), one 3-wheel and one 4-wheel case) effort A* is run under C0, C1 and C2 (eta = 0),
plus C2 at eta = 0.5 and 0.9. Written into ``--out`` (default ``./attgym-reproduce``):

* ``table1.md`` and ``table1.json`` - Table 1's layout: each optimum under C0, C1, C2,
  with the paper's numbers beside attgym's, search statistics, and the claims below;
* ``fig1_grid_paths.png`` - the grid with the three optima of case (a) (paper Fig. 1);
* ``fig2_mrp_obstacles.png`` - the two keep-out cones as obstacles in MRP space (Fig. 2);
* ``fig3_boresight_metric.png`` - the boresight along the metric A* rest-to-rest slew
  (Fig. 3), and ``fig4a_wheels_3.png``, ``fig4b_wheels_4.png`` - wheel speeds, torques and
  power along it with 3 and 4 wheels from rest (Fig. 4);
* ``fig5_boresight_<case>.png`` - the boresight along each optimum (Fig. 5).

The runs and the five claims (printed; exit code 1 if one fails) are the library's
:mod:`attgym.scenarios.reproduction`; this command writes them out.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from attgym.commands import _common as common
from attgym.constants import COST_NAMES
from attgym.io import package_versions
from attgym.scenarios.reproduction import rest_to_rest

ORDER = 20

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
    from attgym.scenarios import reproduction as R
    from attgym.scenarios.paper import PAPER_TABLE1

    t_start = time.perf_counter()
    sec5 = R.section5(quick=quick, progress=progress)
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
            "etas_extra": list(R.ETAS_EXTRA),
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
    from attgym.scenarios.paper import paper_case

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
    from attgym.scenarios.paper import paper_case

    def make() -> Any:
        sc = paper_case(case)
        return plotting.plot_boresight_sphere(
            {f"{c}-optimal": plans[(case, c, 0.0)] for c in COST_NAMES},
            sc.constraints,
            title=f"Case ({case}): star tracker boresight along the optima",
        )

    return make
