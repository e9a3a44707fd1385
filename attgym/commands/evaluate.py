"""``attgym evaluate``: score one policy on a suite against the stored A* reference.

Runs the policy on every instance of the suite, timed side by side with effort A*
(:func:`attgym.benchmark.runner.run_side_by_side`: one process, interleaved instance by
instance), scores it against the stored effort A* reference with the same cost
(:func:`attgym.benchmark.comparison.compare`: success rate, cost ratios with 95 %
stratified-bootstrap intervals, share of instances where it beats A*, planning time and
the speed-up over A* from this run's timings, constraint violations), prints the summary
table and writes into ``--out``:

* ``<solver>-<suite>-v<version>.json`` - the policy's
  :class:`~attgym.benchmark.RunResult` (feed it to ``attgym report``);
* ``astar-effort-<cost>-timed-<suite>-v<version>.json`` - the A* run timed beside it
  (give it to ``attgym report --timing`` for the speed-up); not with ``--no-timing``;
* ``<solver>-<suite>-v<version>-compare.json`` - every number of the comparison.

The reference is the stored one (``attgym/data/references/<suite>-v<version>/``) when it
matches the suite version and this attgym; A* is rerun only when it does not (then
into ``--out``/reference, resumable) or when ``--reference`` names another file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from attgym.benchmark import distributed
from attgym.commands import _common as common
from attgym.commands import _scoring

if TYPE_CHECKING:
    from attgym.benchmark.results import RunResult
    from attgym.model.objective import Objective
    from attgym.scenarios import Suite

ORDER = 30

_DESCRIPTION = """\
Score a policy on a benchmark suite against the stored A* reference (docs/design.md §8):
success rate, cost ratio C(policy)/C(A*) (mean, median, IQM with 95% stratified
bootstrap intervals), share of instances where the policy beats A*, planning time per
instance and constraint violations of the continuous curve.

--policy accepts:
  reference            the shipped policy (attgym/data/policies/reference.npz)
  PATH.npz             a weights-only MLP export (safe: no code is run)
  PATH.zip             a stable-baselines3 model: only its weights are read
                       (torch.load(weights_only=True)); --trust loads it with SB3's
                       own load instead, which UNPICKLES the file (runs its code)
  module:function      your own function f(observation, action_mask, env) -> action
  greedy, random       built-in baselines
  rollout              greedy on the env's rollout_features (a one-step rollout
                       of the metric planner, no learning)
  astar, astar-effort-C0, astar-effort-C2, astar-metric
                       the A* planner itself (scores ratio 1 against its own cost)

The speed-up over A* divides timings taken in this run: A* is run beside the policy,
interleaved instance by instance (--no-timing skips it; then no speed-up is shown).

