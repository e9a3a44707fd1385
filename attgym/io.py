"""Atomic file writes and output folders, shared by the CLI, the benchmark and training.

Every file attgym writes goes first to a temporary file in the destination's folder,
which is flushed and synced and then moved over the destination with :func:`os.replace`
(atomic on POSIX and Windows within one file system): a reader, or a run resumed after a
crash, sees the old file or the new one, never a partial one. On any error the temporary
file is removed and the destination is left as it was.

Permissions are those a plain ``open(path, "w")`` would give: the mode of the file that
is replaced, or ``0o666`` less the process umask for a new file (``tempfile.mkstemp``
alone would leave ``0o600``).

Temporary names are ``.<name>.<random>.tmp<suffix>`` (the destination's suffix kept, so
that writers which append a suffix, like Stable-Baselines3's ``save``, leave the name
alone); :func:`is_temp_name` recognises them.

* :func:`atomic_write_bytes`, :func:`atomic_write_text`, :func:`atomic_open` - one file;
* :class:`AtomicGroup` - several files moved into place together, after all were written;
* :class:`OutputFolder` - the output folder of one command run (``attgym plan --out``):
  checked before the work starts, refused when it holds files of another run unless
  ``overwrite``, and replaced as a whole set;
* :func:`staged_folder` - a set of files (subfolders too) written into a temporary
  folder and moved into place together at the end (``attgym benchmark``);
* :func:`atomic_path`, :func:`atomic_write_json` - a temporary path for writers that
  take a path (SB3's ``save``), strict JSON;
* :func:`ctrl_c_guard` - a Ctrl-C delivered in Python code, never inside numba's callbacks
  (where the interrupt would be lost);
* :func:`load_json` - the JSON reader of scenario, run and policy files: an object
  with a key twice is refused (:func:`reject_duplicate_keys`), as TOML does;
* provenance: :func:`sha256_file`, :func:`utc_now`, :func:`dist_version`,
  :func:`package_versions`, :func:`machine_info` - what the benchmark's run files, the
  training records and ``attgym reproduce`` record about a file, a time, the software
  and the machine.

This module imports nothing from attgym (no import cycles).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import json
import os
import platform
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import IO, Any

__all__ = [
    "TEMP_MARK",
    "AtomicGroup",
    "OutputFolder",
    "OutputFolderError",
    "atomic_open",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_folder",
    "ctrl_c_deferred",
    "ctrl_c_guard",
    "dist_version",
    "is_temp_name",
    "load_json",
    "machine_info",
    "new_file_mode",
    "package_versions",
    "reject_duplicate_keys",
    "sha256_file",
    "staged_folder",
    "utc_now",
]

#: Marker in the names of temporary files (see :func:`is_temp_name`).
TEMP_MARK = ".tmp"


def _umask() -> int:
    """The process umask, read without changing it where the OS allows (thread-safe)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: read it by setting it, and set it back at once
    os.umask(mask)
    return mask


def new_file_mode(path: str | os.PathLike[str]) -> int:
    """Permission bits a write to ``path`` should give the file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    int
        The mode of the existing file at ``path``, or ``0o666`` less the umask (what
        ``open`` gives a new file).
    """
    try:
        return os.stat(path).st_mode & 0o7777
    except (FileNotFoundError, NotADirectoryError):
        return 0o666 & ~_umask()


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


