"""``attgym evaluate``: score one policy on a suite against the stored A* reference.

Runs the policy on every instance of the suite
(:func:`attgym.benchmark.runner.run_policy`), scores it against effort A* with the
same cost (:func:`attgym.benchmark.metrics.compare`: success rate, cost ratios with
95 % stratified-bootstrap intervals, share of instances where it beats A*, planning
time, constraint violations), prints the summary table and writes into ``--out``:

* ``<solver>-<suite>-v<version>.json`` - the policy's
  :class:`~attgym.benchmark.RunResult` (feed it to ``attgym report``);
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
from typing import TYPE_CHECKING

from attgym import cli
from attgym.commands import _scoring

if TYPE_CHECKING:
    from attgym.benchmark.results import RunResult
    from attgym.scenarios import Suite

ORDER = 30

_DESCRIPTION = """\
Score a policy on a benchmark suite against the stored A* reference (SPEC section 8):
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
  astar, astar-C0, astar-C2, astar-metric
                       the A* planner itself (scores ratio 1 against its own cost)

examples:
  attgym evaluate --policy reference --suite test
  attgym evaluate --policy runs/ppo.npz --suite hard --cost C2 --out results/
  attgym evaluate --policy my_agents:act --suite test --limit 20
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
    p.add_argument(
        "--cost", choices=_scoring.COSTS, default="C1", help="cost compared (default C1)"
    )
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
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def load_reference_arg(
    path: str | None,
    suite: Suite,
    cost: str,
    out: Path,
    workers: int | None,
    progress: bool,
) -> tuple[RunResult, str]:
    """The reference run: ``--reference`` or the stored one (computed if it does not fit)."""
    from attgym.benchmark.results import RunResult

    keys = [(suite.name, i) for i in range(len(suite))]
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise cli.CLIError(f"--reference {path!r} does not exist")
        try:
            ref = RunResult.load(p)
        except (ValueError, TypeError, KeyError) as exc:
            raise cli.CLIError(f"--reference {path!r}: not a run file: {exc}") from None
        if ref.suite != suite.name or ref.suite_version != suite.version:
            raise cli.CLIError(
                f"--reference {path!r} is on {ref.suite}-v{ref.suite_version}, the policy runs "
                f"on {suite.name}-v{suite.version}"
            )
        return _scoring.restrict(ref, keys), f"file {p}"
    solver = f"astar-effort-{cost}"
    return stored_or_computed(suite, solver, out, workers, progress)


def stored_or_computed(
    suite: Suite, solver: str, out: Path, workers: int | None, progress: bool
) -> tuple[RunResult, str]:
    """The stored reference ``solver`` of ``suite``; if it does not fit, A* is run.

    A computed reference goes to ``out/reference/`` (resumable); the reason is printed
    on stderr first.
    """
    from attgym.benchmark.runner import (
        REFERENCE_SOLVERS,
        ReferenceNotFoundError,
        ResultsMismatchError,
        load_reference,
        reference_path,
        run_astar,
    )

    try:
        return load_reference(suite, solver), f"stored {reference_path(suite, solver)}"
    except (ReferenceNotFoundError, ResultsMismatchError) as exc:
        why = str(exc)
    method, cost, eta = REFERENCE_SOLVERS[solver]
    compute_to = out / "reference" / f"{solver}-{suite.name}-v{suite.version}.json"
    print(f"attgym: {why}\nattgym: running {solver} now (into {compute_to})", file=sys.stderr)
    try:
        ref = run_astar(
            suite, method, cost, eta, workers=workers, progress=progress, out=compute_to
        )
    except ResultsMismatchError as exc:
        raise cli.CLIError(str(exc)) from None
    return ref, f"computed now ({compute_to})"


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym evaluate``; returns the exit code."""
    from attgym.benchmark.metrics import compare
    from attgym.benchmark.report import format_table
    from attgym.benchmark.runner import REFERENCE_ETA, policy_env, run_policy
    from attgym.policies import PolicyError, load_policy

    suite = _scoring.suite_from_args(args.suite, args.limit)
    progress = _scoring.progress_enabled(args.quiet)
    out = cli.output_folder(args.out)  # before the work, not after the whole run
    try:
        policy = load_policy(args.policy, trust=args.trust, activation=args.activation)
        policy_env(policy, suite, cost=args.cost, eta=REFERENCE_ETA)  # its arguments fit
    except PolicyError as exc:
        raise cli.CLIError(str(exc)) from None
    ref, source = load_reference_arg(args.reference, suite, args.cost, out, args.workers, progress)
    try:
        result = run_policy(
            policy, suite, cost=args.cost, seed=args.seed, progress=progress, eta=REFERENCE_ETA
        )
    except PolicyError as exc:
        raise cli.CLIError(str(exc)) from None
    strata = _scoring.strata_for(suite)
    cmp = compare(result, ref, args.cost, strata, seed=args.seed)
    stem = f"{_scoring.safe_name(result.solver)}-{suite.name}-v{suite.version}"
    run_file = _scoring.save_run(result, out / f"{stem}.json")
    cmp_file = cli.atomic_write_text(
        out / f"{stem}-compare.json", json.dumps(cmp, indent=1, allow_nan=False) + "\n"
    )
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
    print(f"  {run_file}")
    print(f"  {cmp_file}")
    return 0
