"""Subcommands of the ``attgym`` tool, one module each (see :mod:`attgym.cli`).

A module here that defines ``register(subparsers)`` is picked up by
:func:`attgym.cli.build_parser`; its optional ``ORDER`` (int, default 100) sorts the
commands in ``attgym --help``. Its sub-parser sets ``func`` (``args -> exit code``) with
``set_defaults``. Raise :class:`attgym.commands._common.CLIError` (also
``attgym.cli.CLIError``) for usage and input errors; the shared helpers are in
:mod:`attgym.commands._common`.
"""