examples:
  attgym evaluate --policy reference --suite test
  attgym evaluate --policy runs/ppo.npz --suite hard --cost C2 --out results/
  attgym evaluate --policy my_agents:act --suite test --limit 20
  attgym evaluate --policy reference --suite train --limit 5000 --ray auto
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``evaluate`` subcommand."""
    p = subparsers.add_parser(
        "evaluate",
        help="score a policy on a suite against the stored A* reference",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policy", required=True, metavar="PATH_OR_NAME", help="see above")
    p.add_argument("--suite", default="test", help="suite name (default test)")
    p.add_argument(
        "--limit", type=int, default=None, metavar="N", help="only the first N instances"
    )
    _scoring.add_cost_argument(p)
    p.add_argument(
        "--out", metavar="DIR", default="attgym-eval", help="output folder (default ./attgym-eval)"
    )
    p.add_argument(
        "--activation",
        choices=("tanh", "relu"),
        default="tanh",
        help="hidden activation assumed for a .zip's weights (default tanh, SB3's default)",
    )
    p.add_argument(
        "--trust",
        action="store_true",
        help="load a .zip with SB3's own load (UNPICKLES it: runs code from the file)",
    )
    p.add_argument(
        "--reference", metavar="REF.json", default=None, help="another A* reference run file"
    )
    p.add_argument("--seed", type=int, default=0, help="run seed (random policies; default 0)")
    p.add_argument(
        "--workers", type=int, default=None, help="processes if A* must be rerun (default all)"
    )
    p.add_argument(
        "--no-timing",
        action="store_true",
        help="do not run A* beside the policy (faster; then no speed-up is reported)",
    )
    distributed.add_ray_arguments(p, "episodes (and an A* rerun); no speed-up is timed")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def load_reference_arg(
    path: str | None,
    suite: Suite,
    objective: Objective,
    out: Path,
    workers: int | None,
    progress: bool,
    ray: distributed.RayOptions | None = None,
) -> tuple[RunResult, str]:
    """The reference run: ``--reference`` or the stored one (computed if it does not fit).

    The stored one is effort A*'s on the scored ``objective`` (its cost at the
    references' ``eta``).
    """
    from attgym.benchmark.references import astar_solver_name
    from attgym.benchmark.results import RunResult

    keys = [(suite.name, i) for i in range(len(suite))]
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise common.CLIError(f"--reference {path!r} does not exist")
        try:
            ref = RunResult.load(p)
        except (ValueError, TypeError, KeyError) as exc:
            raise common.CLIError(f"--reference {path!r}: not a run file: {exc}") from None
        if ref.suite != suite.name or ref.suite_version != suite.version:
            raise common.CLIError(
                f"--reference {path!r} is on {ref.suite}-v{ref.suite_version}, the policy runs "
                f"on {suite.name}-v{suite.version}"
            )
        ref = _scoring.restrict(ref, keys)
        cost = objective.cost
        for r in ref.results:  # checked before the work: every ratio divides by these
            c = r.costs.get(cost)
            if r.success and c is not None and not c > 0.0:
                raise common.CLIError(
                    f"--reference {path!r}: {cost} of {r.suite}[{r.index}] is {c!r}; a "
                    "reference cost must be positive (the cost ratio divides by it)"
                )
        return ref, f"file {p}"
    solver = astar_solver_name("effort", objective=objective)
    return stored_or_computed(suite, solver, out, workers, progress, ray)


def stored_or_computed(
    suite: Suite,
    solver: str,
    out: Path,
    workers: int | None,
    progress: bool,
    ray: distributed.RayOptions | None = None,
) -> tuple[RunResult, str]:
    """The stored reference ``solver`` of ``suite``; if it does not fit, A* is run.

    :func:`attgym.benchmark.references.get_reference`: a computed reference goes to
    ``out/reference/`` (resumable); the reason is printed on stderr first.
    """
    from attgym.benchmark.references import ResultsMismatchError, get_reference

    def announce(why: str, compute_to: Path | None) -> None:
        print(f"attgym: {why}\nattgym: running {solver} now (into {compute_to})", file=sys.stderr)

    compute_to = out / "reference" / f"{solver}-{suite.name}-v{suite.version}.json"
    try:
        return get_reference(
            suite,
            solver,
            compute_to=compute_to,
            workers=workers,
            progress=progress,
            ray=ray,
            announce=announce,
        )
    except ResultsMismatchError as exc:
        raise common.CLIError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym evaluate``; returns the exit code."""
    from attgym.benchmark.comparison import compare
    from attgym.benchmark.report_text import format_table
    from attgym.benchmark.runner import policy_env, run_policy, run_side_by_side
    from attgym.policies import AStarPolicy, PolicyError, load_policy

    objective = _scoring.objective_from_args(args)
    suite = _scoring.suite_from_args(args.suite, args.limit)
    progress = _scoring.progress_enabled(args.quiet)
    out = common.output_folder(args.out)  # before the work, not after the whole run
    try:
        policy = load_policy(args.policy, trust=args.trust, activation=args.activation)
        policy_env(policy, suite, objective=objective)  # the policy fits its environment
    except PolicyError as exc:
        raise common.CLIError(str(exc)) from None
    try:
        ray = distributed.options_from_args(args, args.workers)
        if ray is not None:
            distributed.ensure_connected(ray)
    except (ValueError, distributed.RayUnavailableError, distributed.RayConnectError) as exc:
        raise common.CLIError(str(exc)) from None
    ref, source = load_reference_arg(
        args.reference, suite, objective, out, args.workers, progress, ray
    )
    timed: RunResult | None = None
    try:
        if ray is not None:  # many workers: no timing session, no speed-up
            result = run_policy(
                policy, suite, seed=args.seed, progress=progress, ray=ray, objective=objective
            )
        else:
            solvers: list[Any] = [policy]
            timer = AStarPolicy("effort", objective=objective)
            if not args.no_timing and policy.name != timer.name:  # A* is its own timing
                solvers.append(timer)
            runs = run_side_by_side(
                solvers, suite, seed=args.seed, progress=progress, objective=objective
            )
            result = runs[0]
            timed = None if args.no_timing else runs[-1]
    except (PolicyError, ValueError) as exc:
        raise common.CLIError(str(exc)) from None
    strata = _scoring.strata_for(suite)
    try:
        cmp = compare(result, ref, objective, strata, seed=args.seed, timing_reference=timed)
    except ValueError as exc:  # runs that cannot be paired (nothing is written)
        raise common.CLIError(str(exc)) from None
    stem = f"{_scoring.safe_name(result.solver)}-{suite.name}-v{suite.version}"
    run_file = _scoring.save_run(result, out / f"{stem}.json")
    written = [run_file]
    if timed is not None and timed is not result:
        written.append(
            _scoring.save_run(
                timed, out / f"{timed.solver}-timed-{suite.name}-v{suite.version}.json"
            )
        )
    cmp_file = common.atomic_write_text(
        out / f"{stem}-compare.json", json.dumps(cmp.to_dict(), indent=1, allow_nan=False) + "\n"
    )
    written.append(cmp_file)
    print(format_table(cmp))
    failures = [r for r in result.results if not r.success]
    if failures:
        reasons: dict[str, int] = {}
        for r in failures:
            key = (r.failure or "?").split(":", 1)[0]
            reasons[key] = reasons.get(key, 0) + 1
        print("failures: " + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())))
    print(f"\nreference: {source}")
    print("written:")
    for f in written:
        print(f"  {f}")
    return 0
