"""The ``attgym`` command-line tool.

Subcommands live in :mod:`attgym.commands`, one module each, and are found at start-up:
a module there that defines ``register(subparsers)`` adds its subcommand (an
:class:`argparse` sub-parser whose ``func`` default takes the parsed arguments and
returns the exit code). ``plan`` and ``reproduce`` come with attgym; adding e.g.
``attgym/commands/evaluate.py`` adds ``attgym evaluate`` without touching this file.
Modules whose name starts with ``_`` are skipped.

Exit codes: 0 success; 1 a planning failure or a reproduced claim that does not hold;
2 a usage error or a bad input file (one-line message, no traceback); 130 interrupted.

The helpers the subcommands share (scenario files, atomic writes, the trajectory CSV,
tables, :class:`CLIError`) live in :mod:`attgym.commands._common` and are re-exported
here; the scenario-file schema is documented there (``attgym plan --help`` prints it).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import pkgutil
import sys
from collections.abc import Iterator, Sequence
from typing import Any

from attgym.commands._common import (
    SCENARIO_EPILOG,
    CLIError,
    atomic_open,
    atomic_write_text,
    version,
)
from attgym.io import ctrl_c_guard

# The subcommands' shared helpers are attgym.commands._common's; these are re-exported
# for the callers that read them here.
__all__ = [
    "SCENARIO_EPILOG",
    "CLIError",
    "atomic_open",
    "atomic_write_text",
    "build_parser",
    "main",
]


# -- parser -------------------------------------------------------------------------------------
def _command_modules() -> list[Any]:
    import attgym.commands as pkg

    mods = []
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        try:
            mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
        except Exception as exc:  # one broken command must not disable the others
            print(f"attgym: skipping command module {info.name!r}: {exc!r}", file=sys.stderr)
            continue
        if hasattr(mod, "register"):
            mods.append(mod)
    mods.sort(key=lambda m: (getattr(m, "ORDER", 100), m.__name__))
    return mods


def build_parser() -> argparse.ArgumentParser:
    """The ``attgym`` parser with every subcommand of :mod:`attgym.commands` registered."""
    parser = argparse.ArgumentParser(
        prog="attgym",
        description=(
            "Constrained spacecraft attitude slews: plan with A* on the MRP grid, evaluate "
            "wheel torques, speeds and power, reproduce Calaon & Schaub (IAC-22)."
        ),
        epilog="Run 'attgym COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"attgym {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in _command_modules():
        mod.register(sub)
    return parser


@contextlib.contextmanager
def _escaped_output() -> Iterator[None]:
    """Print what the terminal cannot encode as backslash escapes while a command runs.

    A file name that is not UTF-8 (or text the terminal's encoding lacks) is printed
    escaped instead of ending the command after its files are written.
    """
    streams = [s for s in (sys.stdout, sys.stderr) if isinstance(s, io.TextIOWrapper)]
    before = [s.errors for s in streams]
    for s in streams:
        s.reconfigure(errors="backslashreplace")
    try:
        yield
    finally:
        for s, errors in zip(streams, before, strict=True):
            s.reconfigure(errors=errors)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``attgym`` tool.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit code (module docstring).
    """
    from attgym.planning import PlanningError

    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:  # --help, --version, usage errors
        return int(exc.code) if isinstance(exc.code, int) else 2
    prog = f"attgym {args.command}"
    with _escaped_output(), ctrl_c_guard():  # a Ctrl-C numba would lose is delivered
        try:
            return int(args.func(args))
        except CLIError as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
        except PlanningError as exc:
            print(f"{prog}: planning failed: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt as exc:  # a RunInterrupted says where the resume starts
            print(f"{prog}: interrupted" + (f": {exc}" if str(exc) else ""), file=sys.stderr)
            return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
