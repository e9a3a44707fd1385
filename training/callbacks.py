"""Callbacks of the training runs: progress bar, checkpoints, evaluation, best model."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from attgym.io import atomic_path, atomic_write_json
from training.utils import (
    BEST,
    BEST_POLICY,
)

# --------------------------------------------------------------------------- callbacks


class TqdmCallback(BaseCallback):
    """Progress bar over the whole budget with tqdm only (SB3's bar also needs ``rich``)."""

    def __init__(self) -> None:
        super().__init__()
        self.pbar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.pbar = tqdm(
            total=int(self.locals["total_timesteps"]),
            initial=int(self.model.num_timesteps),
            unit="step",
            dynamic_ncols=True,
            mininterval=2.0,
            smoothing=0.05,
        )

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.pbar is not None:
            self.pbar.close()


class CheckpointCallback(BaseCallback):
    """Call ``save`` at the first rollout start after every ``save_freq`` timesteps.

    Rollout starts are consistent points: PPO has applied the update of the previous
    rollout and holds no collected data; DQN has done the gradient steps of the previous
    ``train_freq`` block and every transition is in the replay buffer.

    Parameters
    ----------
    save_freq : int
        Timesteps between checkpoints (``<= 0``: none).
    save : callable
        ``save()`` writes the checkpoint.
    """

    def __init__(self, save_freq: int, save: Callable[[], None]) -> None:
        super().__init__()
        self.save_freq = int(save_freq)
        self.save = save
        self._next = 0

    def _schedule_next(self) -> None:
        self._next = (self.model.num_timesteps // self.save_freq + 1) * self.save_freq

    def _on_training_start(self) -> None:
        if self.save_freq > 0:
            self._schedule_next()

    def _on_rollout_start(self) -> None:
        if self.save_freq > 0 and self.model.num_timesteps >= self._next:
            self.save()
            self._schedule_next()

    def _on_step(self) -> bool:
        return True


class AfterEvalCallback(BaseCallback):
    """Append each evaluation to ``evaluations.jsonl`` (child of an ``EvalCallback``).

    With ``export``, also write the evaluated policy as ``<checkpoints>/policy_<steps>.npz``
    (weights only), the checkpoints of the learning curves (``training.curves``).
    """

    def __init__(
        self,
        path: Path,
        t_start: float,
        wall_before: float,
        export: Callable[[BaseAlgorithm, Path], None] | None = None,
        checkpoints: Path | None = None,
    ) -> None:
        super().__init__()
        self.path = path
        self.t_start = t_start
        self.wall_before = wall_before
        self.export = export
        self.checkpoints = checkpoints

    def _on_step(self) -> bool:
        parent = self.parent
        assert isinstance(parent, EvalCallback)
        rewards = np.asarray(parent.evaluations_results[-1], dtype=float)
        lengths = np.asarray(parent.evaluations_length[-1], dtype=float)
        succ = parent.evaluations_successes[-1] if parent.evaluations_successes else []
        rec = {
            "timesteps": int(self.num_timesteps),
            "mean_reward": float(rewards.mean()),
            "std_reward": float(rewards.std()),
            "median_reward": float(np.median(rewards)),
            "mean_ep_length": float(lengths.mean()),
            "success_rate": float(np.mean(succ)) if len(succ) else None,
            "n_episodes": int(rewards.size),
            "wall_time_s": self.wall_before + time.time() - self.t_start,
        }
        if self.export is not None and self.checkpoints is not None:
            self.checkpoints.mkdir(parents=True, exist_ok=True)
            self.export(self.model, self.checkpoints / f"policy_{self.num_timesteps:09d}.npz")
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(rec) + "\n")
            f.flush()
        return True


class SaveBestCallback(BaseCallback):
    """Save ``best_model.zip`` and ``best_policy.npz`` atomically on a new best evaluation."""

    def __init__(self, run_dir: Path, export: Callable[[BaseAlgorithm, Path], None]) -> None:
        super().__init__()
        self.run_dir = run_dir
        self.export = export

    def _on_step(self) -> bool:
        with atomic_path(self.run_dir / BEST) as tmp:
            self.model.save(tmp)
        self.export(self.model, self.run_dir / BEST_POLICY)
        parent = self.parent
        atomic_write_json(
            self.run_dir / "best.json",
            {
                "timesteps": int(self.num_timesteps),
                "mean_reward": float(getattr(parent, "best_mean_reward", float("nan"))),
            },
        )
        return True
