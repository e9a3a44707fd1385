"""The cost kernel of this checkout against the one of another git revision, interleaved.

Times ``path_costs`` (fit + C0, C1, C2, the hot path of effort A* and of the
environment) of both kernels on the same paths in one process, in ABBA order, and prints
the medians and their ratio (the costs' accuracy is tested in
``tests/test_dynamics.py::test_costs_match_dense_reference_on_random_grid_paths``).

Run: ``python bench/bench_quadrature.py --baseline main`` (pins itself to one core where
the OS allows). The baseline's ``attgym/core/`` is read with ``git show`` and imported
as a separate package.
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
from _timing import interleaved, median, per_call  # bench/ is on sys.path
from bench_core import path10, scenario_for

from attgym import CostModel, Spacecraft
from attgym.core import paths

ROOT = Path(__file__).resolve().parents[1]


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout


def baseline_kernels(rev: str, tmp: Path) -> ModuleType:
    """The module with ``path_costs`` of git revision ``rev``, imported as a separate package.

    ``attgym/core/`` of ``rev`` becomes the package ``baseline_core`` in ``tmp``, its
    imports of ``attgym.core`` pointed at that package (``core/`` imports nothing else of
    attgym). The module is ``paths.py``, or ``kernels.py`` in older revisions.
    """
    pkg = tmp / "baseline_core"
    pkg.mkdir()
    names = _git("ls-tree", "--name-only", f"{rev}:attgym/core").split()
    for name in names:
        if name.endswith(".py"):
            src = _git("show", f"{rev}:attgym/core/{name}")
            (pkg / name).write_text(src.replace("attgym.core", "baseline_core"))
    sys.path.insert(0, str(tmp))
    module = "paths" if "paths.py" in names else "kernels"
    return importlib.import_module(f"baseline_core.{module}")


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
        for what, alone in (("C0, C1, C2", None), ("C0 only", "C0")):
            model = tuple(CostModel(s, alone=alone).args)
            out = np.empty(4)
            st = np.empty(3 + craft.M)

            def run(mod: ModuleType, model: tuple = model, out=out, st=st) -> None:
                if hasattr(mod, "CostArgs"):  # one struct (this checkout)
                    mod.path_costs(wp, mod.CostArgs(*model), 0, out, st)
                else:  # an older revision: the arguments one by one
                    mod.path_costs(wp, *model, 0, out, st)

            ta, tb = abba(lambda run=run: run(old), lambda run=run: run(paths), args.n, args.rounds)
            print(f"{craft.M:>6} {what:<14} {ta:8.1f} {tb:8.1f} {tb / ta:6.2f}")


if __name__ == "__main__":
    main()
