"""Compute the things attgym promises bit for bit, as JSON on stdout.

Run by ``tests/test_portability.py`` in subprocesses under other CPU code paths (numpy
dispatch targets, OpenBLAS kernels, numba's target CPU): hashes of suite instances and
suite digests, A* node paths (metric and effort under every cost), nearest free nodes
and the environment's rollout "best" one-hots. Everything printed is integers or hex
strings: discrete results only, never floats.
"""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np


def main() -> None:
    from attgym.envs.constrained_slew import ConstrainedSlewEnv
    from attgym.model.mrp_grid import MRPGrid
    from attgym.planning import ConstraintViolationWarning, plan
    from attgym.scenarios import get_suite, paper_case

    out: dict[str, object] = {}
    paper = get_suite("paper")
    out["paper_hashes"] = list(paper.hashes())
    out["paper_digest"] = paper.digest()
    for name, n in (("test", 40), ("hard", 20), ("val", 20)):
        s = get_suite(name, n)
        out[f"{name}_digest"] = s.digest()

    paths: dict[str, list[int]] = {}
    cases = [("paper", c, paper_case(c)) for c in "abcd"]
    cases += [("test", str(i), get_suite("test", 40)[i]) for i in range(0, 40, 5)]
    cases += [("hard", str(i), get_suite("hard", 20)[i]) for i in range(0, 20, 7)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConstraintViolationWarning)
        for suite, label, sc in cases:
            for method, cost in (
                ("metric", "C1"),
                ("effort", "C0"),
                ("effort", "C1"),
                ("effort", "C2"),
            ):
                p = plan(sc, method=method, cost=cost, eta=0.0)
                paths[f"{suite}[{label}]:{method}:{cost}"] = [int(x) for x in p.node_path]
    out["paths"] = paths

    g = MRPGrid(6, paper_case("a").constraints)
    rng = np.random.default_rng(5)
    pts = np.concatenate([rng.normal(size=(100, 3)) * 0.6, g.sigma[::37] * (1 + 1e-15)])
    out["nearest"] = [int(g.nearest_free(p)) for p in pts]

    best: list[list[int]] = []
    for cost in ("C1", "metric"):
        env = ConstrainedSlewEnv(suite="test", suite_size=40, cost=cost, rollout_features=True)
        lay = env._layout
        for i in range(0, 40, 8):
            obs, info = env.reset(seed=i, options={"index": i})
            for _ in range(4):
                best.append([int(x) for x in np.flatnonzero(obs[lay.slot_rollout_best])])
                a = int(np.flatnonzero(info["action_mask"])[0])
                obs, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
    out["rollout_best"] = best
    json.dump(out, sys.stdout, sort_keys=True)


if __name__ == "__main__":
    main()
