"""The thread budget: OpenMP threads that sleep, torch and numba within the cores."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import pytest

from attgym.threads import set_thread_budget

CODE = "import os, attgym; print(os.environ.get('OMP_WAIT_POLICY'))"


def _run(env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "-c", CODE], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_import_sets_a_passive_wait_policy_unless_the_user_chose() -> None:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _run(env) == "PASSIVE"
    assert _run({**env, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"


def test_budget_sets_torch_and_numba_threads() -> None:
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads(), numba.get_num_threads()
    try:
        b = set_thread_budget(1)
        assert b["torch_threads"] == torch.get_num_threads() == 1
        assert b["numba_threads"] == numba.get_num_threads() == b["cores"]
        one = set_thread_budget(1, numba_threads=1)
        assert one["numba_threads"] == numba.get_num_threads() == 1
    finally:
        torch.set_num_threads(before[0])
        numba.set_num_threads(before[1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"torch_threads": 0}, "torch_threads=0 must be an integer in"),
        ({"torch_threads": 10_000}, "torch_threads=10000"),
        ({"numba_threads": 0}, "numba_threads=0"),
        ({"torch_threads": True}, "torch_threads=True"),
    ],
)
def test_budget_outside_the_cores_is_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        set_thread_budget(**kwargs)  # type: ignore[arg-type]
