"""The object layer: spacecraft, constraints, scenarios, the grid, trajectories and costs.

Objects over the pure functions of :mod:`attgym.core`, validated at construction:

* :mod:`~attgym.model.spacecraft` - :class:`Spacecraft` (inertia, wheels, limits);
* :mod:`~attgym.model.constraints` - :class:`KeepOut` and :class:`KeepIn` cones;
* :mod:`~attgym.model.scenario` - :class:`Scenario` (its ranges in :mod:`~attgym.model.limits`);
* :mod:`~attgym.model.mrp_grid` - :class:`MRPGrid`, the constrained MRP grid;
* :mod:`~attgym.model.problem` - a scenario's problem graph, built and cached once;
* :mod:`~attgym.model.trajectory` - :class:`Trajectory`, the degree-4 B-spline;
* :mod:`~attgym.model.costs` - :func:`evaluate_path` and :class:`CostModel` (C0, C1, C2);
* :mod:`~attgym.model.certification` - the margin and the continuous-curve check.
"""
