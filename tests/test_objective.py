"""The objective: validated once, one default per field, one list of the costs.

:class:`attgym.Objective` carries the cost, C2's ``eta``, the feasibility rule and the
margin from the public edge (``plan``, the environment, the policies, the runners, the
commands) to the searches and the kernels. These tests hold it to its rules, and hold
the code to using the one list of the costs in :mod:`attgym.constants` instead of
writing the costs out again.
"""

from __future__ import annotations

import ast
import io
import math
import re
import tokenize
import typing
from pathlib import Path

import numpy as np
import pytest

import attgym
from attgym import Objective
from attgym.constants import (
    COST_NAMES,
    DEFAULT_COST,
    DEFAULT_FEASIBILITY,
    DEFAULT_MARGIN_DEG,
    FEASIBILITY_RULES,
    OBJECTIVE_COSTS,
    CostName,
)
from attgym.envs import ConstrainedSlewEnv
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.model.costs import CostModel
from attgym.model.objective import METRIC_INDEX, trajectory_cost
from attgym.planning import SearchProblem, plan
from attgym.policies import AStarPolicy, PolicyError
from attgym.scenarios import get_suite, paper_case

ROOT = Path(__file__).resolve().parents[1]

#: Where the costs must come from :mod:`attgym.constants` (which alone writes them out).
CODE_DIRS = ("attgym", "training", "baselines", "bench")

#: Names that, comma-separated in a row, may form a hand-written list.
LISTED = {*OBJECTIVE_COSTS, *FEASIBILITY_RULES}

#: A run is a list when it holds two of one of these groups (``"metric"`` is also the
#: name of a method: ``("metric", "C0")`` is a method and a cost).
GROUPS = (set(COST_NAMES), set(FEASIBILITY_RULES))


# -- validation -------------------------------------------------------------------------------
@pytest.mark.parametrize("cost", ["C3", "c1", "", None, 1, ("C1",)])
def test_bad_cost_is_refused_naming_value_and_rule(cost: object) -> None:
    with pytest.raises(ValueError, match=r"cost must be one of \['C0', 'C1', 'C2', 'metric'\]"):
        Objective(cost)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape(f"got cost={cost!r}")):
        Objective(cost)  # type: ignore[arg-type]


@pytest.mark.parametrize("eta", [-0.1, 1.5, math.nan, math.inf, True, "0.5", [0.5]])
def test_eta_outside_its_range_is_refused(eta: object) -> None:
    with pytest.raises(ValueError, match=r"eta=.* must be None or a regeneration efficiency in"):
        Objective("C1", eta)  # type: ignore[arg-type]


def test_c2_at_eta_one_is_refused_and_other_costs_allow_it() -> None:
    with pytest.raises(ValueError, match=r"cost='C2' with eta=1 .*no signal.*end states"):
        Objective("C2", 1.0)
    for cost in ("C0", "C1", "metric"):
        assert Objective(cost, 1).eta == 1.0
    assert Objective("C2", np.float64(0.25)).eta == 0.25
    assert type(Objective("C2", 0).eta) is float
    # the scenario's own eta: refused where C2 ranks, named
    sc = paper_case("a").replace(eta=1.0)
    with pytest.raises(ValueError, match=r"scenario .* has eta=1"):
        Objective("C2").eta_for(sc)
    assert Objective("C1").eta_for(sc) == 1.0
    assert Objective("C2", 0.5).eta_for(sc) == 0.5


@pytest.mark.parametrize("rule", ["curve", "Continuous", None, 0])
def test_bad_feasibility_is_refused(rule: object) -> None:
    with pytest.raises(ValueError, match=r"feasibility=.* is not one of \['continuous', 'waypo"):
        Objective(feasibility=rule)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("margin", "why"),
    [
        (-1.0, "finite and >= 0"),
        (-1e-12, "finite and >= 0"),
        (math.nan, "finite and >= 0"),
        (math.inf, "finite and >= 0"),
        (True, "real number of degrees"),
        (False, "real number of degrees"),
        ("1", "real number of degrees"),
        (None, "real number of degrees"),
    ],
)
def test_bad_margin_is_refused(margin: object, why: str) -> None:
    with pytest.raises(ValueError, match=re.escape(f"margin_deg={margin!r}") + ".*" + why):
        Objective(margin_deg=margin)  # type: ignore[arg-type]


