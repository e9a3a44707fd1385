"""The training protocol: the scored environment (v1), selection on val, test never touched.

And the environment users get from ``gymnasium.make`` trains with plain sb3-contrib.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.training

pytest.importorskip("sb3_contrib")

import gymnasium as gym  # noqa: E402
from sb3_contrib import MaskablePPO  # noqa: E402

from attgym.envs import ENV_ID_V1  # noqa: E402
from training import exp_manager, sweep  # noqa: E402
from training import train as T  # noqa: E402
from training.utils import prepare_hyperparams, resolve_hyperparams  # noqa: E402

TINY = [
    "--n-envs", "2", "--vec", "dummy", "-n", "256",
    "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:1",
    "policy_kwargs:dict(net_arch=[16, 16])",
    "--env-kwargs", "suite_size:8",
    "--eval-episodes", "4", "--eval-freq", "128", "--save-freq", "0",
    "--no-progress", "--no-tensorboard", "-v", "0",
]  # fmt: skip


def test_defaults_are_v1_and_val() -> None:
    args = T.parse_args([])
    cfg = exp_manager._new_config(args, [])
    assert cfg["env_id"] == ENV_ID_V1
    assert cfg["eval"]["env_suite"] == "val-v1" and cfg["eval"]["final_score"] is False
    assert cfg["eval_env_kwargs"]["suite"] == "val-v1"


@pytest.mark.parametrize("suite", ["test", "hard", "test-v2", "hard-v1"])
def test_a_scoring_suite_is_refused_for_evaluation(
    suite: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as e:
        T.parse_args(["--eval-suite", suite])
    assert e.value.code == 2
    assert "is for the final score" in capsys.readouterr().err
    assert T.parse_args(["--eval-suite", suite, "--final-score"]).final_score


def test_a_final_score_run_selects_no_best_model(tmp_path: Path) -> None:
    run = tmp_path / "final"
    assert T.main(["--log-dir", str(run), *TINY, "--eval-suite", "test", "--final-score"]) == 0
    assert (run / "evaluations.jsonl").is_file()  # it did evaluate
    assert not (run / "best_model.zip").exists() and not (run / "best_policy.npz").exists()
    sel = tmp_path / "val"
    assert T.main(["--log-dir", str(sel), *TINY]) == 0
    assert (sel / "best_model.zip").is_file()  # selected on val


def test_the_sweep_refuses_another_eval_suite() -> None:
    args, rest = sweep.parse_args(["--out", "x", "--", "--eval-suite", "val"])
    with pytest.raises(ValueError, match="every trial is evaluated on val"):
        sweep._settings(args, rest)


def test_plain_gymnasium_make_and_maskable_ppo_run_the_main_configuration() -> None:
    """No attgym wrapper: gymnasium.make of the YAML's v1 environment, sb3-contrib as is."""
    raw, _, _ = resolve_hyperparams("maskable_ppo", ENV_ID_V1)
    kwargs, settings = prepare_hyperparams(raw)
    env_kwargs = {**settings["env_kwargs"], "suite_size": 8}
    env = gym.make(ENV_ID_V1, **env_kwargs)
    model = MaskablePPO(
        "MlpPolicy",
        env,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        policy_kwargs=kwargs["policy_kwargs"],
        seed=0,
        device="cpu",
    )
    model.learn(128)
    obs, info = env.reset(seed=1)
    action, _ = model.predict(obs, action_masks=info["action_mask"], deterministic=True)
    assert info["action_mask"][int(action)]
