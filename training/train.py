"""Train agents on ``attgym/ConstrainedSlew-v1`` with Stable-Baselines3 (rl-zoo3 conventions).

Run from the repository root::

    python -m training.train --algo maskable_ppo --seed 0
    python -m training.train --algo maskable_ppo --seed 0 --resume   # continue a run

Algorithms: ``maskable_ppo`` (sb3-contrib MaskablePPO, the main agent: invalid actions
are masked in training and in evaluation) and the ablations ``ppo`` and ``dqn``, which
train without masks on the penalised no-op variant of the environment
(``invalid_action="noop"``, set in their hyperparameter files).

Hyperparameters come from ``training/hyperparams/<algo>.yml``, keyed by env id as in
rl-zoo3 (``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs`` as a string such as
``"dict(net_arch=[256, 256])"``, ``normalize``, ``env_kwargs`` and the algorithm's own
arguments; ``lin_<x>`` is a linear schedule from ``x`` to 0 for ``learning_rate`` and
``clip_range``); ``--hyperparams key:value`` and ``--env-kwargs key:value`` override
entries.

A run directory (``--log-dir``, default ``runs/<algo>_<seed>``) holds:

=========================  ==================================================================
File                       Content
=========================  ==================================================================
``config.json``            resolved settings of the run (written once, read by ``--resume``)
``latest.zip``             checkpoint: the SB3 model (weights, optimiser, counters)
``replay_buffer.pkl``      checkpoint, DQN only: the replay buffer
``vecnormalize.pkl``       checkpoint, with ``normalize`` only: observation statistics
``state.json``             checkpoint: ``num_timesteps``, budget, seed, RNG states, SHA-256
                           of the checkpoint files, wall time, best evaluation so far
``best_model.zip``         model with the best mean evaluation reward (+ ``best_policy.npz``)
``final_model.zip``        model at the end of training
``policy.npz``             the final policy, weights only (:mod:`training.export`)
``run.json``               command line, seed, versions, env, timesteps, wall time, final
                           evaluation (per instance, with masks, by the exported policy)
``evaluations.jsonl``      one line per evaluation during training (learning curve)
``eval/evaluations.npz``   the same, in SB3's ``EvalCallback`` format
``monitor/``               ``Monitor`` CSV logs of the training environments
``tb/``                    TensorBoard logs
=========================  ==================================================================

Checkpoints are written every ``--save-freq`` timesteps, at the start of a rollout (PPO:
after the update of the previous one, so no collected data is lost; DQN: after the
gradient steps of the previous ``train_freq`` block), and at the end. All files are
written atomically and committed together (``state.json`` last, with the SHA-256 of the
others, checked on resume). ``--resume`` reloads the model (and the replay buffer, and the
normalisation statistics), restores the RNG states of Python, numpy, torch and the action
space, and continues with ``reset_num_timesteps=False`` towards the same total budget
(or a new ``--n-timesteps``): an interrupted and resumed run ends at the same
``num_timesteps`` as an uninterrupted one. It is not bit-identical to an uninterrupted
run: the episodes in flight at the checkpoint are dropped (the environments are reset,
with a seed derived from the run seed and the checkpoint's step), which SB3 cannot save.
Resuming the same checkpoint twice with ``--vec dummy`` gives identical runs.

``--init-from PATH`` starts a new MaskablePPO run from the policy weights of a ``.zip``
written by :mod:`training.pretrain` (behaviour cloning of effort A*): only the policy's
parameters (``policy.pth``) are read, with ``torch.load(weights_only=True)``, after a check
of the observation / action spaces and of every tensor's shape; the optimiser, counters
and schedules are the new run's. The file's path and SHA-256 are recorded in
``config.json`` and ``run.json``; ``--resume`` of such a run reloads its checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from training import callbacks, evaluation, exp_manager, run_setup, utils
from training.exp_manager import _Session
from training.run_setup import MAX_TIMESTEPS, SEED_MAX
from training.utils import ALGOS

__all__ = ["MAX_TIMESTEPS", "SEED_MAX", "main", "parse_args"]

#: Where the names of the former single-module ``training.train`` live now (rl-zoo3's
#: layout): the run, the callbacks, the evaluation, and the hyperparameters, models and
#: RNG state. ``training.train.X`` still finds each of them (:func:`__getattr__`).
_MOVED = (exp_manager, callbacks, evaluation, utils)


def __getattr__(name: str) -> Any:
    for mod in _MOVED:
        if hasattr(mod, name):
            return getattr(mod, name)
    if name in ("_sha256", "_now"):  # attgym.io's, now
        from attgym import io

        return io.sha256_file if name == "_sha256" else io.utc_now
    raise AttributeError(f"module 'training.train' has no attribute {name!r}")


# --------------------------------------------------------------------------- CLI

_MAX_TEXT = f"{MAX_TIMESTEPS:.0e}".replace("+", "")  # "1e12"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse and check the command line (see ``python -m training.train --help``).

    A seed or a budget outside its range ends the program here (exit 2, one line),
    before anything is created on disk.
    """
    p = argparse.ArgumentParser(
        prog="python -m training.train",
        description="Train MaskablePPO (or the PPO / DQN ablations) on attgym/ConstrainedSlew-v1.",
    )
    p.add_argument(
        "--algo",
        choices=sorted(ALGOS),
        default=None,
        help="algorithm (default maskable_ppo; on --resume the run's)",
    )
    run_setup.add_run_arguments(
        p,
        log_dir="runs/<algo>_<seed>",
        conf_file="training/hyperparams/<algo>.yml",
        env_default=None,
        seed_default=None,
    )
    p.add_argument(
        "-n",
        "--n-timesteps",
        type=run_setup.budget,
        default=None,
        help=f"total timesteps, 1..{_MAX_TEXT} (default: the hyperparameter file's; "
        "on --resume the run's budget); on-policy runs round up to whole rollouts",
    )
    p.add_argument("--n-envs", type=int, default=None, help="parallel environments")
    p.add_argument(
        "--vec",
        choices=("auto", "batched", "subproc", "dummy"),
        default="auto",
        help="vectorised env: batched (attgym's batched environment: all envs in one "
        "compiled, threaded call), SubprocVecEnv or DummyVecEnv (one process); auto "
        "(default): batched unless an env_wrapper needs single environments, then subproc",
    )
    p.add_argument(
        "--save-freq",
        type=run_setup.timesteps,
        default=None,
        help="checkpoint every this many timesteps (0: only at the end; default 50000, on "
        "--resume the run's)",
    )
    p.add_argument(
        "--eval-freq",
        type=run_setup.timesteps,
        default=None,
        help="evaluate every this many timesteps (0: never during training; default 25000, "
        "on --resume the run's)",
    )
    p.add_argument(
        "--eval-suite",
        default=None,
        help="evaluation and selection instances: val (default: held-out instances of the "
        "training distribution), train or paper; test and hard only with --final-score",
    )
    p.add_argument(
        "--final-score",
        action="store_true",
        help="allow --eval-suite test or hard: the run's evaluations are a final score, and "
        "no best model is selected on them (score a trained policy on test with "
        "'attgym evaluate', timed beside A*)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help="evaluation instances, each once (default: the suite's size; val 100)",
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --log-dir")
    p.add_argument(
        "--init-from",
        default=None,
        metavar="PATH",
        help="new maskable_ppo run only: start from the policy weights of a model .zip "
        "written by training.pretrain (only its policy parameters are read, without "
        "unpickling; spaces and network shapes must match)",
    )
    p.add_argument(
        "--lagrangian",
        nargs="*",
        default=None,
        metavar="KEY:VALUE",
        help="train on r - lambda * constraint_cost with lambda learned by dual ascent "
        "(training.lagrangian; one multiplier for the batched environment), after the "
        "YAML's env_wrapper; optional lam (initial, default 0.1), lr (dual step a finished "
        "episode, default 0.05), cost_limit (deg, default 0), e.g. --lagrangian lam:1 lr:0.01",
    )
    p.add_argument("--device", default="cpu", help="torch device (default cpu)")
    p.add_argument(
        "--torch-threads",
        type=int,
        default=None,
        help="torch intra-op threads (default 1; keep it fixed across resumes)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    p.add_argument("-v", "--verbose", type=int, default=1, help="SB3 verbosity (0, 1, 2)")
    args = p.parse_args(argv)
    check_eval_suite(p, args.eval_suite, args.final_score)
    return args


#: Suites of the final score: never evaluated or selected on during training.
SCORE_SUITES = ("test", "hard")


def check_eval_suite(p: argparse.ArgumentParser, suite: str | None, final_score: bool) -> None:
    """Refuse a scoring suite as the evaluation suite unless the run is a final score."""
    if suite is None:
        return
    base = suite.rpartition("-v")[0] if "-v" in suite else suite
    if base in SCORE_SUITES and not final_score:
        p.error(
            f"--eval-suite {suite}: {base} is for the final score, never for evaluation or "
            "selection during training; evaluate on val (the default) and score the "
            "trained policy with 'attgym evaluate', or pass --final-score"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (130 when interrupted).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    session = _Session(args, argv)  # its build() starts the process up (run_setup.start_up)
    try:
        session.build()
        done = session.learn()
        if not done:
            return 130
        session.finish(argv)
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
