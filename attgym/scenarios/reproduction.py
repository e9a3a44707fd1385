"""The paper's section 5 on attgym's paper cases: the runs and the claims (the science).

:func:`section5` runs effort A* on each case (:func:`attgym.scenarios.paper.paper_case`,
(a)-(d); ``quick``: (a) and (c), one 3-wheel and one 4-wheel case) under C0, C1 and C2
(eta = 0) and C2 at eta = 0.5 and 0.9 with the paper's waypoint-only rule, plus the
feasible optima, and checks the claims:

1. (paper) C1 of the C1 optimum is never above C1 of the C0 optimum.
2. (paper) With 3 wheels the C2 optimum is the same path for eta in {0, 0.5, 0.9}.
3. (docs/design.md §5) The same holds with 4 wheels (every eta < 1 ranks paths identically).
4. (docs/design.md §5) C2(1) equals the change in kinetic energy ``K(T) - K(0)`` on every optimum
   (to 1e-9 of the positive work E+).
5. (paper, docs/design.md §5) With 3 wheels, a rest-to-rest slew from wheels at rest ends with the
   wheels at rest (to 1e-9 rad/s; the paper's RK4 reaches 1e-4).

``attgym reproduce`` (:mod:`attgym.commands.reproduce`) writes them as Table 1, JSON and
figures.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from attgym.constants import COST_NAMES
from attgym.planning import ConstraintViolationWarning, PlanningError, plan
from attgym.scenarios.paper import paper_case

__all__ = [
    "CASES_FULL",
    "CASES_QUICK",
    "ENERGY_RTOL",
    "ETAS_EXTRA",
    "WHEEL_ATOL",
    "Section5",
    "paper_claims",
    "rest_to_rest",
    "run_summary",
    "section5",
]

#: C2's extra regeneration efficiencies (claims 2 and 3).
ETAS_EXTRA = (0.5, 0.9)
CASES_FULL = ("a", "b", "c", "d")
CASES_QUICK = ("a", "c")

#: Tolerances of claims 4 and 5.
ENERGY_RTOL = 1e-9
WHEEL_ATOL = 1e-9


def run_summary(p: Any) -> dict[str, Any]:
    """The JSON record of one plan (costs, keys, waypoints, statistics, energies)."""
    return {
        "costs": dict(p.costs),
        "node_keys": p.node_keys.tolist(),
        "waypoints": p.waypoints.tolist(),
        "expansions": p.expansions,
        "evaluations": p.evaluations,
        "search_ms": 1e3 * p.timings["search_s"],
        "wall_time_ms": 1e3 * p.wall_time_s,
        "min_margin_deg": p.min_margin_deg if np.isfinite(p.min_margin_deg) else None,
        "compliant": p.compliant,
        "C2_eta1": p.evaluation.c2(1.0),
        "K0": p.evaluation.K0,
        "KT": p.evaluation.KT,
        "E_plus": p.evaluation.E_plus,
    }


@dataclass(frozen=True)
class Section5:
    """The runs and claims of :func:`section5`.

    Attributes
    ----------
    cases : tuple of str
    plans : dict
        ``(case, cost, eta) -> Plan`` (waypoint-only rule, the paper's columns).
    results : dict
        Per case: initial state, wheel count, ``optima`` {"C0-optimal", ...}, ``eta_runs``
        {"0.5", "0.9"} and ``feasible_optima`` (:func:`run_summary` records).
    claims : list of dict
        :func:`paper_claims`.
    """

    cases: tuple[str, ...]
    plans: dict[tuple[str, str, float], Any]
    results: dict[str, Any]
    claims: list[dict[str, Any]]


def section5(quick: bool = False, progress: bool = False) -> Section5:
    """Run the paper's section 5 on the paper cases and check its claims.

    Parameters
    ----------
    quick : bool
        Cases (a) and (c) only.
    progress : bool
        tqdm bar over the runs (stderr).

    Returns
    -------
    Section5
    """
    from tqdm.auto import tqdm

    cases = CASES_QUICK if quick else CASES_FULL
    cases = CASES_QUICK if quick else CASES_FULL
    jobs = [(c, cost, 0.0) for c in cases for cost in COST_NAMES] + [
        (c, "C2", eta) for c in cases for eta in ETAS_EXTRA
    ]
    plans: dict[tuple[str, str, float], Any] = {}
    bar = tqdm(jobs, desc="effort A*", unit="run", disable=not progress, leave=False)
    for case, cost, eta in bar:
        bar.set_postfix_str(f"({case}) {cost} eta={eta:g}")
        # the paper's columns: its waypoint-only rule (docs/design.md §6.5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            plans[(case, cost, eta)] = plan(
                paper_case(case), method="effort", cost=cost, eta=eta, feasibility="waypoints"
            )
    bar.close()
    feasible: dict[tuple[str, str], Any] = {}
    for case in cases:
        for cost in COST_NAMES:
            try:
                feasible[(case, cost)] = run_summary(
                    plan(paper_case(case), method="effort", cost=cost, eta=0.0)
                )
            except PlanningError as exc:
                feasible[(case, cost)] = {"error": str(exc)}

    res_cases: dict[str, Any] = {}
    for case in cases:
        sc = paper_case(case)
        res_cases[case] = {
            "omega_BN_B_start": list(sc.omega_BN_B_start),
            "Omega_start": list(sc.Omega_start or ()),
            "wheels": sc.spacecraft.M,
            "N": sc.N,
            "optima": {f"{c}-optimal": run_summary(plans[(case, c, 0.0)]) for c in COST_NAMES},
            "eta_runs": {f"{e:g}": run_summary(plans[(case, "C2", e)]) for e in ETAS_EXTRA},
            "feasible_optima": {f"{c}-optimal": feasible[(case, c)] for c in COST_NAMES},
        }

    return Section5(cases, plans, res_cases, paper_claims(cases, plans))


def paper_claims(
    cases: tuple[str, ...], plans: dict[tuple[str, str, float], Any]
) -> list[dict[str, Any]]:
    """The claims of the module docstring, checked on ``plans`` of ``cases``.

    Returns
    -------
    list of dict
        ``{id, source, holds, claim, detail}`` per claim, in order.
    """
    out: list[dict[str, Any]] = []
    # 1. C1(C1-opt) <= C1(C0-opt)
    rows = []
    ok = True
    for c in cases:
        a = plans[(c, "C1", 0.0)].costs["C1"]
        b = plans[(c, "C0", 0.0)].costs["C1"]
        ok &= a <= b
        rows.append(f"({c}) {a:.2f} <= {b:.2f}")
    out.append(
        {
            "id": 1,
            "source": "paper",
            "holds": bool(ok),
            "claim": "C1 of the C1-optimum is never above C1 of the C0-optimum",
            "detail": "; ".join(rows),
        }
    )
    # 2./3. eta invariance
    for cid, wheels, source in ((2, 3, "paper"), (3, 4, "docs/design.md §5")):
        sel = [c for c in cases if paper_case(c).spacecraft.M == wheels]
        rows = []
        ok = True
        for c in sel:
            ref = plans[(c, "C2", 0.0)].node_path.tolist()
            same = all(plans[(c, "C2", e)].node_path.tolist() == ref for e in ETAS_EXTRA)
            ok &= same
            rows.append(f"({c}) {'same' if same else 'DIFFERENT'} path")
        out.append(
            {
                "id": cid,
                "source": source,
                "holds": bool(ok) and bool(sel),
                "claim": f"with {wheels} wheels the C2-optimum is the same path for eta in "
                f"{{0, {', '.join(f'{e:g}' for e in ETAS_EXTRA)}}}",
                "detail": "; ".join(rows) or "no such case in this setting",
            }
        )
    # 4. C2(1) = K(T) - K(0)
    worst = 0.0
    for p in plans.values():
        ev = p.evaluation
        worst = max(worst, abs(ev.c2(1.0) - (ev.KT - ev.K0)) / max(ev.E_plus, 1e-300))
    out.append(
        {
            "id": 4,
            "source": "docs/design.md §5",
            "holds": bool(worst <= ENERGY_RTOL),
            "claim": "C2(eta=1) equals the change in kinetic energy K(T) - K(0)",
            "detail": f"worst |C2(1) - dK| / E+ = {worst:.2e} over {len(plans)} optima "
            f"(tolerance {ENERGY_RTOL:g})",
        }
    )
    # 5. 3 wheels, rest to rest from rest: final wheel speeds zero
    p = rest_to_rest(3)
    final = float(np.max(np.abs(p.evaluation.Omega[-1])))
    out.append(
        {
            "id": 5,
            "source": "paper, docs/design.md §5",
            "holds": bool(final <= WHEEL_ATOL),
            "claim": "with 3 wheels, a rest-to-rest slew from wheels at rest ends with the "
            "wheels at rest",
            "detail": f"max |Omega(T)| = {final:.2e} rad/s on the metric A* slew "
            f"(tolerance {WHEEL_ATOL:g}; the paper's RK4: 1e-4)",
        }
    )
    return out


def rest_to_rest(wheels: int) -> Any:
    """Metric A* slew of the paper's geometry from rest, wheels at rest (Figs. 3-4)."""
    base = paper_case("a" if wheels == 3 else "c")
    sc = base.replace(
        omega_BN_B_start=(0.0, 0.0, 0.0),
        Omega_start=(0.0,) * wheels,
        name=f"rest-to-rest, {wheels} wheels",
    )
    return plan(sc, method="metric")
