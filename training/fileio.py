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
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["AtomicGroup", "atomic_path", "atomic_write_json", "is_temp_name"]

#: Marker in the names of temporary files (see :func:`is_temp_name`).
TEMP_MARK = ".tmp"


def _umask_mode() -> int:
    """File mode ``0o666`` minus the process umask (what ``open`` would give)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_path(path: Path) -> None:
    """Flush a written file to disk."""
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    """Flush a directory entry (best effort: not every platform allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def is_temp_name(name: str) -> bool:
    """Whether ``name`` is a temporary file of this module (``.<name>.<random>.tmp<suffix>``).

    Parameters
    ----------
    name : str
        A file name (no directory).

    Returns
    -------
    bool
    """
    return name.startswith(".") and TEMP_MARK in name


def _temp_for(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=f"{TEMP_MARK}{path.suffix}"
    )
    os.close(fd)
    os.chmod(tmp, _umask_mode())
    return Path(tmp)


class AtomicGroup:
    """Write several files and move them into place together.

    Use as a context manager: :meth:`stage` returns a temporary path for each
    destination; when the ``with`` block ends without an error, every staged file is
    synced and then moved over its destination in staging order; on an error every
    temporary file is removed and no destination changes.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with AtomicGroup() as g:
    ...     g.stage(d / "a.txt").write_text("a")
    ...     g.stage(d / "b.txt").write_text("b")
    1
    1
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []

    def stage(self, path: str | os.PathLike[str]) -> Path:
        """Temporary path to write the future content of ``path`` to.

        Parameters
        ----------
        path : path-like
            Destination; its directory is created if needed.

        Returns
        -------
        pathlib.Path
            An empty file in the destination's directory, with the destination's suffix.
        """
        dest = Path(path)
        tmp = _temp_for(dest)
        self._staged.append((tmp, dest))
        return tmp

    def commit(self) -> None:
        """Sync every staged file, then move each over its destination (staging order)."""
        for tmp, _ in self._staged:
            _fsync_path(tmp)
        dirs: set[Path] = set()
        for tmp, dest in self._staged:
            os.replace(tmp, dest)
            dirs.add(dest.parent)
        for d in dirs:
            _fsync_dir(d)
        self._staged.clear()

    def abort(self) -> None:
        """Remove every staged temporary file."""
        for tmp, _ in self._staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        self._staged.clear()

    def __enter__(self) -> AtomicGroup:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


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
