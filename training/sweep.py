r"""Sweeps of ``training.train`` runs over seeds and hyperparameters with Ray Tune.

Run from the repository root::

    python -m training.sweep --out runs/sweep_lr --seeds 0 1 2 \
        --grid learning_rate:lin_1e-4 lin_3e-4 -- -n 2e5 --vec dummy
    python -m training.sweep --out runs/sweep_ent --seeds 0 --num-samples 8 \
        --random "ent_coef:loguniform(1e-4, 1e-1)" --ray auto -- -n 2e5 --vec dummy

Each trial is a normal ``python -m training.train`` run (called in-process on a Ray
worker) in its own run directory ``<out>/trials/<name>/``, with its own checkpoints,
``--resume``, TensorBoard logs, ``policy.npz`` and ``run.json``. Every trial evaluates on
``val`` (``--eval-suite val``: held-out instances of the training distribution, never
``test``); its score is the mean return of its final ``policy.npz`` on ``val``
(``run.json``'s ``final_eval``), and the best trial is the one with the highest score.

The search space: ``--seeds`` and every ``--grid KEY:VALUE [VALUE ...]`` are grid axes
(every combination is run), each ``--random "KEY:DIST(a, b)"`` (``uniform``,
``loguniform``, ``randint``) is drawn ``--num-samples`` times per grid point, from
``--search-seed``. Values are YAML, passed as ``--hyperparams KEY:VALUE`` to
``training.train`` after the fixed ``--hyperparams`` given after ``--``. Arguments after
``--`` go to every trial (budget, environments, ...); the sweep sets ``--algo``,
``--seed``, ``--log-dir`` and ``--eval-suite`` itself.

Files in ``--out``:

====================  =================================================================
``sweep.json``        the sweep's settings (a rerun with other settings is refused)
``trials/<name>/``    each trial's ``training.train`` run directory
``tune/``             Ray Tune's experiment state (trial table, results, restore point)
``summary.json``      every trial: name, seed, hyperparameters, status, ``val`` score,
                      success rate, timesteps, run directory; and the best trial
``summary.md``        the same as a Markdown table, best first
====================  =================================================================

An interrupted sweep (Ctrl-C, a lost driver) resumes when run again with the same
arguments: Tune restores its experiment from ``tune/``, finished trials are kept, and an
unfinished trial continues its ``training.train`` run with ``--resume`` from its last
checkpoint (a trial whose ``run.json`` exists is not run again).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from attgym.benchmark import distributed
from attgym.io import atomic_path, atomic_write_json

#: Suite every trial is scored on (model selection never looks at ``test``).
SELECTION_SUITE = "val"

#: The Tune metric (maximised).
METRIC = "val_mean_return"

#: Options of training.train that the sweep sets itself.
_OWNED = {"algo": "--algo", "seed": "--seed", "log_dir": "--log-dir", "resume": "--resume"}

#: Options of training.train that a resumed run accepts (the rest is in its config.json).
_RESUMABLE = (
    ("n_timesteps", "-n"),
    ("vec", "--vec"),
    ("save_freq", "--save-freq"),
    ("eval_freq", "--eval-freq"),
    ("torch_threads", "--torch-threads"),
    ("device", "--device"),
    ("verbose", "-v"),
)

_DIST = re.compile(r"^\s*(uniform|loguniform|randint)\s*\(\s*([^,]+?)\s*,\s*([^,]+?)\s*\)\s*$")


def _split_key(item: str, opt: str) -> tuple[str, str]:
    key, sep, value = item.partition(":")
    if not sep or not key.strip():
        raise ValueError(f"{opt} {item!r} is not KEY:VALUE")
    return key.strip(), value.strip()


def parse_grid(items: Sequence[Sequence[str]] | None) -> dict[str, list[str]]:
    """``--grid KEY:V1 V2 ...`` options -> ``{KEY: [V1, V2, ...]}`` (YAML strings).

    Raises
    ------
    ValueError
        For a malformed or repeated key, or a repeated value.
    """
    out: dict[str, list[str]] = {}
    for tokens in items or []:
        key, first = _split_key(tokens[0], "--grid")
        values = [first, *tokens[1:]]
        if key in out:
            raise ValueError(f"--grid {key} is given twice")
        if len(set(values)) != len(values) or not all(values):
            raise ValueError(f"--grid {key}: values {values} must be distinct and non-empty")
        out[key] = values
    return out


def parse_random(items: Sequence[str] | None) -> dict[str, tuple[str, float, float]]:
    """``--random "KEY:DIST(a, b)"`` options -> ``{KEY: (DIST, a, b)}``.

    Raises
    ------
    ValueError
        For an unknown distribution, bounds that are not finite with ``a < b``, or
        ``loguniform`` bounds that are not positive.
    """
    out: dict[str, tuple[str, float, float]] = {}
    for item in items or []:
        key, text = _split_key(item, "--random")
        m = _DIST.match(text)
        if m is None:
            raise ValueError(
                f"--random {item!r}: use KEY:uniform(a, b), KEY:loguniform(a, b) or "
                "KEY:randint(a, b)"
            )
        dist, a, b = m.group(1), float(m.group(2)), float(m.group(3))
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ValueError(f"--random {item!r}: bounds must be finite with a < b")
        if dist == "loguniform" and a <= 0:
            raise ValueError(f"--random {item!r}: loguniform bounds must be > 0")
        if key in out:
            raise ValueError(f"--random {key} is given twice")
        out[key] = (dist, a, b)
    return out


def trial_name(seed: int, hyperparams: Mapping[str, str]) -> str:
    """Run-directory name of a trial: ``seed<seed>-<10 hex digits of its settings>``."""
    hp = {k: _value_text(v) for k, v in sorted(hyperparams.items())}
    text = json.dumps({"seed": int(seed), "hp": hp})
    return f"seed{int(seed)}-{hashlib.sha256(text.encode()).hexdigest()[:10]}"


def _value_text(v: Any) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


def trial_argv(settings: Mapping[str, Any], config: Mapping[str, Any], run_dir: Path) -> list[str]:
    """``training.train`` arguments of a trial: a new run, or ``--resume`` of its run.

    Parameters
    ----------
    settings : mapping
        The sweep's ``sweep.json`` content.
    config : mapping
        The trial's Tune config: ``seed`` and ``hp`` (key -> value).
    run_dir : pathlib.Path
        The trial's run directory.

    Returns
    -------
    list of str
    """
    if (run_dir / "state.json").is_file():
        return ["--log-dir", str(run_dir), "--resume", *settings["resume_args"]]
    hp = [f"{k}:{_value_text(v)}" for k, v in sorted(config["hp"].items())]
    return [
        "--algo", settings["algo"], "--seed", str(int(config["seed"])),
        "--log-dir", str(run_dir), "--eval-suite", SELECTION_SUITE,
        *settings["train_args"],
        "--hyperparams", *settings["fixed_hyperparams"], *hp,
    ]  # fmt: skip


def _score(run_dir: Path) -> dict[str, Any]:
    rec = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    s = rec["final_eval"]
    if rec["eval"]["suite"] != SELECTION_SUITE:
        raise RuntimeError(f"{run_dir}: evaluated on {rec['eval']['suite']!r}, not 'val'")
    return {
        METRIC: float(s["mean_return"]),
        "val_success_rate": float(s["success_rate"]),
        "val_episodes": int(s["n_episodes"]),
        "timesteps": int(rec["num_timesteps"]),
        "seed": int(rec["seed"]),
    }


def run_trial(config: dict[str, Any], settings: dict[str, Any]) -> None:
    """One Tune trial: a ``training.train`` run (new, resumed, or already finished).

    Reports its ``val`` score to Tune.
    """
    from ray import tune

    from training import train

    os.chdir(settings["cwd"])  # Tune starts trials in their own directory
    run_dir = Path(settings["out"]) / "trials" / trial_name(config["seed"], config["hp"])
    if not (run_dir / "run.json").is_file():
        rc = train.main(trial_argv(settings, config, run_dir))
        if rc != 0:
            raise RuntimeError(f"training.train in {run_dir} exited with status {rc}")
    metrics = {**_score(run_dir), "run_dir": str(run_dir)}
    tune.report(metrics)


def _param_space(
    tune: Any, seeds: Sequence[int], grid: Mapping[str, list[str]], rand: Mapping[str, Any]
) -> dict[str, Any]:
    hp: dict[str, Any] = {k: tune.grid_search(v) for k, v in grid.items()}
    for key, (dist, a, b) in rand.items():
        hp[key] = {
            "uniform": lambda a=a, b=b: tune.uniform(a, b),
            "loguniform": lambda a=a, b=b: tune.loguniform(a, b),
            "randint": lambda a=a, b=b: tune.randint(int(a), int(b) + 1),
        }[dist]()
    return {"seed": tune.grid_search(list(seeds)), "hp": hp}


def summarize(rows: list[dict[str, Any]]) -> tuple[dict[str, Any], str]:
    """The summary (JSON object, Markdown text) of the trials' rows, best first."""
    done = [r for r in rows if r.get(METRIC) is not None]
    done.sort(key=lambda r: (-r[METRIC], r["name"]))
    rest = sorted((r for r in rows if r.get(METRIC) is None), key=lambda r: r["name"])
    ordered = done + rest
    best = done[0] if done else None
    keys = sorted({k for r in rows for k in r["hyperparams"]})
    head = ["trial", "seed", *keys, "val mean return", "val success", "timesteps", "status"]
    lines = [
        f"# Sweep summary (selection on `{SELECTION_SUITE}`, never `test`)",
        "",
        f"Best: `{best['name']}` ({METRIC} {best[METRIC]:.4f})" if best else "No trial finished.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in ordered:
        score = "" if r.get(METRIC) is None else f"{r[METRIC]:.4f}"
        succ = "" if r.get("val_success_rate") is None else f"{r['val_success_rate']:.1%}"
        cells = [
            r["name"] + (" (best)" if r is best else ""),
            str(r["seed"]),
            *(str(r["hyperparams"].get(k, "")) for k in keys),
            score, succ, str(r.get("timesteps") or ""), r["status"],
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    doc = {"selection_suite": SELECTION_SUITE, "metric": METRIC, "mode": "max",
           "best": None if best is None else best["name"], "trials": ordered}  # fmt: skip
    return doc, "\n".join(lines) + "\n"


def _rows(grid: Any) -> list[dict[str, Any]]:
    rows = []
    for res in grid:
        cfg = res.config or {}
        hp = {k: _value_text(v) for k, v in sorted((cfg.get("hp") or {}).items())}
        m = res.metrics or {}
        rows.append(
            {
                "name": trial_name(cfg.get("seed", -1), hp),
                "seed": cfg.get("seed"),
                "hyperparams": hp,
                "status": "error" if res.error else ("done" if METRIC in m else "unfinished"),
                "error": None if res.error is None else str(res.error).splitlines()[0][:300],
                METRIC: m.get(METRIC),
                "val_success_rate": m.get("val_success_rate"),
                "timesteps": m.get("timesteps"),
                "run_dir": m.get("run_dir"),
            }
        )
    return rows


def parse_args(argv: Sequence[str]) -> tuple[argparse.Namespace, list[str]]:
    """Sweep options, and the ``training.train`` arguments after ``--``."""
    argv = list(argv)
    cut = argv.index("--") if "--" in argv else len(argv)
    p = argparse.ArgumentParser(
        prog="python -m training.sweep",
        description="Ray Tune sweep of training.train runs, selected on val.",
        epilog="Arguments after -- go to every training.train run.",
    )
    p.add_argument("--out", required=True, help="sweep directory (trials, Tune state, summary)")
    p.add_argument("--algo", default="maskable_ppo", help="training.train --algo")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="run seeds (a grid axis)")
    p.add_argument(
        "--grid", nargs="+", action="append", metavar="KEY:VALUE", help="KEY:V1 V2 ... (grid)"
    )
    p.add_argument("--random", action="append", metavar="KEY:DIST(a,b)", help="drawn values")
    p.add_argument("--num-samples", type=int, default=1, help="draws per grid point (default 1)")
    p.add_argument("--search-seed", type=int, default=0, help="seed of the random draws")
    p.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs per trial")
    p.add_argument("--max-concurrent", type=int, default=0, help="trials at once (0: no limit)")
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="Ray to run on: default (or --ray alone) a local Ray with all CPUs; 'auto' or "
        "HOST:PORT a running cluster",
    )
    return p.parse_args(argv[:cut]), argv[cut + 1 :]


