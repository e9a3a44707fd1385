"""Atomic file writes for checkpoints, policies and run records.

Every file the training scripts produce is first written to a temporary file in the
destination's directory, flushed and synced, then moved over the destination with
:func:`os.replace` (atomic on POSIX and Windows within one file system). A reader, or a
run resumed after a crash, thus sees either the old or the new file, never a partial one.
Temporary names are ``.<name>.<random>.tmp<suffix>`` (the destination's suffix kept, so
writers that append a suffix, like Stable-Baselines3's ``save``, leave the name alone) and
are removed on any error.

:class:`AtomicGroup` commits several files together: all are written first and only then
moved into place, so a failure while writing leaves every destination as it was.

The implementation is attgym's own (:mod:`attgym.io`), shared with the CLI and the
benchmark: files get the permissions a plain ``open`` gives (the umask is honoured).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from attgym.io import TEMP_MARK, AtomicGroup, is_temp_name

__all__ = ["TEMP_MARK", "AtomicGroup", "atomic_path", "atomic_write_json", "is_temp_name"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Temporary path whose content replaces ``path`` when the ``with`` block succeeds.

    Parameters
    ----------
    path : path-like
        Destination file.

    Yields
    ------
    pathlib.Path
        Temporary file in the destination's directory, with the same suffix.
    """
    with AtomicGroup() as group:
        yield group.stage(path)


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as indented, strict JSON (no NaN or infinity) to ``path`` atomically.

    Parameters
    ----------
    path : path-like
    obj : JSON-able object

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    text = json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
