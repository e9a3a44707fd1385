"""One training run (the rl-zoo3 ``exp_manager`` of :mod:`training.train`).

A new run resolves its settings into ``config.json``; a resumed one checks them against
the command line and reloads the checkpoint; :class:`_Session` builds the environments,
the model and the callbacks, learns, checkpoints and writes the final records. The
set-up it shares with the other training commands (start-up and thread budget,
hyperparameters, run folder, records) is :mod:`training.run_setup`'s.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from attgym.envs import ENV_ID_V1
from attgym.io import (
    AtomicGroup,
    atomic_path,
    atomic_write_json,
    ctrl_c_guard,
    sha256_file,
    utc_now,
)
from attgym.scenarios.suites import SUITES
from training import run_setup
from training.callbacks import (
    AfterEvalCallback,
    CheckpointCallback,
    SaveBestCallback,
    TqdmCallback,
)
from training.envs import make_env
from training.evaluation import (
    EvalSpec,
    evaluate_npz,
)
from training.export import export_npz, package_versions
from training.utils import (
    ALGOS,
    CHECKPOINT_POLICIES,
    CHECKPOINT_VERSION,
    CONFIG,
    DEFAULT_EVAL_FREQ,
    DEFAULT_EVAL_SUITE,
    DEFAULT_SAVE_FREQ,
    EVALS,
    FINAL,
    LATEST,
    POLICY,
    REPLAY,
    RUN,
    STATE,
    VECNORM,
    _derived_seed,
    _restore_rng,
    _rng_state,
    build_model,
    load_policy_weights,
    parse_key_values,
    prepare_hyperparams,
)

_fail = run_setup.fail


def _new_config(args: argparse.Namespace, argv: Sequence[str]) -> dict[str, Any]:
    algo = args.algo or "maskable_ppo"
    env_id = args.env or ENV_ID_V1
    updates: dict[str, Any] = {"n_envs": args.n_envs, "n_timesteps": args.n_timesteps}
    hp = run_setup.resolve(algo, env_id, args, updates=updates)
    if args.lagrangian is not None:  # the YAML's wrappers, then the Lagrangian penalty
        try:
            dual = parse_key_values(args.lagrangian, "--lagrangian")
        except ValueError as exc:
            raise _fail(str(exc)) from None
        unknown = sorted(set(dual) - {"lam", "lr", "cost_limit"})
        if unknown:
            raise _fail(f"--lagrangian: unknown {unknown}; use lam, lr and cost_limit")
        chain = [{name: dict(kw)} for name, kw in hp.settings["env_wrapper"]]
        updates["env_wrapper"] = [*chain, {LAGRANGIAN_WRAPPER: dual}]
        hp = run_setup.resolve(algo, env_id, args, updates=updates)
    settings = hp.settings
    init_from = _init_from(args.init_from, algo, settings)
    train_size = int(settings["env_kwargs"].get("suite_size") or SUITES["train"].default_size)
    suite = args.eval_suite or DEFAULT_EVAL_SUITE
    spec = EvalSpec(suite, args.eval_episodes, train_size)
    return {
        "algo": algo,
        "env_id": env_id,
        "seed": 0 if args.seed is None else int(args.seed),
        "hyperparams": hp.raw,
        "conf_file": hp.conf_file,
        "overrides": {"hyperparams": hp.overrides, "env_kwargs": hp.env_overrides},
        "init_from": init_from,
        "n_envs": settings["n_envs"],
        "total_timesteps": settings["n_timesteps"],
        "env_kwargs": settings["env_kwargs"],
        "eval": spec.to_json() | {"suite_arg": suite, "final_score": bool(args.final_score)},
        "eval_env_kwargs": spec.env_kwargs(settings["env_kwargs"]),
        "torch_threads": 1 if args.torch_threads is None else int(args.torch_threads),
        "save_freq": DEFAULT_SAVE_FREQ if args.save_freq is None else int(args.save_freq),
        "eval_freq": DEFAULT_EVAL_FREQ if args.eval_freq is None else int(args.eval_freq),
        "created": utc_now(),
        "argv": list(argv),
    }


def _init_from(path: str | None, algo: str, settings: Mapping[str, Any]) -> dict[str, str] | None:
    """``config.json`` record of ``--init-from``: absolute path and SHA-256 (checked early)."""
    if path is None:
        return None
    if algo != "maskable_ppo":
        raise _fail(f"--init-from supports --algo maskable_ppo only, not {algo}")
    if settings["normalize"] is not None:
        raise _fail(
            "--init-from with normalize: the pretrained policy was trained on raw "
            "observations; set normalize: false"
        )
    p = Path(path).resolve()
    if not p.is_file():
        raise _fail(f"--init-from: {p} does not exist")
    return {"path": str(p), "sha256": sha256_file(p)}


def _check_resume_args(args: argparse.Namespace, config: Mapping[str, Any]) -> None:
    if args.init_from is not None:
        raise _fail(
            "--init-from starts a new run and cannot be combined with --resume (the "
            "checkpoint already holds the run's weights)"
        )
    for opt, key, value in (
        ("--algo", "algo", args.algo),
        ("--env", "env_id", args.env),
        ("--seed", "seed", args.seed),
        ("--n-envs", "n_envs", args.n_envs),
    ):
        if value is not None and value != config[key]:
            raise _fail(
                f"{opt} {value} differs from the run's {config[key]!r}; a resumed run keeps "
                "its settings (start a new run in another --log-dir instead)"
            )
    for opt, value in (
        ("--hyperparams", args.hyperparams),
        ("--env-kwargs", args.env_kwargs),
        ("--conf-file", args.conf_file),
        ("--eval-episodes", args.eval_episodes),
        ("--lagrangian", args.lagrangian),
    ):
        if value is not None:
            raise _fail(f"{opt} cannot change on --resume (the run's config.json is used)")
    if args.eval_suite is not None and args.eval_suite != config["eval"]["suite_arg"]:
        raise _fail("--eval-suite cannot change on --resume")


def _load_state(run_dir: Path, algo: str) -> dict[str, Any] | None:
    """The run's checkpoint state, checked; ``None`` before its first checkpoint."""
    path = run_dir / STATE
    if not path.exists():
        return None  # stopped before its first checkpoint: it starts again from step 0
    state = json.loads(path.read_text(encoding="utf-8"))
    if state.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise _fail(f"{path}: unsupported checkpoint version {state.get('checkpoint_version')}")
    for name, digest in state["files"].items():
        f = run_dir / name
        if not f.exists() or sha256_file(f) != digest:
            raise _fail(
                f"checkpoint file {f} is missing or does not match {STATE} (a crash while "
                "committing a checkpoint?); the checkpoint is inconsistent"
            )
    if state["algo"] != algo:
        raise _fail(f"{path} is a {state['algo']} checkpoint, config.json says {algo}")
    return state


