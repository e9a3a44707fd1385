"""``attgym/ConstrainedSlew-v1``: v0 with feasible success and a constraint signal.

:class:`ConstrainedSlewEnvV1` subclasses v0's
:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`: the same actions,
observations, rewards and step limit; success needs a feasible final trajectory, and
``info["constraint_cost"]`` reports the violation depth. See its class docstring for
the full specification (docs/design.md §5.7 and 7.7).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from attgym.constants import DEFAULT_COST, CostName
from attgym.envs.constrained_slew import ConstrainedSlewEnv
from attgym.model.limits import check_bool, is_finite_real
from attgym.model.scenario import Scenario
from attgym.scenarios.suites import Suite

__all__ = ["VIOLATIONS", "ConstrainedSlewEnvV1"]

#: What a violation does in ``attgym/ConstrainedSlew-v1`` (argument ``violation``).
VIOLATIONS = ("fail", "penalty")


class ConstrainedSlewEnvV1(ConstrainedSlewEnv):
    """``attgym/ConstrainedSlew-v1``: v0 with feasible success and a constraint signal.

    Description
    -----------
    The episode of :class:`ConstrainedSlewEnv` (v0): the same actions, observations,
    rewards and step limit. What changes is what success means and what the agent is
    told about constraints (docs/design.md §5.7 and 7.7).

    Action Space
    ------------
    As v0: ``Discrete(52)``, the link slots of the current node, masked.

    Observation Space
    -----------------
    As v0 (229 entries by default). With ``feasibility_features=True`` (which needs
    ``rollout_features=True`` and a cost other than ``"metric"``) one block of 52 follows
    ``slot_rollout_best`` (:func:`observation_layout` with ``feasibility_features=True``;
    541 entries with ``turn_features`` and the default ``max_cones``):

    ==========  ====  ==============================  ==================================  ======
    Index       Size  Name                            Meaning                             Bounds
    ==========  ====  ==============================  ==================================  ======
    next 52     52    ``slot_rollout_feasible_best``  1 for the rated action(s) of least  [0, 1]
                                                      ``R(a)`` among those whose rollout
                                                      completion's whole curve is
                                                      certified to keep every
                                                      constraint (ties within 1e-9
                                                      relative), 0 elsewhere (all 0 if
                                                      none is feasible)
    ==========  ====  ==============================  ==================================  ======

    With ``link_margin_features=True`` one more block of 52 follows (after
    ``slot_rollout_feasible_best`` where present; on by default in
    :class:`~attgym.envs.constrained_slew_v2.ConstrainedSlewEnvV2`):

    ==========  ====  ====================  ============================================  ======
    Index       Size  Name                  Meaning                                       Bounds
    ==========  ====  ====================  ============================================  ======
    next 52     52    ``slot_link_margin``  per action: the worst signed constraint       [-1, 1]
                                            margin (deg) at 1/4, 1/2, 3/4 and 1 of the
                                            way along the straight MRP segment from the
                                            current node to the link's target, / 10 deg,
                                            clipped; 0 where the node has no link in
                                            that slot, 1 on every link of a scenario
                                            without constraints
    ==========  ====  ====================  ============================================  ======

    Both nodes of a link keep every constraint (the grid removes the others), but the
    curve between them need not: a link whose segment cuts a cone reads below 0. The
    table is computed once per instance (compiled, all links at once) and read per step;
    it describes the straight segment, not the fitted curve, so it is a hint, not a
    certificate.

    The curve checked is the one whose cost ``R(a)`` the rollout block rates: the
    trajectory through ``{start, ..., n, target(a)}`` completed by the metric shortest
    path to the goal; feasible means its certified decision margin at 0 deg is positive
    (:meth:`attgym.model.certification.CurveChecker.path_margin`, tolerance 1e-3 deg: a
    violating curve is never marked). The completions are checked in ascending order of
    ``R(a)`` up to the first feasible one and its ties, so a step usually checks one
    curve. When no rated action (those nearer the goal) has a feasible completion, the
    block rates the other valid actions the same way (completions that detour); the v0
    blocks are unchanged. Taking the marked action keeps a feasible completion in hand
    (the next hop of that completion has the same curve), so greedy on this block stays
    feasible once it is; it is all 0 only where no one-link completion is feasible.
    Step time: ``bench/bench_env_v1.py --features``.

    Rewards
    -------
    As v0, plus, with ``violation="penalty"``, ``-violation_penalty * constraint_cost``
    on the last step of an episode.

    Constraint signal (Safety-Gymnasium convention: a cost beside the reward)
    ``info["constraint_cost"]`` (float, >= 0, degrees) on every step and reset. It is 0
    until the episode ends; on its last step it is the violation depth of the final
    trajectory, ``max(0, -m)`` with ``m`` its certified worst margin in degrees
    (:func:`attgym.model.certification.reported_margin_deg`; for a truncated episode the
    trajectory ``{start, ..., n_T, goal}``, as the truncated return uses). So an
    episode's sum of ``constraint_cost`` is exactly the final trajectory's violation
    measure, and an episode with sum 0 is feasible: a constrained-RL method bounds its
    expected sum (Lagrangian PPO, CPO). The signal is sparse because a dense difference
    of the intermediate trajectories' depths would be negative whenever a later waypoint
    repairs the curve, and Safety-Gymnasium's costs are non-negative.
    ``info["cost"]`` is still v0's path cost ``p(n)``, not this signal.

    Starting State
    --------------
    As v0.

    Episode End
    -----------
    As v0: termination at the goal node, truncation after ``max_steps``. At the goal
    ``info["reached_goal"]`` is True, and ``info["is_success"]`` is True only when the
    final trajectory is feasible (its whole continuous curve keeps every constraint,
    certified to 1e-3 deg). ``info["constraint_margin_deg"]`` is set at the end of every
    episode: for a violating trajectory its certified worst margin (within 1e-3 deg), for
    a feasible one a certified positive lower bound of it.

    Arguments
    ---------
    ===========================  ============  ================================================
    Argument                     Default       Meaning
    ===========================  ============  ================================================
    ``scenario``                 ``None``      fixed instance (a Scenario); excludes ``suite``
    ``suite``                    ``None``      suite name or Suite; None = "train" unless fixed
    ``suite_size``               ``None``      instances of the named suite (default its size)
    ``index``                    ``None``      fixed suite instance; None = drawn per reset
    ``cost``                     ``'C1'``      reward cost: "C1", "C2", "C0" or "metric"
    ``eta``                      ``None``      C2 regeneration efficiency; None = scenario's
    ``max_steps``                ``None``      step limit, 1..100000; None = 4 (N - 1)
    ``invalid_action``           ``'raise'``   masked action: "raise" or "noop" (penalised)
    ``invalid_action_penalty``   ``0.1``       reward cost of a no-op step (reward units)
    ``mask_visited``             ``False``     also mask links to visited nodes
    ``max_cones``                ``8``         cone rows of the observation
    ``turn_features``            ``False``     add the per-action turn cosines (104 entries)
    ``rollout_features``         ``False``     add the per-action rollout costs (156 entries)
    ``render_mode``              ``None``      None, "rgb_array" or "ansi"
    ``violation``                ``'fail'``    "fail": a violating episode is no success;
                                               "penalty": also reward -penalty * depth
    ``violation_penalty``        ``1.0``       reward units per degree of violation depth
    ``feasibility_features``     ``False``     add the least-cost feasible rollout action
                                               (52 entries; needs ``rollout_features``)
    ``link_margin_features``     ``False``     add each link's worst constraint margin
                                               along its segment (52 entries)
    ===========================  ============  ================================================

    Version History
    ---------------
    * v1: success means a feasible final trajectory; ``info["constraint_cost"]``,
      ``info["constraint_margin_deg"]``, ``info["reached_goal"]``; the ``violation`` and
      ``violation_penalty`` arguments; the optional ``feasibility_features`` observation
      block ``slot_rollout_feasible_best`` (off by default). Added since, off by
      default (the default environment is unchanged): ``link_margin_features``.
    * v0: initial release (attgym 0.1); unchanged and reproducible.
    """

    violation: str
    violation_penalty: float

    #: The feasibility rule of success (:attr:`objective`): the whole curve, margin 0.
    feasibility: ClassVar[str] = "continuous"

    def __init__(
        self,
        scenario: Scenario | None = None,
        suite: str | Suite | None = None,
        suite_size: int | None = None,
        index: int | None = None,
        cost: CostName = DEFAULT_COST,
        eta: float | None = None,
        max_steps: int | None = None,
        invalid_action: Literal["raise", "noop"] = "raise",
        invalid_action_penalty: float = 0.1,
        mask_visited: bool = False,
        max_cones: int = 8,
        turn_features: bool = False,
        rollout_features: bool = False,
        render_mode: str | None = None,
        violation: Literal["fail", "penalty"] = "fail",
        violation_penalty: float = 1.0,
        feasibility_features: bool = False,
        link_margin_features: bool = False,
    ) -> None:
        check_bool("feasibility_features", feasibility_features)
        check_bool("link_margin_features", link_margin_features)
        self.link_margin_features = bool(link_margin_features)
        if feasibility_features and not rollout_features:
            raise ValueError(
                "feasibility_features=True rates the rollout completions of rollout_features: "
                "pass rollout_features=True too"
            )
        if feasibility_features and cost == "metric":
            raise ValueError(
                "feasibility_features=True needs a fitted rollout curve: cost='metric' fits "
                "none; use cost 'C1', 'C2' or 'C0'"
            )
        self.feasibility_features = bool(feasibility_features)
        if violation not in VIOLATIONS:
            raise ValueError(f"violation={violation!r} must be one of {list(VIOLATIONS)}")
        if not is_finite_real(violation_penalty) or float(violation_penalty) < 0.0:
            raise ValueError(
                f"violation_penalty={violation_penalty!r} must be a finite number >= 0"
            )
        self.violation = violation
        self.violation_penalty = float(violation_penalty)
        super().__init__(
            scenario, suite, suite_size, index, cost, eta, max_steps, invalid_action,
            invalid_action_penalty, mask_visited, max_cones, turn_features,
            rollout_features, render_mode,
        )  # fmt: skip

    def _feasibility_obs(self) -> bool:
        return self.feasibility_features

    def _link_margin_obs(self) -> bool:
        return self.link_margin_features

    def _info(self, dead_end: bool, invalid: bool, success: bool) -> dict[str, Any]:
        info = super()._info(dead_end, invalid, success)
        info["constraint_cost"] = 0.0
        info["reached_goal"] = success
        return info

    def _episode_end(
        self, info: dict[str, Any], reward: float, at_goal: bool, margin: float | None = None
    ) -> float:
        """End the episode (as v0) and score the final trajectory's constraints."""
        reward = super()._episode_end(info, reward, at_goal)
        margin = self._final_margin(at_goal) if margin is None else math.degrees(margin)
        depth = max(0.0, -margin) if math.isfinite(margin) else 0.0
        info["constraint_margin_deg"] = margin
        info["constraint_cost"] = depth
        info["is_success"] = at_goal and margin > 0.0
        if self.violation == "penalty" and depth > 0.0:
            reward = float(reward) - self.violation_penalty * depth
        return reward

    def _final_margin(self, at_goal: bool) -> float:
        """Certified worst margin (deg) of the episode's final trajectory."""
        inst = self._inst
        assert inst is not None
        if not inst.scenario_constraints:
            return math.inf
        wp = inst.sigma[self._nodes[: self._n_path]]
        if not at_goal:
            wp = np.vstack([wp, inst.sigma_goal[None, :]])
        checker = inst.curve_checker  # built once per instance
        quick = None
        if at_goal:  # the last step checked it?
            quick = self._known_margin(inst.i_goal, self._n_path - 1)
        if quick is None:
            quick = checker.path_margin(wp)  # decision at 0, stops early: cheap when feasible
        if quick > 0.0:
            return math.degrees(quick)  # a certified positive lower bound
        return checker.reported_margin_deg(wp)  # the depth, certified to 1e-3 deg
