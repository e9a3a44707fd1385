"""``attgym plan``: plan one slew from a scenario file and export it.

Writes into ``--out`` (default ``./<file stem>-plan``), with ``<prefix>`` =
``<stem>_metric`` or ``<stem>_effort-<cost>``:

* ``<prefix>_trajectory.csv`` - the reference trajectory's time series
  (:func:`attgym.common.trajectory_csv_text`: t, sigma, omega, omega_dot, Omega, u_s, W);
* ``<prefix>_plan.json`` - :meth:`attgym.planning.Plan.to_dict` (costs, waypoints, search
  statistics, the scenario);
* ``<prefix>_boresight.png``, ``<prefix>_wheels.png``, ``<prefix>_grid.png`` - unless
  ``--no-plots``.

The run owns its folder (:class:`attgym.io.OutputFolder`): it is checked before the
planning starts (an existing file, an unwritable place and a folder another run is
writing into are refused), a folder that already holds files is refused unless
``--overwrite``, and the files appear together once all are written; with
``--overwrite`` the files of the earlier ``attgym plan`` run that this run does not
write again are removed, so one folder never mixes two runs. Every number written is
finite (strict JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from attgym.commands import _common as common
from attgym.constants import COST_NAMES, DEFAULT_COST
from attgym.io import OutputFolder, OutputFolderError
from attgym.model.costs import MAX_SERIES_SAMPLES, evaluate_path
from attgym.model.objective import Objective
from attgym.tables import text_table

ORDER = 10

_DESCRIPTION = """\
Plan a constraint-compliant slew for the scenario in SCENARIO_FILE, print a summary
and write the trajectory (CSV), the plan (JSON) and figures (PNG).

  metric A* (default)   shortest path on the MRP grid (distance d, docs/design.md §3)
  effort A* (--cost)    priority = cost of the trajectory through start..node..goal:
                        C0 hub torque (eq. 26), C1 wheel torque (eq. 27),
                        C2 motor energy at --eta (eq. 29)

Whatever the search minimises, the summary reports all three costs of the final
trajectory and the worst constraint margin along the continuous curve.

examples:
  attgym plan slew.toml
  attgym plan slew.json --cost C1 --out results/
  attgym plan slew.toml --method effort --cost C2 --eta 0.5 --no-plots
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``plan`` subcommand."""
    p = subparsers.add_parser(
        "plan",
        help="plan a slew for a scenario file (JSON/TOML) and export it",
        description=_DESCRIPTION,
        epilog="scenario file schema:\n" + common.SCENARIO_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario_file", metavar="SCENARIO_FILE", help="scenario, .json or .toml")
    p.add_argument(
        "--method",
        choices=("metric", "effort", "beam", "best"),
        default=None,
        help="search: 'metric' (default), 'effort' (default when --cost is given), 'beam' "
        "(beam search with effort A*'s priority) or 'best' (the best-known search: effort A* "
        "and a wide beam, improved locally; slow)",
    )
    p.add_argument(
        "--cost",
        metavar="{" + ",".join(COST_NAMES) + "}",
        default=None,
        help=f"the search's priority (default {DEFAULT_COST}); implies --method effort",
    )
    p.add_argument(
        "--beam-width",
        type=int,
        default=None,
        metavar="W",
        help="paths per layer of --method beam (default 16) and best (default 64)",
    )
    p.add_argument(
        "--eta",
        type=float,
        default=None,
        help="regeneration efficiency 0..1 of C2 (default: the scenario's eta)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default ./<stem>-plan); must be new or empty unless --overwrite",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the output already in --out (the files of an earlier plan run go)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--max-expansions",
        type=int,
        default=None,
        metavar="K",
        help="expansion cap of the search (default 2000 for effort A*)",
    )
    p.add_argument(
        "--csv-samples",
        type=int,
        default=501,
        metavar="S",
        help=f"uniform time samples of the CSV, 10..{MAX_SERIES_SAMPLES} (default 501)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym plan``; returns the exit code."""
    method: str = args.method or ("effort" if args.cost else "metric")
    if method == "metric" and args.cost is not None:
        raise common.CLIError(
            "--cost applies to --method effort, beam or best only (metric A* minimises distance)"
        )
    if args.beam_width is not None and (method not in ("beam", "best") or args.beam_width < 1):
        raise common.CLIError(
            f"--beam-width {args.beam_width}: a positive width, for --method beam or best only"
        )
    try:
        objective = Objective(args.cost or DEFAULT_COST, args.eta)
        if method != "metric":
            objective.trajectory_cost(f"--method {method}")
    except ValueError as exc:
        raise common.CLIError(str(exc)) from None
    if not 10 <= args.csv_samples <= MAX_SERIES_SAMPLES:
        raise common.CLIError(
            f"--csv-samples {args.csv_samples} must lie in [10, {MAX_SERIES_SAMPLES}]"
        )
    if args.max_expansions is not None and args.max_expansions < 1:
        raise common.CLIError(f"--max-expansions {args.max_expansions} must be >= 1")
    path = Path(args.scenario_file)
    scenario = common.load_scenario_file(path)
    out = Path(args.out) if args.out else Path(f"{path.stem}-plan")
    try:  # before the work: a bad destination fails now, not after the planning
        folder = OutputFolder(out, "attgym plan", overwrite=args.overwrite)
    except OutputFolderError as exc:
        raise common.CLIError(str(exc)) from None
    with folder:
        return _plan_into(args, method, objective, path, scenario, folder)