def _temp_for(dest: Path) -> tuple[int, Path]:
    """Create the temporary file of ``dest`` (folder created); returns (fd, path)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    mode = new_file_mode(dest)
    fd, tmp = tempfile.mkstemp(
        dir=dest.parent, prefix=f".{dest.name}.", suffix=f"{TEMP_MARK}{dest.suffix}"
    )
    try:
        os.chmod(tmp, mode)  # mkstemp creates 0o600
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return fd, Path(tmp)


def _fsync_dir(path: Path) -> None:
    """Flush a directory entry (best effort: not every platform allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    r"""Open a temporary file next to ``path``; on success it replaces ``path``.

    Parameters
    ----------
    path : path-like
        Destination; its folder is created if missing.
    mode : {"w", "wb"}
        Text (UTF-8, ``\n`` line ends) or binary.

    Yields
    ------
    file object
        Flushed and synced, then moved over ``path`` (:func:`os.replace`) when the
        ``with`` block ends without an error; on an error the temporary file is removed
        and ``path`` is left as it was.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode={mode!r} must be 'w' or 'wb'")
    dest = Path(path)
    fd, tmp = _temp_for(dest)
    try:
        if mode == "wb":
            f: IO[Any] = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`); returns the path.

    Parameters
    ----------
    path : path-like
        Destination; its folder is created if missing.
    data : bytes

    Returns
    -------
    Path
    """
    with atomic_open(path, "wb") as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    return atomic_write_bytes(path, text.encode("utf-8"))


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
            Destination; its folder is created if needed.

        Returns
        -------
        pathlib.Path
            An empty file in the destination's folder, with the destination's suffix and
            the permissions :func:`new_file_mode` gives.
        """
        dest = Path(path)
        fd, tmp = _temp_for(dest)
        os.close(fd)
        self._staged.append((tmp, dest))
        return tmp

    def commit(self) -> list[Path]:
        """Sync every staged file, then move each over its destination (staging order).

        Returns
        -------
        list of Path
            The destinations.
        """
        for tmp, _ in self._staged:
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        dirs: set[Path] = set()
        done = []
        for tmp, dest in self._staged:
            os.replace(tmp, dest)
            dirs.add(dest.parent)
            done.append(dest)
        for d in dirs:
            _fsync_dir(d)
        self._staged.clear()
        return done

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


# --------------------------------------------------------------------------- output folders


class OutputFolderError(ValueError):
    """An output folder that can not be used (a file, unwritable, or another run's)."""


def check_output_folder(path: str | os.PathLike[str], what: str = "--out") -> Path:
    """Check, before any work, that ``path`` can be an output folder; create it.

    Parameters
    ----------
    path : path-like
    what : str
        How the folder is named in messages (the option).

    Returns
    -------
    Path
        The folder (it exists afterwards).

    Raises
    ------
    OutputFolderError
        If ``path`` is an existing file (or lies under one), can not be created, or is
        not writable.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputFolderError(f"{what} {str(p)!r} is an existing file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(
            f"{what} {str(p)!r}: cannot create the folder ({exc.strerror or exc})"
        ) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{what} {str(p)!r}: the folder is not writable")
    try:  # access() can be wrong (root, ACLs, read-only mounts): really create a file
        fd, probe = tempfile.mkstemp(dir=p, prefix=".attgym-probe.", suffix=TEMP_MARK)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputFolderError(
            f"{what} {str(p)!r}: cannot write into the folder ({exc.strerror or exc})"
        ) from None
    return p


class OutputFolder:
    """The output folder of one run, which the run owns and replaces as a whole.

    Opening checks the folder (:func:`check_output_folder`) and claims it: an exclusive
    lock on the folder (``flock``, held until :meth:`close`) refuses a second run writing
    into it at the same time, and a folder that already holds files is refused unless
    ``overwrite`` (a foreign folder, or the output of an earlier run). Files are written
    with :meth:`stage` and appear together at :meth:`commit`, which also removes the
    files of the earlier run that this run did not write again (listed in its
    :data:`MANIFEST`), so the folder never mixes two runs' outputs. Files that no run of
    this tool wrote are never deleted.

    Parameters
    ----------
    path : path-like
    tool : str
        The command, for messages and the manifest (``"attgym plan"``).
    overwrite : bool
        Accept a non-empty folder (``--overwrite``).
    what : str
        The option naming the folder, for messages.

    Raises
    ------
    OutputFolderError
        If the folder can not be used (see above).
    """

    #: The manifest of the files of the last run, written into the folder by :meth:`commit`.
    MANIFEST = ".attgym-output.json"

    def __init__(
        self,
        path: str | os.PathLike[str],
        tool: str,
        overwrite: bool = False,
        what: str = "--out",
    ) -> None:
        self.path = check_output_folder(path, what)
        self.tool = tool
        self._group = AtomicGroup()
        self._names: list[str] = []
        self._lock_fd: int | None = None
        self._lock()
        try:
            self._previous = self._read_manifest()
            present = sorted(
                q.name
                for q in self.path.iterdir()
                if q.name != self.MANIFEST and not is_temp_name(q.name)
            )
            if present and not overwrite:
                owner = (
                    f"the output of an earlier {self._previous_tool} run"
                    if self._previous is not None
                    else "files of another program or run"
                )
                shown = ", ".join(present[:3]) + (" ..." if len(present) > 3 else "")
                raise OutputFolderError(
                    f"{what} {str(self.path)!r} is not empty: it holds {owner} ({shown}); "
                    "choose another folder or pass --overwrite to replace that output"
                )
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        """Take an exclusive lock on the folder itself (released by :meth:`close`)."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return
        fd = os.open(self.path, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise OutputFolderError(
                f"{str(self.path)!r}: another {self.tool} run is writing into this folder now"
            ) from None
        self._lock_fd = fd

    def _read_manifest(self) -> dict[str, Any] | None:
        self._previous_tool = "attgym"
        try:
            doc = json.loads((self.path / self.MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or not isinstance(doc.get("files"), list):
            return None
        self._previous_tool = str(doc.get("tool", "attgym"))
        return doc

    def stage(self, name: str) -> Path:
        """Temporary path for the file ``name`` of this run (moved into place at commit).

        Parameters
        ----------
        name : str
            A plain file name (no folder part).

        Returns
        -------
        Path
        """
        if Path(name).name != name or name in (self.MANIFEST, "", ".", ".."):
            raise ValueError(f"output file name {name!r} must be a plain file name")
        self._names.append(name)
        return self._group.stage(self.path / name)

    def commit(self) -> list[Path]:
        """Move every staged file into place, drop the earlier run's others, write the manifest.

        Returns
        -------
        list of Path
            The files of this run, in staging order.
        """
        files = self._group.commit()
        keep = set(self._names)
        if self._previous is not None:
            for name in self._previous["files"]:
                if isinstance(name, str) and Path(name).name == name and name not in keep:
                    with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                        (self.path / name).unlink()
        doc = {"tool": self.tool, "files": list(self._names)}
        atomic_write_text(self.path / self.MANIFEST, json.dumps(doc, indent=1) + "\n")
        return files

    def close(self) -> None:
        """Remove uncommitted temporary files and release the lock."""
        self._group.abort()
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close()


@contextlib.contextmanager
def ctrl_c_deferred() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) that arrives during the block; it is delivered after it.

    For short blocks that must not be cut in the middle: moving a set of files into
    place, or ``concurrent.futures.wait``, which a ``KeyboardInterrupt`` can leave holding
    the futures' locks (the pool's manager thread then blocks on them, and so does the
    interpreter's exit).
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or previous is None:
        yield  # only the main thread handles signals; a handler set outside Python stays
        return
    held: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        signal.raise_signal(signal.SIGINT)  # to the handler it was meant for


#: Seconds after which :func:`ctrl_c_guard` sends again a Ctrl-C that landed in numba.
_CTRL_C_AGAIN_S = 0.001

#: The SIGINT handlers :func:`ctrl_c_guard` has installed (a guard inside a guard).
_GUARD_HANDLERS: set[Callable[[int, Any], None]] = set()


def _in_numba_callback(frame: FrameType | None) -> bool:
    """Whether ``frame`` runs inside numba's unpickling for compiled code (or under it)."""
    while frame is not None:
        code = frame.f_code
        if code.co_name == "_numba_unpickle" and frame.f_globals.get("__name__", "") == (
            "numba.core.serialize"
        ):
            return True
        frame = frame.f_back
    return False


@contextlib.contextmanager
def ctrl_c_guard() -> Iterator[None]:
    """Deliver a Ctrl-C (SIGINT) in Python code, never inside numba's callbacks.

    A numba function whose result holds a new array calls back into Python to box it
    (``numba.core.serialize._numba_unpickle``), and a Ctrl-C during the compiled call is
    raised there, at the first Python code that runs. When the array is inside a tuple,
    numba loses that ``KeyboardInterrupt``: it drops it, so a long loop runs on to its
    end, or leaves it set under a valid result, which Python then reports as a
    ``SystemError``. Inside the block a Ctrl-C that lands in such a callback is sent
    again a millisecond later (from a timer thread, until it lands elsewhere); anywhere
    else it is raised at once, by the handler that was there before.

    A no-op outside the main thread, or where SIGINT is not Python's own handler
    (``signal.default_int_handler``, or a guard's around it): a Ctrl-C that is ignored,
    kills the process, or goes to the caller's own handler stays so.

    Examples
    --------
    >>> with ctrl_c_guard():
    ...     pass  # a loop over compiled calls
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or not (
        previous is signal.default_int_handler or previous in _GUARD_HANDLERS
    ):
        yield
        return
    outer: Callable[[int, Any], Any] = previous

    def handler(signum: int, frame: FrameType | None) -> None:
        if _in_numba_callback(frame):  # send it again, to land once numba has returned
            again = threading.Timer(_CTRL_C_AGAIN_S, signal.raise_signal, (signum,))
            again.daemon = True
            again.start()
            return
        outer(signum, frame)  # raises KeyboardInterrupt (Python's handler, at the end)

    _GUARD_HANDLERS.add(handler)
    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _GUARD_HANDLERS.discard(handler)


@contextlib.contextmanager
def staged_folder(dest: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder whose files move into ``dest`` together when the block succeeds.

    The block writes its files (subfolders too) under a hidden temporary folder inside
    ``dest`` (``.<name>.<random>.tmp``, see :func:`is_temp_name`). When it ends without
    an error every file is moved over its place in ``dest`` with :func:`os.replace`,
    taking the permissions :func:`new_file_mode` gives there, a Ctrl-C held until all
    are moved: the set appears whole. On an error, a Ctrl-C included, the temporary
    folder is removed and ``dest`` is left as it was.

    Parameters
    ----------
    dest : path-like
        The folder (created if missing).

    Yields
    ------
    pathlib.Path
        The temporary folder, standing in for ``dest``.
    """
    root = Path(dest)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=f".{root.name}.", suffix=TEMP_MARK))
    try:
        yield tmp
        files = sorted(q for q in tmp.rglob("*") if q.is_file())
        with ctrl_c_deferred():
            for q in files:
                target = root / q.relative_to(tmp)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.chmod(q, new_file_mode(target))
                os.replace(q, target)
            for d in {root / q.relative_to(tmp).parent for q in files}:
                _fsync_dir(d)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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


def reject_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` of :func:`json.loads` that refuses a key given twice.

    Parameters
    ----------
    pairs : list of (str, object)
        The members of one JSON object, in order.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        Naming the key (the last value would silently win over the first).
    """
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(
                f"duplicate key {key[:80]!r} in a JSON object (each key may appear once)"
            )
        out[key] = value
    return out


def load_json(text: str | bytes) -> Any:
    """:func:`json.loads` that refuses an object with a key twice (:func:`reject_duplicate_keys`).

    Raises
    ------
    ValueError
        On invalid JSON (:class:`json.JSONDecodeError`) or a duplicate key.
    """
    return json.loads(text, object_pairs_hook=reject_duplicate_keys)


# --------------------------------------------------------------------------- provenance


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (``2026-01-01T12:00:00+00:00``)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def dist_version(dist: str) -> str | None:
    """The installed version of a distribution, or None when it is not installed."""
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def package_versions(dists: Iterable[str]) -> dict[str, str | None]:
    """``{"python": ..., dist: version or None, ...}`` for the distributions ``dists``."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for dist in dists:
        out[dist] = dist_version(dist)
    return out


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_info() -> dict[str, Any]:
    """Describe the machine and software a run was made on.

    Returns
    -------
    dict
        JSON-able: ``platform``, ``system``, ``machine`` (architecture), ``cpu`` (model
        name), ``cpu_count``, ``python``, ``python_implementation`` and the versions of
        ``numpy``, ``scipy``, ``numba``, ``gymnasium`` and ``attgym`` (``None`` where a
        package is not installed). Host names and user names are deliberately left out.
    """
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "system": platform.system(),
        "machine": platform.machine(),
        "cpu": _cpu_name(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
    }
    for dist in ("numpy", "scipy", "numba", "gymnasium", "attgym"):
        info[dist] = dist_version(dist)
    return info
