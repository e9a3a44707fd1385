"""The environments' class docstrings are their specs: helpers of the tests that keep them true."""

from __future__ import annotations

import inspect
import re

#: Gymnasium's sections of an environment's docstring, in order.
SECTIONS = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State",
            "Episode End", "Arguments", "Version History"]  # fmt: skip


def arguments_table(doc: str) -> tuple[str, dict[str, str]]:
    """The Arguments block of ``doc`` and its ``name -> default`` rows.

    Fails (AssertionError) if a section is missing or out of Gymnasium's order.
    """
    positions = [doc.index(f"\n{s}\n" + "-" * len(s) + "\n") for s in SECTIONS]
    assert positions == sorted(positions), "sections must follow Gymnasium's order"
    a = SECTIONS.index("Arguments")
    block = doc[positions[a] : positions[a + 1]]
    return block, dict(re.findall(r"^``(\w+)``\s+``(.+?)``\s", block, flags=re.M))


def signature_defaults(cls: type) -> dict[str, str]:
    """``name -> repr(default)`` of ``cls.__init__``'s named parameters."""
    sig = inspect.signature(cls.__init__)
    return {
        k: repr(p.default)
        for k, p in sig.parameters.items()
        if k != "self" and p.kind is not inspect.Parameter.VAR_KEYWORD
    }