def _plan_into(
    args: argparse.Namespace,
    method: str,
    objective: Objective,
    path: Path,
    scenario: object,
    folder: OutputFolder,
) -> int:
    from attgym.planning import plan

    progress = not args.quiet and sys.stderr.isatty()
    name = "metric" if method == "metric" else f"{method}-{objective.cost}"
    prefix = f"{path.stem}_{name}"
    try:
        p = plan(
            scenario,  # type: ignore[arg-type]
            method=method,
            max_expansions=args.max_expansions,
            progress=progress,
            beam_width=args.beam_width,
            objective=objective,
        )
        series = evaluate_path(p.scenario, p.waypoints, samples=args.csv_samples)
        csv_text = common.trajectory_csv_text(series)
        json_text = json.dumps(p.to_dict(), indent=2, allow_nan=False) + "\n"
    except ValueError as exc:  # bad options, a non-finite result (never written)
        raise common.CLIError(str(exc)) from None
    folder.stage(f"{prefix}_trajectory.csv").write_text(csv_text, encoding="utf-8")
    folder.stage(f"{prefix}_plan.json").write_text(json_text, encoding="utf-8")
    if not args.no_plots:
        _figures(p, folder, prefix, series)
    print(summary(p, p.scenario.name or path.stem))  # before the files appear: a failure
    written = folder.commit()  # here leaves none of them behind
    print("\nwritten:")
    for f in written:
        print(f"  {f}")
    return 0


def summary(p: object, name: str) -> str:
    """Plain-text summary table of a plan."""
    from attgym.planning import Plan

    assert isinstance(p, Plan)
    search = {
        "metric": "metric A* (distance)",
        "effort": f"effort A* ({p.cost})",
        "beam": f"beam search ({p.cost})",
        "best": f"best-known search ({p.cost})",
    }.get(p.method, p.method)
    keys = " ".join("(" + ",".join(str(int(v)) for v in k) + ")" for k in p.node_keys)
    margin = (
        "inf (no constraints)" if p.min_margin_deg == float("inf") else f"{p.min_margin_deg:.3f}"
    )
    rows = [
        ("scenario", f"{name} (hash {p.scenario.hash})"),
        ("search", search),
        ("grid", f"N = {p.scenario.N}"),
        ("waypoints", f"{len(p.waypoints)}: {keys}"),
        ("C0 [N m s]", f"{p.costs['C0']:.6g}"),
        ("C1 [N m s]", f"{p.costs['C1']:.6g}"),
        (f"C2 [J] (eta={p.eta:g})", f"{p.costs['C2']:.6g}"),
        ("duration [s]", f"{p.duration_s:.6g}"),
        ("worst margin [deg]", margin),
        ("compliant", "yes" if p.compliant else "NO: the curve violates a constraint"),
        ("expansions", str(p.expansions)),
        ("evaluations", str(p.evaluations)),
        ("wall time [ms]", f"{1e3 * p.wall_time_s:.1f}"),
    ]
    return text_table(rows)


def _figures(p: object, folder: OutputFolder, prefix: str, series: object) -> None:
    from attgym import plotting
    from attgym.model.mrp_grid import MRPGrid
    from attgym.planning import Plan

    assert isinstance(p, Plan)
    label = "metric A*" if p.method == "metric" else f"{p.cost}-optimal"
    sc = p.scenario
    figures = {
        "boresight": plotting.plot_boresight_sphere(
            {label: p}, sc.constraints, title=f"{sc.name}: boresight in N"
        ),
        "wheels": plotting.plot_wheels(series, title=f"{sc.name}: {label}"),
        "grid": plotting.plot_grid_paths(MRPGrid(sc.N, sc.constraints), {label: p}),
    }
    for kind, fig in figures.items():
        with open(folder.stage(f"{prefix}_{kind}.png"), "wb") as f:
            fig.savefig(f, format="png", dpi=120.0)