def test_numbers_too_large_for_a_float_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="eta=an integer of about 401 digits must be None"):
        Objective(eta=10**400)
    for big in (10**400, -(10**400)):
        with pytest.raises(ValueError, match="margin_deg=an integer of about 401 digits"):
            Objective(margin_deg=big)


def test_fields_are_normalised_and_the_object_is_frozen() -> None:
    obj = Objective("C2", 0, "waypoints", 2)
    assert (obj.eta, obj.margin_deg) == (0.0, 2.0)
    assert type(obj.margin_deg) is float
    with pytest.raises(AttributeError):
        obj.cost = "C0"  # type: ignore[misc]
    assert obj.replace(margin_deg=0.5) == Objective("C2", 0.0, "waypoints", 0.5)
    with pytest.raises(ValueError, match="margin_deg"):
        obj.replace(margin_deg=-1.0)
    assert hash(obj) == hash(Objective("C2", 0.0, "waypoints", 2.0))


# -- one default per field ----------------------------------------------------------------------
def test_one_default_per_field() -> None:
    obj = Objective()
    assert (obj.cost, obj.eta, obj.feasibility, obj.margin_deg) == (
        DEFAULT_COST,
        None,
        DEFAULT_FEASIBILITY,
        DEFAULT_MARGIN_DEG,
    )
    assert DEFAULT_COST == "C1" and DEFAULT_FEASIBILITY == "continuous"
    assert attgym.Objective is Objective
    # every edge starts from the same defaults
    assert AStarPolicy().objective == obj
    assert ConstrainedSlewEnv(suite="test", suite_size=2).objective == obj.replace(
        feasibility="waypoints"
    )
    assert ConstrainedSlewEnvV1(suite="test", suite_size=2).objective == obj


def test_plan_defaults_to_the_package_cost() -> None:
    sc = get_suite("test")[0]
    p = plan(sc, method="effort")
    assert p.cost == DEFAULT_COST == "C1"
    q = plan(sc, method="effort", cost="C1")
    assert p.node_path.tolist() == q.node_path.tolist() and p.costs == q.costs
    r = plan(sc, method="effort", objective=Objective("C0"))
    s = plan(sc, method="effort", cost="C0")
    assert r.cost == "C0" and r.node_path.tolist() == s.node_path.tolist()
    assert r.costs == s.costs


def test_objective_and_its_fields_are_not_both_given() -> None:
    sc = get_suite("test")[0]
    with pytest.raises(TypeError, match="not both"):
        plan(sc, method="effort", cost="C0", objective=Objective("C2"))
    with pytest.raises(TypeError, match="margin_deg="):
        plan(sc, margin_deg=1.0, objective=Objective())
    with pytest.raises(TypeError, match="objective must be"):
        plan(sc, objective="C1")  # type: ignore[arg-type]
    with pytest.raises(PolicyError, match="not both"):
        AStarPolicy("effort", "C2", objective=Objective())


def test_metric_is_a_cost_only_where_paths_are_not_fitted() -> None:
    sc = get_suite("test")[0]
    assert Objective("metric").cost_index == METRIC_INDEX == 3
    assert plan(sc, method="metric", cost="metric").cost == "distance"
    with pytest.raises(ValueError, match=r"cost='metric' .*is not one of \['C0', 'C1', 'C2'\]"):
        plan(sc, method="effort", cost="metric")
    with pytest.raises(PolicyError, match="metric"):
        AStarPolicy("beam", "metric")
    with pytest.raises(ValueError, match="cost must be one of"):
        trajectory_cost("C9", "a score")
    assert trajectory_cost(Objective("C2", 0.5), "a score") == "C2"


