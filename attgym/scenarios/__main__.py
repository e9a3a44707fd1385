"""``python -m attgym.scenarios [--check] [--workers W] [SUITE ...]``: the stored suites.

Draws the suites that own a stored file (:mod:`attgym.scenarios.store`) and writes their
files, or, with ``--check``, compares every stored instance with a fresh draw.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from attgym.scenarios.store import DATA_DIR, build, check
from attgym.scenarios.suites import SUITE_VERSIONS, SuiteSpec


def owners() -> dict[str, SuiteSpec]:
    """The suites that own a stored file, by id."""
    return {
        sid: sp
        for sid, sp in SUITE_VERSIONS.items()
        if sp.stored and sp.data_id in ("", sid) and sp.seed_base is not None
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    own = owners()
    p = argparse.ArgumentParser(
        prog="python -m attgym.scenarios",
        description="Draw the stored suites and write their files (or --check them).",
    )
    p.add_argument("suites", nargs="*", help=f"suite ids (default: {' '.join(own)})")
    p.add_argument("--check", action="store_true", help="compare the files with fresh draws")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", default=str(DATA_DIR), help="destination folder")
    args = p.parse_args(argv)
    unknown = [s for s in args.suites if s not in own]
    if unknown:
        p.error(f"{unknown} own no stored file; the stored suites are {list(own)}")
    specs = [own[s] for s in args.suites] if args.suites else list(own.values())
    if args.check:
        return 1 if check(specs, workers=args.workers) else 0
    build(specs, out_dir=args.out, workers=args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
