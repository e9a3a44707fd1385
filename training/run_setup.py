"""The set-up every training command shares: start-up, hyperparameters, run folder, records.

:mod:`training.train`, :mod:`training.pretrain` and :mod:`training.dagger` are thin
command lines over these pieces (as rl-zoo3's ``train.py`` is over its
``ExperimentManager``):

* the common options (:func:`add_run_arguments`: ``--env``, ``--seed``, ``--log-dir``,
  ``--conf-file``, ``--hyperparams``, ``--env-kwargs``), those of the supervised fit of
  pretraining and DAgger (:func:`add_fit_arguments`) and the checked argument types
  (:func:`seed`, :func:`timesteps`, :func:`budget`);
* the process start-up (:func:`start_up`): torch's distribution argument checks off,
  one thread budget for torch and numba (:func:`attgym.threads.set_thread_budget`), the
  environments registered; the worker pool of the commands that play episodes in
  parallel (:func:`pool_map`);
* the hyperparameters of a new run (:func:`resolve`, a :class:`Hyperparams`): the YAML
  block of the env id, the command line's overrides, parsed and checked;
* the run folder (:func:`run_directory`), its records (:func:`command_line`,
  :func:`record_header`, :func:`load_record`) and the check that a rerun in the same
  folder continues a run of the same settings (:func:`resume_record`).

What each command keeps to itself: :mod:`training.exp_manager` (a training run's
``config.json``, checkpoints and ``state.json``), :mod:`training.imitation` (the
demonstrations and the fitting of pretraining and DAgger).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shlex
import signal
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from attgym.envs import ENV_ID_V1, register_envs
from attgym.io import ctrl_c_guard, load_json
from attgym.threads import set_thread_budget
from training.utils import HYPERPARAMS_DIR, prepare_hyperparams, resolve_hyperparams

__all__ = [
    "MAX_TIMESTEPS",
    "SEED_MAX",
    "Hyperparams",
    "add_fit_arguments",
    "add_run_arguments",
    "budget",
    "check_fit_arguments",
    "command_line",
    "fail",
    "load_record",
    "pool_map",
    "record_header",
    "resolve",
    "resume_record",
    "run_directory",
    "run_main",
    "seed",
    "start_up",
    "timesteps",
]

_T = TypeVar("_T")
_R = TypeVar("_R")

#: Largest run seed: SB3 seeds numpy's global generator, which takes ``0..2**32 - 1``.
SEED_MAX = 2**32 - 1

#: Largest count of timesteps (``-n``, ``--save-freq``, ``--eval-freq``).
MAX_TIMESTEPS = 10**12
_MAX_TEXT = f"{MAX_TIMESTEPS:.0e}".replace("+", "")  # "1e12"


# --------------------------------------------------------------------------- command line


def timesteps(text: str) -> int:
    """``"2e6"`` or ``"2000000"`` to an int in ``0..MAX_TIMESTEPS`` (argparse type)."""
    value = float(text)
    if not value.is_integer() or not 0 <= value <= MAX_TIMESTEPS:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a whole number in 0..{_MAX_TEXT} (timesteps)"
        )
    return int(value)


def budget(text: str) -> int:
    """``-n``: a whole number of timesteps in ``1..MAX_TIMESTEPS`` (argparse type)."""
    value = timesteps(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} timesteps: the budget must be >= 1")
    return value


def seed(text: str) -> int:
    """``--seed``: an integer in ``0..SEED_MAX`` (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"{text} is outside 0..{SEED_MAX} (2**32 - 1)")
    return value


def add_run_arguments(
    p: argparse.ArgumentParser,
    *,
    log_dir: str,
    conf_file: str,
    env_default: str | None = ENV_ID_V1,
    seed_default: int | None = 0,
) -> None:
    """Add the options every training command has.

    ``--env``, ``--seed`` (an integer in ``0..SEED_MAX``), ``--log-dir`` / ``-f``,
    ``--conf-file`` / ``-conf``, ``--hyperparams`` / ``-params`` and ``--env-kwargs``.

    Parameters
    ----------
    p : argparse.ArgumentParser
    log_dir, conf_file : str
        The default run folder and hyperparameter file, as the help shows them.
    env_default : str or None
        Default of ``--env`` (None: resolved later, ``train.py``'s resume keeps the run's).
    seed_default : int or None
        Default of ``--seed`` (None: as for ``env_default``).
    """
    env_help = f"environment id (default {ENV_ID_V1}, the scored one)"
    p.add_argument("--env", default=env_default, help=env_help)
    seed_text = f"default {0 if seed_default is None else seed_default}"
    p.add_argument(
        "--seed", type=seed, default=seed_default, help=f"run seed, 0..{SEED_MAX} ({seed_text})"
    )
    p.add_argument("--log-dir", "-f", default=None, help=f"run directory (default {log_dir})")
    p.add_argument(
        "--conf-file", "-conf", default=None, help=f"hyperparameter YAML (default {conf_file})"
    )
    p.add_argument(
        "--hyperparams",
        "-params",
        nargs="+",
        action="extend",
        default=None,
        metavar="KEY:VALUE",
        help="override hyperparameters, e.g. learning_rate:lin_1e-4 n_steps:512 "
        "'policy_kwargs:dict(net_arch=[64])' (repeated flags add up; a later key wins)",
    )
    p.add_argument(
        "--env-kwargs",
        nargs="+",
        action="extend",
        default=None,
        metavar="KEY:VALUE",
        help="override environment arguments, e.g. suite_size:1000 (the training suite; "
        "repeated flags add up)",
    )