# -- what the lower layers read ----------------------------------------------------------------
def test_cost_index_is_the_position_in_the_one_list() -> None:
    assert [Objective(c).cost_index for c in OBJECTIVE_COSTS] == [0, 1, 2, 3]
    assert OBJECTIVE_COSTS[: len(COST_NAMES)] == COST_NAMES
    assert typing.get_args(CostName) == OBJECTIVE_COSTS  # the type is the list


def test_curve_checker_follows_the_rule_and_the_margin() -> None:
    sc = get_suite("test")[0]
    assert sc.constraints
    chk = Objective(margin_deg=0.5).curve_checker(sc)
    assert chk is not None and chk.margin_deg == 0.5 and chk.mu == math.radians(0.5)
    assert Objective(feasibility="waypoints").curve_checker(sc) is None
    assert Objective().curve_checker(sc.replace(constraints=())) is None
    model = CostModel.for_objective(sc, Objective("C0"))
    np.testing.assert_array_equal(model.omega_start, np.array(sc.omega_BN_B_start))
    np.testing.assert_array_equal(model.omega_goal, np.array(sc.omega_BN_B_goal))
    model.omega_start[:] = 7.0  # a copy: the model is untouched
    np.testing.assert_array_equal(model.omega_start, np.array(sc.omega_BN_B_start))
    problem = SearchProblem.for_scenario(sc, Objective("C0"))
    assert problem.model is not None and problem.model.alone == "C0"
    assert problem.checker is not None and problem.cost == "C0"
    assert (problem.i_start, problem.i_goal) == (problem.graph.i_start, problem.graph.i_goal)


# -- the costs are listed once -------------------------------------------------------------------
def _listed_runs(path: Path) -> list[tuple[int, list[str]]]:
    """Comma-separated runs of names with two costs (or both rules) in the code of ``path``.

    Tokens, so docstrings and comments (whole string and comment tokens) never count; a
    string token counts when it is exactly one of the names.
    """
    runs: list[tuple[int, list[str]]] = []
    toks = list(tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline))
    run: list[str] = []
    start = 0
    expect_name = True
    for tok in toks:
        if tok.type in (tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.INDENT):
            continue
        value = None
        if tok.type == tokenize.STRING:
            try:
                value = ast.literal_eval(tok.string)
            except (ValueError, SyntaxError):
                value = None
        if expect_name and isinstance(value, str) and value in LISTED:
            if not run:
                start = tok.start[0]
            run.append(value)
            expect_name = False
            continue
        if not expect_name and tok.type == tokenize.OP and tok.string == ",":
            expect_name = True
            continue
        if any(len(g & set(run)) >= 2 for g in GROUPS):
            runs.append((start, run))
        run, expect_name = [], True
        if isinstance(value, str) and value in LISTED:  # a name after a non-comma
            run, start, expect_name = [value], tok.start[0], False
    return runs


def test_listing_detector_finds_hand_written_lists(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text(
        '"""Docs mention ("C0", "C1", "C2") freely."""\n'
        "# so do comments: {'C0', 'C1'}\n"
        'A = ("C0", "C1", "C2")\n'
        "B = {'C0', 'C1'}\n"
        'C = ["C2",\n     "C0", "metric"]\n'
        'D = ("continuous", "waypoints")\n'
        'E = {"C0": 1, "C1": 2}\n'
        'F = f("C1", x)\n'
        'G = AStarPolicy("metric", "C0")\n'
        "H = COST_NAMES\n"
    )
    lines = [line for line, _ in _listed_runs(f)]
    assert lines == [3, 4, 5, 7]


def test_no_hand_written_cost_or_rule_lists_outside_constants() -> None:
    """The costs and the feasibility rules are listed in attgym.constants alone."""
    found = []
    for d in CODE_DIRS:
        for f in sorted((ROOT / d).rglob("*.py")):
            if f == ROOT / "attgym" / "constants.py":
                continue
            for line, names in _listed_runs(f):
                found.append(f"{f.relative_to(ROOT)}:{line}: {', '.join(names)}")
    assert not found, "use attgym.constants (COST_NAMES, ...):\n" + "\n".join(found)
