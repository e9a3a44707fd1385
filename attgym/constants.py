"""Names shared across attgym, defined once (a leaf module: it imports nothing of attgym).

===================  ==============================================================
name                 meaning
===================  ==============================================================
:data:`ENV_ID`       ``attgym/ConstrainedSlew-v0``, the environment (its id carries its
                     version); results and policies record it
:data:`ENV_ID_V1`    ``attgym/ConstrainedSlew-v1``, v0 plus the continuous-curve check
:data:`COST_NAMES`   ``("C0", "C1", "C2")``, the costs of docs/design.md §5
:data:`REFERENCE_ETA`  0, C2's regeneration efficiency in the stored A* references
:data:`DEFAULT_BEAM_WIDTH`  16, the width of the ``beam-C1`` baseline
:data:`BEST_KNOWN_BEAM_WIDTH`  64, the beam width of the stored best-known search
:data:`__version__`  attgym's version (as in ``pyproject.toml``)
===================  ==============================================================
"""

from __future__ import annotations

__all__ = [
    "BEST_KNOWN_BEAM_WIDTH",
    "COST_NAMES",
    "DEFAULT_BEAM_WIDTH",
    "ENV_ID",
    "ENV_ID_V1",
    "REFERENCE_ETA",
    "__version__",
]

__version__ = "0.1.0"

#: Gymnasium id of the environment (v0).
ENV_ID = "attgym/ConstrainedSlew-v0"

#: Gymnasium id of v1: the feasible environment (docs/design.md §7.7).
ENV_ID_V1 = "attgym/ConstrainedSlew-v1"

#: The costs of a trajectory (docs/design.md §5): hub torque, wheel torque, motor energy.
COST_NAMES = ("C0", "C1", "C2")

#: Regeneration efficiency of the stored references' C2.
REFERENCE_ETA = 0.0

#: Paths per layer of ``plan(method="beam")``: the ``beam-C1`` baseline.
DEFAULT_BEAM_WIDTH = 16

#: Paths per layer of the beam in ``plan(method="best")``: the stored best-known costs.
BEST_KNOWN_BEAM_WIDTH = 64
