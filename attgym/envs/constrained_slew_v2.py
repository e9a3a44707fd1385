"""``attgym/ConstrainedSlew-v2``: v1 whose default observation tells each link its margin.

:class:`ConstrainedSlewEnvV2` is :class:`~attgym.envs.constrained_slew_v1.ConstrainedSlewEnvV1`
with two observation blocks on by default: the per-action turn cosines and the per-action
constraint margin along each link. Episodes, rewards, success and costs are v1's; see the
class docstring for the full specification.
"""

from __future__ import annotations

from typing import Literal

from attgym.constants import DEFAULT_COST, CostName
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.model.scenario import Scenario
from attgym.scenarios.suites import Suite

__all__ = ["ConstrainedSlewEnvV2"]


class ConstrainedSlewEnvV2(ConstrainedSlewEnvV1):
    """``attgym/ConstrainedSlew-v2``: v1 with per-link turn and constraint information.

    Description
    -----------
    The episode of :class:`ConstrainedSlewEnvV1` (v1): the agent walks the constrained
    MRP grid from the start node to the goal node, one link per step, and the episode is
    a success when the final trajectory (the degree-4 B-spline through the visited
    nodes) keeps every constraint along its whole continuous curve. Only the default
    observation differs: it adds, for every action, the turn the link makes
    (``turn_features``) and the worst constraint margin along the link
    (``link_margin_features``). The grid's nodes all keep the constraints, but the curve
    between two of them need not; in v1's default observation an agent sees the cones
    only as rows of geometry and must work out per link whether it cuts one. Everything
    else (actions, rewards, success, costs, ``info``) is v1's, so scores on v1 and v2
    are comparable instance for instance.

    Action Space
    ------------
    As v1: ``Discrete(52)``, the link slots of the current node, masked
    (``action_masks()``, ``info["action_mask"]``).

    Observation Space
    -----------------
    v1's observation with ``turn_features=True`` and ``link_margin_features=True``: 385
    entries with the default ``max_cones = 8`` (:func:`~attgym.envs.observation.observation_layout`
    gives every range). Entries 0-228 are v0's default blocks (the table of
    :class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`); then:

    =========  ====  ====================  =============================================  =======
    Index      Size  Name                  Meaning (units)                                Bounds
    =========  ====  ====================  =============================================  =======
    177-228    52    ``slot_progress``     per action: (d(target, goal) - d(current,      [-4, 4]
                                           goal)) / grid_step, 0 where masked (v0)
    229-280    52    ``slot_turn``         per action: cos of the angle between the       [-1, 1]
                                           link's MRP step and the MRP rate at the node
                                           (0 at rest, 0 where masked)
    281-332    52    ``slot_goal_turn``    per action: cos of the angle between the       [-1, 1]
                                           link's step and the step from its target to
                                           the goal (0 where masked)
    333-384    52    ``slot_link_margin``  per action: the worst signed constraint        [-1, 1]
                                           margin (deg) at the link's target and at 1/4,
                                           1/2, 3/4 of the straight MRP segment to it,
                                           / 10 deg, clipped (0 where the node has no
                                           link in that slot; 1 without constraints)
    =========  ====  ====================  =============================================  =======

    An antipodal link (slots 26-51, from a node on ``|sigma| = 1``) is measured from the
    boundary node's shadow set, the same attitude. The margin table is computed once
    per instance, all links at once (about 8 ms for a ``train`` instance,
    ``bench/bench_reset.py``), and read per step; it describes the straight segment,
    not the fitted curve, so it is a hint rather than a certificate. The rollout and
    feasibility blocks are available as in v1 (``rollout_features``,
    ``feasibility_features``) and come before ``slot_link_margin``.

    Rewards
    -------
    As v1: ``r_t = -(p(n_{t+1}) - p(n_t)) / scale``, with ``p(n)`` the cost (``cost``,
    C1 by default) of the trajectory fitted through ``{start, ..., n, goal}``, so the
    return of an episode that reaches the goal is ``-(C(path) - C(direct)) / scale``
    (:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv` gives the scale and the
    metric variant); with ``violation="penalty"`` also ``-violation_penalty *
    constraint_cost`` on the last step. ``info["constraint_cost"]`` is v1's violation
    depth (deg), non-zero only on the last step.

    Starting State
    --------------
    As v1: the start node of the instance, with its initial rate and wheel speeds; the
    instance is ``scenario``, or from ``suite`` instance ``index``, or one drawn by the
    environment's ``np_random`` at each reset (``reset`` options ``{"scenario": ...}`` or
    ``{"index": i}`` for one episode).

    Episode End
    -----------
    As v1. Termination: the goal node is reached; ``info["is_success"]`` is True only
    when the final trajectory is feasible (its whole curve keeps every constraint,
    certified to 1e-3 deg), and ``info["reached_goal"]`` says whether the goal was
    reached. Truncation: ``max_steps`` steps without reaching it (default ``4 (N -
    1)``). ``info["constraint_margin_deg"]`` is set at the end of every episode.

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
    ``turn_features``            ``True``      the per-action turn cosines (104 entries)
    ``rollout_features``         ``False``     add the per-action rollout costs (156 entries)
    ``render_mode``              ``None``      None, "rgb_array" or "ansi"
    ``violation``                ``'fail'``    "fail": a violating episode is no success;
                                               "penalty": also reward -penalty * depth
    ``violation_penalty``        ``1.0``       reward units per degree of violation depth
    ``feasibility_features``     ``False``     add the least-cost feasible rollout action
                                               (52 entries; needs ``rollout_features``)
    ``link_margin_features``     ``True``      each link's worst constraint margin along
                                               its segment (52 entries)
    ===========================  ============  ================================================

    Version History
    ---------------
    * v2: ``turn_features`` and the new ``link_margin_features`` (block
      ``slot_link_margin``) on by default; episodes, rewards and scores as v1.
    * v1: success means a feasible final trajectory, the constraint signal.
    * v0: initial release (attgym 0.1).
    """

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
        turn_features: bool = True,
        rollout_features: bool = False,
        render_mode: str | None = None,
        violation: Literal["fail", "penalty"] = "fail",
        violation_penalty: float = 1.0,
        feasibility_features: bool = False,
        link_margin_features: bool = True,
    ) -> None:
        super().__init__(
            scenario, suite, suite_size, index, cost, eta, max_steps, invalid_action,
            invalid_action_penalty, mask_visited, max_cones, turn_features,
            rollout_features, render_mode, violation, violation_penalty,
            feasibility_features, link_margin_features,
        )  # fmt: skip