def add_fit_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--epochs``, ``--batch-size``, ``--lr``, ``--val-fraction`` and ``--workers``."""
    p.add_argument("--epochs", type=int, default=30, help="training epochs (default 30)")
    p.add_argument("--batch-size", type=int, default=256, help="minibatch size (default 256)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    p.add_argument(
        "--val-fraction",
        type=float,
        default=0.1,
        help="last fraction of the instances held out for validation and the choice of "
        "epoch (default 0.1; 0: none, the last epoch is kept)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes playing the episodes (default os.cpu_count(), at most one per "
        "chunk of instances; 1: in this process)",
    )


def check_fit_arguments(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse fit options out of range (``p.error``: exit 2, naming the option and value)."""
    if not 0.0 <= args.val_fraction < 1.0:
        p.error(f"--val-fraction must lie in [0, 1), got {args.val_fraction}")
    for opt in ("epochs", "batch_size"):
        if getattr(args, opt) < 1:
            p.error(f"--{opt.replace('_', '-')} must be at least 1, got {getattr(args, opt)}")
    if args.workers is not None and args.workers < 1:
        p.error(f"--workers must be at least 1, got {args.workers}")
    if not args.lr > 0.0:
        p.error(f"--lr must be positive, got {args.lr}")


def run_main(prog: str, main: Callable[[], int], resume_hint: str = "") -> int:
    """Run a command's ``main`` so that a Ctrl-C ends it, with exit status 130.

    The Ctrl-C guard (:func:`attgym.io.ctrl_c_guard`) delivers an interrupt that lands in
    numba's boxing of a compiled result (which would otherwise lose it and run on); the
    interrupt then ends the command with one line, ``prog: interrupted`` and the
    ``resume_hint``, instead of a traceback.
    """
    with ctrl_c_guard():
        try:
            return int(main())
        except KeyboardInterrupt:
            hint = f"; {resume_hint}" if resume_hint else ""
            print(f"{prog}: interrupted{hint}", file=sys.stderr, flush=True)
            return 130


def fail(msg: str) -> SystemExit:
    """The exit of a command whose settings or run folder are refused (``error: msg``)."""
    return SystemExit(f"error: {msg}")


# --------------------------------------------------------------------------- start-up


def start_up(torch_threads: int = 1) -> dict[str, int]:
    """Prepare the process for a training command.

    Switches off the argument checks of ``torch.distributions`` (about 10% of a
    MaskablePPO step), sets the thread budget of torch and numba and registers the
    attgym environments with Gymnasium.

    Parameters
    ----------
    torch_threads : int
        Torch's intra-op threads, ``1..cores`` (numba keeps every core it was started
        with).

    Returns
    -------
    dict
        The budget in force (:func:`attgym.threads.set_thread_budget`).
    """
    from torch.distributions import Distribution

    Distribution.set_default_validate_args(False)
    budget_in_force = set_thread_budget(int(torch_threads))
    register_envs()
    return budget_in_force


def pool_map(fn: Callable[[_T], _R], tasks: Sequence[_T], workers: int) -> Iterator[_R]:
    """``fn`` of each task, in order: in this process (``workers <= 1``) or in a pool.

    The pool has ``min(workers, len(tasks))`` processes; ``fn`` and the tasks must pickle.
    """
    n = max(1, min(workers, len(tasks)))
    if n <= 1:
        yield from map(fn, tasks)
        return
    with multiprocessing.Pool(n, initializer=_ignore_ctrl_c) as pool:
        yield from pool.imap(fn, tasks)


