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

The implementation is attgym's own (:mod:`attgym.io`, where these names are defined),
shared with the CLI and the benchmark: files get the permissions a plain ``open`` gives
(the umask is honoured). This module re-exports them for the training scripts.
"""

from __future__ import annotations

from attgym.io import TEMP_MARK, AtomicGroup, atomic_path, atomic_write_json, is_temp_name

__all__ = ["TEMP_MARK", "AtomicGroup", "atomic_path", "atomic_write_json", "is_temp_name"]
