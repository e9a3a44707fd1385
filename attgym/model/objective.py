"""What a solver minimises and what counts as feasible: one :class:`Objective`.

The cost (C0, C1, C2 or the path length), C2's regeneration efficiency, the feasibility
rule and the constraint margin travel together from the public edge (``attgym.plan``,
the environment, the policies, the runners and the commands) down to the searches and
the compiled kernels. They are validated once, when the :class:`Objective` is built,
and have one default each (:mod:`attgym.constants`); the layers below trust them.

=====================  ===================================================================
field                  meaning (default)
=====================  ===================================================================
``cost``               ``"C0"``, ``"C1"``, ``"C2"`` (docs/design.md §5) or ``"metric"``
                       (the path length, §3) (:data:`~attgym.constants.DEFAULT_COST`, C1)
``eta``                C2's regeneration efficiency in ``[0, 1]``, or None: each
                       scenario's own (None)
``feasibility``        ``"continuous"`` or ``"waypoints"`` (docs/design.md §6.5)
                       (:data:`~attgym.constants.DEFAULT_FEASIBILITY`, continuous)
``margin_deg``         margin every feasible curve keeps from every cone, deg, finite and
                       >= 0 (:data:`~attgym.constants.DEFAULT_MARGIN_DEG`, 0)
=====================  ===================================================================

What the lower layers need comes from here: :attr:`Objective.cost_index` (the kernels'
one integer encoding of the cost), :meth:`attgym.model.costs.CostModel.for_objective`
(the compiled cost model) and :meth:`Objective.curve_checker` (the certified
continuous-curve check of :mod:`attgym.model.certification`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from attgym.constants import (
    COST_NAMES,
    DEFAULT_COST,
    DEFAULT_FEASIBILITY,
    DEFAULT_MARGIN_DEG,
    FEASIBILITY_RULES,
    OBJECTIVE_COSTS,
)
from attgym.model.limits import is_bool, short_repr

if TYPE_CHECKING:
    from attgym.model.certification import CurveChecker
    from attgym.model.costs import CostModel
    from attgym.model.scenario import Scenario

__all__ = ["METRIC_INDEX", "Objective", "trajectory_cost"]

#: :attr:`Objective.cost_index` of ``"metric"`` (the path length); the trajectory costs
#: C0, C1, C2 are 0, 1, 2.
METRIC_INDEX = OBJECTIVE_COSTS.index("metric")


def _as_float(value: object) -> float | None:
    """A real number (not a bool) as a float; ``inf`` for an integer too large for one."""
    if is_bool(value) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # an integer of hundreds of digits
        return math.inf if cast(Any, value) > 0 else -math.inf


def _is_default(value: object, default: object) -> bool:
    """Whether a keyword was left at (or set to) its default: a plain equal value."""
    if value is default:
        return True
    if is_bool(value) or not isinstance(value, str | int | float):
        return False
    return isinstance(value, str) == isinstance(default, str) and value == default


@dataclass(frozen=True)
class Objective:
    """The cost a solver minimises and the feasibility it must keep, validated once.

    Parameters
    ----------
    cost : {"C0", "C1", "C2", "metric"}
        Hub torque (eq. 26), wheel torque (eq. 27), motor energy at ``eta`` (eq. 29), or
        the path length ``sum d`` (docs/design.md §3). Default
        :data:`~attgym.constants.DEFAULT_COST` (``"C1"``).
    eta : float, optional
        C2's regeneration efficiency, ``0 <= eta <= 1``; None (the default): each
        scenario's own ``eta``. ``cost="C2"`` with ``eta = 1`` is refused: C2(1) is fixed
        by the end states (docs/design.md §5), so it ranks every path alike.
    feasibility : {"continuous", "waypoints"}
        ``"continuous"`` (the default, :data:`~attgym.constants.DEFAULT_FEASIBILITY`):
        the whole continuous curve must be certified to keep ``margin_deg`` from every
        constraint; ``"waypoints"``: the paper's rule, only the waypoints are checked.
    margin_deg : float
        Margin, deg, finite and >= 0, that the waypoints (and, with ``"continuous"``, the
        whole curve) keep from every cone. Default
        :data:`~attgym.constants.DEFAULT_MARGIN_DEG` (0).

    Raises
    ------
    ValueError
        Naming the value and the rule it breaks: an unknown cost or feasibility rule, an
        ``eta`` that is not a real number in ``[0, 1]``, ``cost="C2"`` with ``eta=1``, a
        ``margin_deg`` that is not a finite real number >= 0 (bools refused).

    Examples
    --------
    >>> from attgym import Objective
    >>> Objective().cost, Objective("C2", eta=0.5).cost_index
    ('C1', 2)
    """

    cost: str = DEFAULT_COST
    eta: float | None = None
    feasibility: str = DEFAULT_FEASIBILITY
    margin_deg: float = DEFAULT_MARGIN_DEG

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        cost, eta, feasibility, margin = self.cost, self.eta, self.feasibility, self.margin_deg
        if not isinstance(cost, str) or cost not in OBJECTIVE_COSTS:
            raise ValueError(
                f"cost must be one of {list(OBJECTIVE_COSTS)}, got cost={short_repr(cost)}"
            )
        set_(self, "cost", str(cost))
        if eta is not None:
            e = _as_float(eta)
            if e is None or not 0.0 <= e <= 1.0:
                raise ValueError(
                    f"eta={short_repr(eta)} must be None or a regeneration efficiency in [0, 1]"
                )
            set_(self, "eta", e)
            self.check_signal(e, "the eta argument")
        if not isinstance(feasibility, str) or feasibility not in FEASIBILITY_RULES:
            raise ValueError(
                f"feasibility={short_repr(feasibility)} is not one of {list(FEASIBILITY_RULES)}"
            )
        set_(self, "feasibility", str(feasibility))
        m = _as_float(margin)
        if m is None:
            raise ValueError(
                f"margin_deg={short_repr(margin)} must be a real number of degrees >= 0"
            )
        if not math.isfinite(m) or m < 0.0:
            raise ValueError(f"margin_deg={short_repr(margin)} must be finite and >= 0 deg")
        set_(self, "margin_deg", m)

    # -- building ------------------------------------------------------------------------
    @classmethod
    def of(
        cls,
        objective: Objective | None = None,
        *,
        cost: str = DEFAULT_COST,
        eta: float | None = None,
        feasibility: str = DEFAULT_FEASIBILITY,
        margin_deg: float = DEFAULT_MARGIN_DEG,
        defaults: Objective | None = None,
    ) -> Objective:
        """``objective``, or the objective of the separate fields.

        The public functions that take ``objective=`` beside the keywords ``cost=``,
        ``eta=``, ``feasibility=`` and ``margin_deg=`` call this once, at their edge.

        Parameters
        ----------
        objective : Objective, optional
            The objective; the fields must then be left at their defaults.
        cost : str
            Default :data:`~attgym.constants.DEFAULT_COST`.
        eta : float, optional
            Default None (each scenario's own).
        feasibility : str
            Default :data:`~attgym.constants.DEFAULT_FEASIBILITY`.
        margin_deg : float
            Default :data:`~attgym.constants.DEFAULT_MARGIN_DEG`.
        defaults : Objective, optional
            The caller's defaults of the four keywords, where they are not these (the
            runners' ``eta`` is the stored references'); default ``Objective()``.

        Returns
        -------
        Objective

        Raises
        ------
        TypeError
            If ``objective`` is not an :class:`Objective`, or comes with a field that is
            not at its default.
        ValueError
            From the fields' validation.
        """
        if objective is None:
            return cls(cost, eta, feasibility, margin_deg)
        if not isinstance(objective, Objective):
            raise TypeError(f"objective must be an attgym.Objective, got {short_repr(objective)}")
        base = _DEFAULTS if defaults is None else defaults
        given = [
            name
            for name, value in (
                ("cost", cost),
                ("eta", eta),
                ("feasibility", feasibility),
                ("margin_deg", margin_deg),
            )
            if not _is_default(value, getattr(base, name))
        ]
        if given:
            raise TypeError(
                f"pass objective= or {', '.join(f'{k}=' for k in given)} (its fields), not both"
            )
        return objective

    def replace(self, **changes: Any) -> Objective:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- what the lower layers read ------------------------------------------------------
    @property
    def cost_index(self) -> int:
        """The cost as the kernels' one integer: its index in ``OBJECTIVE_COSTS``.

        :data:`~attgym.constants.OBJECTIVE_COSTS`: 0 C0, 1 C1 (the columns of a cost
        kernel's parts), 2 C2 (mixed from the parts ``E_plus`` and ``W_net`` at ``eta``),
        :data:`METRIC_INDEX` (3) the path length.
        """
        return OBJECTIVE_COSTS.index(self.cost)

    @property
    def is_metric(self) -> bool:
        """Whether the objective is the path length (no trajectory is fitted to rank paths)."""
        return self.cost == "metric"

    @property
    def continuous(self) -> bool:
        """Whether feasibility is checked on the continuous curve."""
        return self.feasibility == "continuous"

    def trajectory_cost(self, who: str) -> str:
        """The cost's name when it is a trajectory cost (C0, C1, C2).

        Parameters
        ----------
        who : str
            What needs it, for the message (``"effort search"``, ``"compare"``).

        Raises
        ------
        ValueError
            For ``"metric"``: it ranks paths by length, not by a fitted trajectory.
        """
        if self.is_metric:
            raise ValueError(
                f"cost='metric' (the path length) is not one of {list(COST_NAMES)}: {who} "
                "ranks fitted trajectories by a cost of docs/design.md §5; use method='metric' "
                "for the shortest path, or cost='C1'"
            )
        return self.cost

    def check_signal(self, eta: float, where: str) -> None:
        """Refuse C2 at ``eta = 1``: it gives a ranking no signal (docs/design.md §5).

        Parameters
        ----------
        eta : float
            The efficiency in use (this objective's or a scenario's).
        where : str
            Where it comes from, for the message (``"the eta argument"``,
            ``"scenario 'x' has eta=1"``).

        Raises
        ------
        ValueError
            If the cost is C2 and ``eta >= 1``.
        """
        if self.cost == "C2" and eta >= 1.0:
            raise ValueError(
                f"cost='C2' with eta=1 ({where}) gives no signal: with perfect regeneration "
                "C2(1) = K(T) - K(0), the change in kinetic energy, is fixed by the end states "
                "(docs/design.md §5), so every path has the same cost (every reward is 0, "
                "every search priority equal). Use eta < 1 (every eta < 1 ranks paths as "
                "eta = 0 does), or cost='C1'"
            )

    def eta_for(self, scenario: Scenario) -> float:
        """C2's efficiency on ``scenario``: :attr:`eta`, or the scenario's own.

        Raises
        ------
        ValueError
            If the cost is C2 and the scenario's own ``eta`` is 1 (:meth:`check_signal`).
        """
        if self.eta is not None:
            return self.eta
        eta = float(scenario.eta)
        self.check_signal(eta, f"scenario {scenario.name or scenario.hash!r} has eta={eta:g}")
        return eta

    def curve_checker(
        self, scenario: Scenario, model: CostModel | None = None
    ) -> CurveChecker | None:
        """The certified continuous-curve check of this objective on ``scenario``.

        Parameters
        ----------
        scenario : Scenario
            The scenario whose own (not inflated) constraints are checked.
        model : CostModel, optional
            A cost model of the scenario (its end rates and fit settings); default a new
            one.

        Returns
        -------
        CurveChecker or None
            :class:`~attgym.model.certification.CurveChecker` at :attr:`margin_deg`;
            None where nothing is checked: ``feasibility="waypoints"`` or no constraints.
        """
        if not self.continuous or not scenario.constraints:
            return None
        from attgym.model.costs import CostModel

        m = CostModel(scenario) if model is None else model
        return m.curve_checker(scenario.constraints, self.margin_deg)


#: The fields' defaults.
_DEFAULTS = Objective()


def trajectory_cost(cost: str | Objective, who: str) -> str:
    """The trajectory cost (C0, C1, C2) named by a string or by an objective's cost.

    Parameters
    ----------
    cost : str or Objective
    who : str
        What needs it, for the message (:meth:`Objective.trajectory_cost`).

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For an unknown cost (:class:`Objective`'s rule) and for ``"metric"``.
    """
    obj = cost if isinstance(cost, Objective) else Objective(cost)
    return obj.trajectory_cost(who)