_VEC_KINDS = {"BatchedVecEnv": "batched", "SubprocVecEnv": "subproc", "DummyVecEnv": "dummy"}

#: env_wrapper entries the batched environment applies for the whole batch.
VECTORISED_WRAPPERS = frozenset(
    {"training.shaping.ProgressShaping", "training.lagrangian.LagrangianPenalty"}
)

#: The wrapper applied with ``--lagrangian`` (batched: :class:`VecLagrangianPenalty`).
LAGRANGIAN_WRAPPER = "training.lagrangian.LagrangianPenalty"


def resolve_vec(vec: str, wrappers: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """``--vec``: ``auto`` is ``batched`` unless a wrapper needs single envs (``subproc``)."""
    if vec != "auto":
        return vec
    return "batched" if all(name in VECTORISED_WRAPPERS for name, _ in wrappers) else "subproc"


def _make_vec(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    vec: str,
    monitor_dir: Path | None,
    append: bool,
    wrappers: Sequence[tuple[str, Mapping[str, Any]]] = (),
) -> VecEnv:
    fns = [
        functools.partial(
            make_env,
            env_id,
            dict(env_kwargs),
            None if monitor_dir is None else monitor_dir / f"train_{i}.monitor.csv",
            None,
            append,
            list(wrappers),
        )
        for i in range(n_envs)
    ]
    vec = resolve_vec(vec, wrappers)
    if vec == "batched":
        other = [name for name, _ in wrappers if name not in VECTORISED_WRAPPERS]
        if other:
            raise ValueError(
                f"--vec batched steps the environments in one compiled call and cannot apply "
                f"the per-environment env_wrapper {', '.join(other)} (it applies "
                f"{', '.join(sorted(VECTORISED_WRAPPERS))} for the batch); pass --vec dummy or "
                "--vec subproc, or train without it (-params env_wrapper:null)"
            )
        from stable_baselines3.common.vec_env import VecMonitor

        from training.batched import BatchedVecEnv
        from training.lagrangian import VecLagrangianPenalty
        from training.shaping import VecProgressShaping

        batch_wrappers: dict[str, Callable[..., VecEnv]] = {
            "training.shaping.ProgressShaping": VecProgressShaping,
            LAGRANGIAN_WRAPPER: VecLagrangianPenalty,
        }

        batched = BatchedVecEnv(env_id, env_kwargs, n_envs)
        batched.prepare_instances()  # set up the training suite once: no stalls, flat memory
        venv: VecEnv = batched
        if monitor_dir is None:
            venv = VecMonitor(venv, info_keywords=("is_success",))
        else:
            monitor_dir.mkdir(parents=True, exist_ok=True)
            name = "train_batched.monitor.csv"
            k = 1
            while append and (monitor_dir / name).exists():  # a resumed run: a new file
                k += 1
                name = f"train_batched_{k}.monitor.csv"
            venv = VecMonitor(venv, str(monitor_dir / name), info_keywords=("is_success",))
        for name, kwargs in wrappers:  # outside the monitor, as the single envs' wrappers
            venv = batch_wrappers[name](venv, **kwargs)
        return venv
    if vec == "subproc" and n_envs > 1:
        sub = SubprocVecEnv(fns)
        sub.env_method("prepare_instances")  # each worker process has its own cache
        return sub
    dummy = DummyVecEnv(fns)
    dummy.envs[0].unwrapped.prepare_instances()  # the envs of one process share the cache
    return dummy


def _export_fn(config: Mapping[str, Any]) -> Callable[[BaseAlgorithm, Path], None]:
    def export(model: BaseAlgorithm, path: Path) -> None:
        export_npz(
            model,
            path,
            env_id=config["env_id"],
            env_kwargs=config["env_kwargs"],
            algo=config["algo"],
            meta={"seed": config["seed"], "run_created": config["created"]},
            vec_normalize=model.get_vec_normalize_env(),
        )

    return export


class _Session:
    """One training session of a run: env, model, callbacks, checkpointing."""

    def __init__(self, args: argparse.Namespace, argv: Sequence[str]) -> None:
        self.t_start = time.time()
        self.args = args
        algo0 = args.algo or "maskable_ppo"
        seed0 = 0 if args.seed is None else args.seed
        self.run_dir = run_setup.run_directory(args.log_dir, f"runs/{algo0}_{seed0}", create=False)
        cfg_path = self.run_dir / CONFIG
        self.state: dict[str, Any] | None = None
        if args.resume:
            config = run_setup.load_record(cfg_path)
            if config is None:
                raise _fail(f"--resume: {cfg_path} not found (no run in {self.run_dir})")
            self.config = config
            _check_resume_args(args, self.config)
            self.state = _load_state(self.run_dir, self.config["algo"])
        else:
            if cfg_path.exists():
                raise _fail(
                    f"{self.run_dir} already holds a run; pass --resume to continue it "
                    "or choose another --log-dir"
                )
            self.config = _new_config(args, argv)
            self.run_dir.mkdir(parents=True, exist_ok=True)
            # config.json is written by build(), once the model (and --init-from) is ready.
        cfg = self.config
        self.algo: str = cfg["algo"]
        self.seed: int = cfg["seed"]
        self.budget = int(
            args.n_timesteps
            if args.n_timesteps is not None
            else (self.state or cfg)["total_timesteps"]
        )
        self.algo_kwargs, self.settings = prepare_hyperparams(cfg["hyperparams"])
        self.wall_before = float(self.state["wall_time_s"]) if self.state else 0.0
        self.sessions = int(self.state["sessions"]) + 1 if self.state else 1
        self.best_mean_reward = (self.state or {}).get("eval", {}).get("best_mean_reward")
        self.eval_cb: EvalCallback | None = None
        self.save_freq = int(cfg["save_freq"] if args.save_freq is None else args.save_freq)
        self.eval_freq = int(cfg["eval_freq"] if args.eval_freq is None else args.eval_freq)

    # -- set-up ----------------------------------------------------------------------------
    def build(self) -> None:
        cfg, args = self.config, self.args
        run_setup.start_up(int(args.torch_threads or cfg["torch_threads"]))
        resumed = self.state is not None
        venv = _make_vec(
            cfg["env_id"],
            cfg["env_kwargs"],
            cfg["n_envs"],
            args.vec,
            self.run_dir / "monitor",
            append=resumed,
            wrappers=self.settings["env_wrapper"],
        )
        #: The vectorised env used (``--vec auto`` resolved), for the state file.
        self.vec_kind = _VEC_KINDS.get(type(venv.unwrapped).__name__, self.args.vec)
        norm = self.settings["normalize"]
        if norm is not None:
            if resumed:
                venv = VecNormalize.load(str(self.run_dir / VECNORM), venv)
                venv.training = True
            else:
                venv = VecNormalize(venv, **norm)
        self.venv = venv
        tb = None if args.no_tensorboard else str(self.run_dir / "tb")
        if resumed:
            assert self.state is not None
            model = ALGOS[self.algo].load(
                self.run_dir / LATEST,
                env=venv,
                device=args.device,
                tensorboard_log=tb,
                verbose=args.verbose,
            )
            if isinstance(model, OffPolicyAlgorithm):
                model.load_replay_buffer(self.run_dir / REPLAY)
            if model.num_timesteps != self.state["num_timesteps"]:
                raise _fail("latest.zip and state.json disagree on num_timesteps")
            _restore_rng(self.state["rng"], model)
            venv.seed(_derived_seed(self.seed, model.num_timesteps))
        else:
            venv.seed(self.seed)
            model = build_model(
                self.algo,
                venv,
                self.settings["policy"],
                self.algo_kwargs,
                seed=self.seed,
                device=args.device,
                tensorboard_log=tb,
                verbose=args.verbose,
                env_kwargs=self.settings["env_kwargs"],
            )
            self._init_weights(model)
            atomic_write_json(self.run_dir / CONFIG, cfg)
        self.model = model

    def _init_weights(self, model: BaseAlgorithm) -> None:
        """Load ``--init-from`` (new runs only); its SHA-256 must be the recorded one."""
        init = self.config.get("init_from")
        if not init:
            return
        try:
            digest = load_policy_weights(model, init["path"])
        except (OSError, ValueError) as e:
            raise _fail(f"--init-from: {e}") from e
        if digest != init["sha256"]:
            raise _fail(f"--init-from: {init['path']} changed while the run was starting")

    def _eval_callback(self) -> EvalCallback | None:
        freq = self.eval_freq
        if freq <= 0:
            return None
        cfg = self.config
        spec = cfg["eval"]
        lo, hi = spec["indices"]
        eval_env: VecEnv = DummyVecEnv(
            [
                functools.partial(
                    make_env, cfg["env_id"], cfg["eval_env_kwargs"], None, list(range(lo, hi))
                )
            ]
        )
        if self.settings["normalize"] is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
        n_envs = self.model.n_envs
        kwargs: dict[str, Any] = {
            "n_eval_episodes": hi - lo,
            "eval_freq": max(freq // n_envs, 1),
            "log_path": str(self.run_dir / "eval"),
            "best_model_save_path": None,
            "deterministic": True,
            "verbose": self.args.verbose,
            "warn": False,
            # a final-score run (test or hard) selects nothing on its evaluations
            "callback_on_new_best": None
            if spec.get("final_score")
            else SaveBestCallback(self.run_dir, _export_fn(cfg)),
            "callback_after_eval": AfterEvalCallback(
                self.run_dir / EVALS,
                self.t_start,
                self.wall_before,
                _export_fn(cfg),
                self.run_dir / CHECKPOINT_POLICIES,
            ),
        }
        cb: EvalCallback
        if self.algo == "maskable_ppo":
            cb = MaskableEvalCallback(eval_env, use_masking=True, **kwargs)
        else:
            cb = EvalCallback(eval_env, **kwargs)
        # Evaluate on the same timestep grid after a resume, keep the best so far.
        cb.n_calls = self.model.num_timesteps // n_envs
        if self.best_mean_reward is not None:
            cb.best_mean_reward = float(self.best_mean_reward)
        old = self.run_dir / "eval" / "evaluations.npz"
        if self.state is not None and old.exists():
            with np.load(old) as f:
                keep = f["timesteps"] <= self.model.num_timesteps
                cb.evaluations_timesteps = f["timesteps"][keep].tolist()
                cb.evaluations_results = f["results"][keep].tolist()
                cb.evaluations_length = f["ep_lengths"][keep].tolist()
                if "successes" in f.files:
                    cb.evaluations_successes = f["successes"][keep].tolist()
        return cb

    # -- checkpoints -----------------------------------------------------------------------
    def wall_time(self) -> float:
        return self.wall_before + time.time() - self.t_start

    def save_checkpoint(self) -> None:
        """Commit ``latest.zip`` (+ replay buffer, + VecNormalize) and then ``state.json``."""
        model, run_dir = self.model, self.run_dir
        files: dict[str, str] = {}
        with AtomicGroup() as group:
            if isinstance(model, OffPolicyAlgorithm):
                tmp = group.stage(run_dir / REPLAY)
                model.save_replay_buffer(tmp)
                files[REPLAY] = sha256_file(tmp)
            vn = model.get_vec_normalize_env()
            if vn is not None:
                tmp = group.stage(run_dir / VECNORM)
                vn.save(str(tmp))
                files[VECNORM] = sha256_file(tmp)
            tmp = group.stage(run_dir / LATEST)
            model.save(tmp)
            files[LATEST] = sha256_file(tmp)
            best = self.best_mean_reward
            if self.eval_cb is not None and math.isfinite(self.eval_cb.best_mean_reward):
                best = float(self.eval_cb.best_mean_reward)
            state = {
                "checkpoint_version": CHECKPOINT_VERSION,
                "algo": self.algo,
                "env_id": self.config["env_id"],
                "seed": self.seed,
                "num_timesteps": int(model.num_timesteps),
                "total_timesteps": self.budget,
                "episodes": int(model._episode_num),
                "wall_time_s": self.wall_time(),
                "sessions": self.sessions,
                "saved_at": utc_now(),
                "files": files,
                "eval": {"best_mean_reward": best},
                "rng": _rng_state(model),
                "versions": package_versions(),
            }
            group.stage(run_dir / STATE).write_text(json.dumps(state), encoding="utf-8")
        self.state = state

    # -- run -------------------------------------------------------------------------------
    def learn(self) -> bool:
        """Train up to the budget; ``False`` if interrupted (Ctrl-C)."""
        model = self.model
        callbacks: list[BaseCallback] = [CheckpointCallback(self.save_freq, self.save_checkpoint)]
        self.eval_cb = self._eval_callback()
        if self.eval_cb is not None:
            callbacks.append(self.eval_cb)
        sb3_bar = False
        if not self.args.no_progress:
            if importlib.util.find_spec("rich") and importlib.util.find_spec("tqdm"):
                sb3_bar = True
            else:
                callbacks.append(TqdmCallback())
        remaining = self.budget - model.num_timesteps
        if remaining <= 0:
            print(f"{self.run_dir}: already at {model.num_timesteps} >= {self.budget} timesteps")
            return True
        # An eval env is always a DummyVecEnv; SB3 warns when the training env is not.
        warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
        try:
            with ctrl_c_guard():  # numba would lose a Ctrl-C
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList(callbacks),
                    reset_num_timesteps=self.state is None,
                    tb_log_name="run",
                    progress_bar=sb3_bar,
                )
        except KeyboardInterrupt:
            where = (
                f"the last checkpoint is at {self.state['num_timesteps']} timesteps"
                if self.state
                else "before the first checkpoint (a resume starts again from step 0)"
            )
            print(
                f"\ninterrupted at {model.num_timesteps} timesteps, {where}. Continue with: "
                + run_setup.command_line(
                    "training.train", ["--log-dir", str(self.run_dir), "--resume"]
                ),
                file=sys.stderr,
            )
            return False
        return True

    def finish(self, argv: Sequence[str]) -> dict[str, Any]:
        """Final checkpoint, final model, ``policy.npz``, final evaluation, ``run.json``."""
        model, cfg, run_dir = self.model, self.config, self.run_dir
        self.save_checkpoint()
        with atomic_path(run_dir / FINAL) as tmp:
            model.save(tmp)
        _export_fn(cfg)(model, run_dir / POLICY)
        lo, hi = cfg["eval"]["indices"]
        final = evaluate_npz(
            run_dir / POLICY, cfg["env_id"], cfg["eval_env_kwargs"], range(lo, hi), use_masks=True
        )
        atomic_write_json(run_dir / "final_eval.json", final)
        s = final["summary"]
        print(
            f"final evaluation on {cfg['eval']['suite']} ({s['n_episodes']} instances, masks): "
            f"success {s['success_rate']:.1%}, mean return {s['mean_return']:.4f}, "
            f"median cost/direct {s['median_cost_over_direct']}"
        )
        state = self.state or {}
        record = run_setup.record_header("training.train", argv, first_command=cfg["argv"])
        record.update(
            {
                "algo": self.algo,
                "seed": self.seed,
                "env_id": cfg["env_id"],
                "env_kwargs": cfg["env_kwargs"],
                "eval": cfg["eval"],
                "eval_env_kwargs": cfg["eval_env_kwargs"],
                "hyperparams": cfg["hyperparams"],
                "init_from": cfg.get("init_from"),
                "n_envs": cfg["n_envs"],
                "vec": self.vec_kind,
                "torch_threads": torch.get_num_threads(),
                "total_timesteps": self.budget,
                "num_timesteps": int(model.num_timesteps),
                "episodes": int(model._episode_num),
                "wall_time_s": state.get("wall_time_s", self.wall_time()),
                "sessions": self.sessions,
                "final_eval": s,
                "policy": {"path": POLICY, "sha256": sha256_file(run_dir / POLICY)},
                "versions": package_versions(),
                "machine": {
                    "platform": platform.platform(),
                    "processor": platform.processor(),
                    "cpu_count": os.cpu_count(),
                },
                "finished": utc_now(),
            }
        )
        atomic_write_json(run_dir / RUN, record)
        return record

    def close(self) -> None:
        for env in (getattr(self, "venv", None), getattr(self.eval_cb, "eval_env", None)):
            if env is not None:
                env.close()