def _ignore_ctrl_c() -> None:
    """A pool worker leaves a Ctrl-C to its parent, which ends the pool (no tracebacks)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------- hyperparameters


@dataclass(frozen=True)
class Hyperparams:
    """The hyperparameters of a new run, resolved from the YAML file and the command line.

    Attributes
    ----------
    algo, env_id : str
    conf_file : str
        The file read (``training/hyperparams/<algo>.yml`` by default).
    raw : dict
        The env id's block with the overrides applied (stored in the run's record).
    overrides, env_overrides : dict
        The parsed ``--hyperparams`` and ``--env-kwargs``.
    algo_kwargs, settings : dict
        :func:`training.utils.prepare_hyperparams` of ``raw``: the algorithm's keyword
        arguments, and ``n_envs``, ``n_timesteps``, ``policy``, ``env_kwargs``,
        ``normalize``, ``env_wrapper``.
    """

    algo: str
    env_id: str
    conf_file: str
    raw: dict[str, Any]
    overrides: dict[str, Any]
    env_overrides: dict[str, Any]
    algo_kwargs: dict[str, Any]
    settings: dict[str, Any]


def resolve(
    algo: str,
    env_id: str,
    args: argparse.Namespace,
    *,
    updates: Mapping[str, Any] | None = None,
) -> Hyperparams:
    """The hyperparameters of a new run: the YAML block, the overrides, parsed.

    Parameters
    ----------
    algo : str
        Selects ``training/hyperparams/<algo>.yml`` unless ``args.conf_file``.
    env_id : str
        The block of the file.
    args : argparse.Namespace
        With ``conf_file``, ``hyperparams`` and ``env_kwargs`` (:func:`add_run_arguments`).
    updates : mapping, optional
        Entries set in the block after the overrides (``train.py``'s ``--n-envs`` and
        ``-n``), None values skipped.

    Returns
    -------
    Hyperparams

    Raises
    ------
    FileNotFoundError, KeyError, ValueError
        For a missing file or env id, or an entry that does not parse.
    """
    raw, overrides, env_over = resolve_hyperparams(
        algo, env_id, args.conf_file, args.hyperparams, args.env_kwargs
    )
    raw.update({k: v for k, v in (updates or {}).items() if v is not None})
    algo_kwargs, settings = prepare_hyperparams(raw)
    return Hyperparams(
        algo=algo,
        env_id=env_id,
        conf_file=str(args.conf_file or HYPERPARAMS_DIR / f"{algo}.yml"),
        raw=raw,
        overrides=overrides,
        env_overrides=env_over,
        algo_kwargs=algo_kwargs,
        settings=settings,
    )


# --------------------------------------------------------------------------- run folder, records


def run_directory(log_dir: str | None, default: str, *, create: bool = True) -> Path:
    """The run folder: ``--log-dir``, else ``default`` (relative to the working folder).

    Parameters
    ----------
    log_dir : str or None
        ``--log-dir``.
    default : str
        E.g. ``runs/pretrain_0``.
    create : bool
        Create it (and its parents) if missing.
    """
    path = Path(log_dir or default)
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path


def command_line(module: str, argv: Sequence[str]) -> str:
    """The command that ran, ``python -m <module> <argv>``, quoted for a POSIX shell."""
    return " ".join(shlex.quote(a) for a in ["python", "-m", module, *argv])


def record_header(module: str, argv: Sequence[str], **fields: Any) -> dict[str, Any]:
    """How every run record starts: ``command``, ``argv``, then ``fields``, then ``cwd``."""
    return {"command": command_line(module, argv), "argv": list(argv), **fields, "cwd": os.getcwd()}


def load_record(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``; None if there is no such file.

    Raises
    ------
    SystemExit
        If the file is not a JSON object (a key given twice included), naming it.
    """
    if not path.is_file():
        return None
    try:
        obj = load_json(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise fail(
            f"{path} is not valid JSON ({exc}); move it away or use another --log-dir"
        ) from None
    if not isinstance(obj, dict):
        raise fail(f"{path} must hold a JSON object, not {type(obj).__name__}")
    return obj


def resume_record(
    path: Path, settings: Mapping[str, Any], *, field: str = "settings"
) -> dict[str, Any] | None:
    """The record of an earlier session of this run, whose ``field`` must equal ``settings``.

    Parameters
    ----------
    path : pathlib.Path
        The record in the run folder (``dagger.json``).
    settings : mapping
        What defines the run (JSON-able); compared as JSON.
    field : str
        Where the record keeps them.

    Returns
    -------
    dict or None
        The record to continue, or None when the folder holds no record (a new run).

    Raises
    ------
    SystemExit
        If the record was written with other settings; the message names the keys that
        differ.
    """
    old = load_record(path)
    if old is None:
        return None
    now = json.loads(json.dumps(dict(settings)))
    before = old.get(field)
    if before != now:
        b = before if isinstance(before, dict) else {}
        keys = sorted(k for k in set(b) | set(now) if b.get(k) != now.get(k)) or [field]
        raise fail(
            f"{path} was written with other settings (differing: {', '.join(keys)}); use "
            "another --log-dir or delete it"
        )
    return old
