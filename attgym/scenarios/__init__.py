"""Maneuver instances: the seeded generator, the versioned suites and the paper's cases.

* :func:`sample` - one feasible instance from an integer seed (:mod:`.sampling`);
* :class:`Suite`, :func:`get_suite`, :data:`SUITES` - the named, versioned benchmark
  suites ``train``, ``test``, ``hard`` and ``paper`` (:mod:`.suites`);
* :func:`paper_case` - the paper's cases (a)-(d) (:mod:`.paper`).
"""

from __future__ import annotations

from attgym.scenarios.paper import paper_case
from attgym.scenarios.sampling import InfeasibleError, sample
from attgym.scenarios.suites import SUITES, Suite, get_suite

__all__ = ["SUITES", "InfeasibleError", "Suite", "get_suite", "paper_case", "sample"]
