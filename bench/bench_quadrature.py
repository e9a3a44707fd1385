"""The cost kernel of this checkout against the one of another git revision, interleaved.

Times ``path_costs`` (fit + C0, C1, C2, the hot path of effort A* and of the
environment) of both kernels on the same paths in one process, in ABBA order, and prints
the medians and their ratio (the costs' accuracy is tested in
``tests/test_dynamics.py::test_costs_match_dense_reference_on_random_grid_paths``).

Run: ``python bench/bench_quadrature.py --baseline main`` (pins itself to one core where
the OS allows). The baseline's ``attgym/core/kernels.py`` is read with ``git show``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
from _timing import interleaved, median, per_call  # bench/ is on sys.path
from bench_core import path10, scenario_for

from attgym import CostModel, Spacecraft
from attgym.core import kernels

ROOT = Path(__file__).resolve().parents[1]


def baseline_kernels(rev: str, tmp: Path) -> ModuleType:
    """``attgym/core/kernels.py`` of git revision ``rev``, imported as a separate module."""
    src = subprocess.run(
        ["git", "show", f"{rev}:attgym/core/kernels.py"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    path = tmp / "baseline_kernels.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("baseline_kernels", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def abba(
    fa: Callable[[], object], fb: Callable[[], object], n: int, rounds: int
) -> tuple[float, float]:
    """Median us per call of ``fa`` and ``fb`` over ``rounds`` ABBA rounds of ``n`` calls."""
    t = interleaved(
        {"a": lambda _: per_call(fa, n), "b": lambda _: per_call(fb, n)}, rounds, "abba"
    )
    return 1e6 * median(t["a"]), 1e6 * median(t["b"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--baseline", default="main", help="git revision of the baseline kernel")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    with tempfile.TemporaryDirectory() as tmp:
        old = baseline_kernels(args.baseline, Path(tmp))
    wp = np.ascontiguousarray(path10())
    print(f"baseline {args.baseline} (A) against this checkout (B); 10-waypoint path, samples 100")
    print(f"median us/call of {args.rounds} ABBA rounds x {args.n} calls, one core")
    print(f"{'wheels':>6} {'what':<14} {'A us':>8} {'B us':>8} {'B/A':>6}")
    for craft in (Spacecraft.three_wheel(), Spacecraft.four_wheel()):
        s = scenario_for(craft, wp)
        for what, c0_only in (("C0, C1, C2", False), ("C0 only", True)):
            model = tuple(CostModel(s, c0_only=c0_only).args)
            out = np.empty(4)
            st = np.empty(3 + craft.M)

            def run(mod: ModuleType, model: tuple = model, out=out, st=st) -> None:
                if hasattr(mod, "CostArgs"):  # one struct (this checkout)
                    mod.path_costs(wp, mod.CostArgs(*model), 0, out, st)
                else:  # an older revision: the arguments one by one
                    mod.path_costs(wp, *model, 0, out, st)

            ta, tb = abba(
                lambda run=run: run(old), lambda run=run: run(kernels), args.n, args.rounds
            )
            print(f"{craft.M:>6} {what:<14} {ta:8.1f} {tb:8.1f} {tb / ta:6.2f}")


if __name__ == "__main__":
    main()