def _settings(args: argparse.Namespace, train_args: list[str]) -> dict[str, Any]:
    from training import train

    targs = train.parse_args(train_args)
    for attr, opt in _OWNED.items():
        if getattr(targs, attr) not in (None, False):
            raise ValueError(f"{opt} after -- is set by the sweep for each trial; remove it")
    if targs.eval_suite is not None:  # the sweep always evaluates and selects on val
        raise ValueError("--eval-suite after --: every trial is evaluated on val")
    if args.num_samples < 1:
        raise ValueError(f"--num-samples {args.num_samples} must be >= 1")
    if len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds {args.seeds} repeats a seed")
    resume_args = []
    for attr, opt in _RESUMABLE:
        v = getattr(targs, attr)
        if v is not None:
            resume_args += [opt, str(v)]
    flags = (("--no-progress", "no_progress"), ("--no-tensorboard", "no_tensorboard"))
    resume_args += [opt for opt, attr in flags if getattr(targs, attr)]
    return {
        "algo": args.algo,
        "seeds": list(args.seeds),
        "grid": parse_grid(args.grid),
        "random": {k: list(v) for k, v in parse_random(args.random).items()},
        "num_samples": args.num_samples,
        "search_seed": args.search_seed,
        "train_args": train_args,
        "fixed_hyperparams": list(targs.hyperparams or []),
        "resume_args": resume_args,
        "out": str(Path(args.out).resolve()),
        "cwd": os.getcwd(),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status (2 for bad arguments or an unreachable Ray)."""
    args, train_args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        settings = _settings(args, train_args)
    except ValueError as exc:
        print(f"training.sweep: {exc}", file=sys.stderr)
        return 2
    out = Path(settings["out"])
    saved = out / "sweep.json"
    if saved.is_file():
        old = json.loads(saved.read_text(encoding="utf-8"))
        if {k: v for k, v in old.items() if k != "cwd"} != {
            k: v for k, v in settings.items() if k != "cwd"
        }:
            print(
                f"training.sweep: {out} holds a sweep with other settings ({saved}); resume it "
                "with its own arguments or use another --out",
                file=sys.stderr,
            )
            return 2
    else:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(saved, settings)
    opts = distributed.RayOptions(
        address=None if args.ray in (None, "local") else args.ray, log_to_driver=True
    )
    try:
        ray = distributed.ensure_connected(opts)
    except (distributed.RayUnavailableError, distributed.RayConnectError) as exc:
        print(f"training.sweep: {exc}", file=sys.stderr)
        return 2
    del ray
    from ray import tune

    trainable = tune.with_resources(
        tune.with_parameters(run_trial, settings=settings), {"cpu": args.cpus_per_trial}
    )
    storage, name = str(out), "tune"
    if tune.Tuner.can_restore(str(out / name)):
        tuner = tune.Tuner.restore(
            str(out / name), trainable, resume_unfinished=True, resume_errored=True
        )
    else:
        rand = {k: tuple(v) for k, v in settings["random"].items()}
        space = _param_space(tune, settings["seeds"], settings["grid"], rand)
        search = tune.search.BasicVariantGenerator(random_state=settings["search_seed"])
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                metric=METRIC,
                mode="max",
                num_samples=settings["num_samples"],
                search_alg=search,
                max_concurrent_trials=args.max_concurrent or None,
            ),
            run_config=tune.RunConfig(
                name=name,
                storage_path=storage,
                failure_config=tune.FailureConfig(max_failures=2),
                verbose=1,
            ),
        )
    grid = tuner.fit()
    doc, md = summarize(_rows(grid))
    atomic_write_json(out / "summary.json", doc)
    with atomic_path(out / "summary.md") as tmp:
        tmp.write_text(md, encoding="utf-8")
    print(md)
    print(f"written: {out / 'summary.md'}, {out / 'summary.json'}")
    return 0 if doc["best"] is not None else 1


if __name__ == "__main__":
    sys.exit(main())
