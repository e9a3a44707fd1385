"""Suites as data: the named suites' instances stored once, loaded in milliseconds.

:func:`attgym.scenarios.sample` stays the definition of every instance, but drawing one
costs 10-40 ms (rejection sampling with a grid-connectivity test). The instances of the
named suites are therefore drawn once and shipped with the package as one compressed
``.npz`` per suite (``attgym/data/suites/<suite>-v<version>.npz``), a file of plain
numeric arrays (no pickles), one row per instance:

==========================  ===============  ===========================================
array                       shape            content
==========================  ===============  ===========================================
``header``                  ()               JSON text: format, suite id, seeds, sampler
                                             arguments, scenario schema, size, digest
``hash``                    (n,)             :attr:`Scenario.hash` of each instance
``I_B``                     (n, 3, 3)        hub inertia, kg m^2
``Gs_B``                    (n, 3, W)        spin axes, zero-padded to ``W`` wheels
``M``                       (n,)             number of wheels
``I_ws``, ``I_wt``          (n,)             wheel inertias, kg m^2
``sigma_BN_start`` ...      (n, 3)           start/goal attitudes and rates
``Omega_start``             (n, W)           initial wheel speeds, rad/s, zero-padded
``N``, ``samples``          (n,)             grid density, quadrature samples
``n_ctrl``                  (n,)             control points, -1 for ``None``
``omega_avg``, ``eta``      (n,)             time-law rate (rad/s), regeneration
``fit`` ...                 (n,)             ``fit``, ``time_law``, ``wheel_method``
``c_ptr``                   (n + 1,)         constraints of row ``i``: ``c_ptr[i]:c_ptr[i+1]``
``c_keep_in``               (C,)             keep-in (True) or keep-out cone
``c_direction_N``           (C, 3)           inertial direction
``c_half_angle_deg``        (C,)             half-angle, deg
``b_ptr``, ``b_B``          (C + 1,), (B, 3) boresights of each constraint
==========================  ===============  ===========================================

Every float is the instance's own double, so an instance rebuilt from its row is
bit-identical to the drawn one (same :attr:`~attgym.model.scenario.Scenario.hash`).

Checks
    On load, the header must name the suite's current definition (suite id, seed base,
    sampler arguments, scenario schema and file format) and its digest must match the
    stored hashes; otherwise :class:`StaleSuiteFileError` is raised, naming the field
    and the command that rebuilds the files. :class:`~attgym.scenarios.suites.Suite`
    rebuilds a suite's rows on its first access and compares each hash with the stored
    one. The test suite draws instances afresh
    and compares them with the stored ones, hash for hash.

Custom suites (any :class:`~attgym.scenarios.suites.SuiteSpec` without a stored file)
and indices beyond a stored file's size are drawn by :func:`sample` as before.

Rebuild the files after a change of the generator or of a suite (a new suite version)
with ``python -m attgym.scenarios``; ``--check`` compares every stored instance
with a fresh draw.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.scenario import SCHEMA_VERSION, Scenario
from attgym.model.spacecraft import Spacecraft

__all__ = [
    "DATA_DIR",
    "FORMAT",
    "FORMAT_VERSION",
    "StaleSuiteFileError",
    "StoredSuite",
    "build",
    "check",
    "encode",
    "load",
    "stored_file",
]

#: Name and version of the file format (``header["format"]``, ``header["format_version"]``).
FORMAT = "attgym-suite"
FORMAT_VERSION = 1

#: Folder of the shipped suite files.
DATA_DIR = Path(__file__).resolve().parents[1] / "data" / "suites"


REBUILD = "python -m attgym.scenarios"


class StaleSuiteFileError(ValueError):
    """A stored suite file does not match the suite's definition or its own hashes."""


def _header(spec: Any, size: int, digest: str) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "suite": f"{spec.name}-v{spec.version}",
        "name": spec.name,
        "seed_base": spec.seed_base,
        "sample_kwargs": _canonical_kwargs(spec.sample_kwargs),
        "scenario_schema": SCHEMA_VERSION,
        "size": size,
        "digest": digest,
    }


def _canonical_kwargs(kw: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in sorted(kw.items())}


def _digest(hashes: Sequence[str]) -> str:
    return hashlib.sha256(",".join(hashes).encode()).hexdigest()[:16]


# -- encoding ------------------------------------------------------------------------------
def encode(scenarios: Sequence[Scenario]) -> dict[str, np.ndarray]:
    """The arrays of a suite file for a list of scenarios (module docstring).

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    dict of str to ndarray
        Every array of the file except ``header``.
    """
    n = len(scenarios)
    W = max((sc.spacecraft.M for sc in scenarios), default=3)
    Gs = np.zeros((n, 3, W))
    Om = np.zeros((n, W))
    c_ptr = [0]
    keep_in: list[bool] = []
    direction: list[tuple[float, ...]] = []
    half: list[float] = []
    b_ptr = [0]
    bores: list[tuple[float, ...]] = []
    for i, sc in enumerate(scenarios):
        M = sc.spacecraft.M
        Gs[i, :, :M] = sc.spacecraft.Gs_B
        Om[i, :M] = sc.Omega_start or ()
        for c in sc.constraints:
            keep_in.append(isinstance(c, KeepIn))
            direction.append(c.direction_N)
            half.append(c.half_angle_deg)
            bs = c.boresights_B if isinstance(c, KeepIn) else (c.boresight_B,)
            bores.extend(bs)
            b_ptr.append(len(bores))
        c_ptr.append(len(half))

    def col(name: str, dtype: Any = np.float64) -> np.ndarray:
        return np.array([getattr(sc, name) for sc in scenarios], dtype=dtype)

    return {
        "hash": np.array([sc.hash for sc in scenarios], dtype="U16"),
        "I_B": np.array([sc.spacecraft.I_B for sc in scenarios], dtype=np.float64).reshape(n, 3, 3),
        "Gs_B": Gs,
        "M": np.array([sc.spacecraft.M for sc in scenarios], dtype=np.int64),
        "I_ws": np.array([sc.spacecraft.I_ws for sc in scenarios]),
        "I_wt": np.array([sc.spacecraft.I_wt for sc in scenarios]),
        **{
            nm: col(nm).reshape(n, 3)
            for nm in ("sigma_BN_start", "omega_BN_B_start", "sigma_BN_goal", "omega_BN_B_goal")
        },
        "Omega_start": Om,
        "N": col("N", np.int64),
        "samples": col("samples", np.int64),
        "n_ctrl": np.array([-1 if sc.n_ctrl is None else sc.n_ctrl for sc in scenarios]),
        "omega_avg": col("omega_avg"),
        "eta": col("eta"),
        "fit": col("fit", "U8"),
        "time_law": col("time_law", "U8"),
        "wheel_method": col("wheel_method", "U8"),
        "c_ptr": np.array(c_ptr, dtype=np.int64),
        "c_keep_in": np.array(keep_in, dtype=bool),
        "c_direction_N": np.array(direction, dtype=np.float64).reshape(-1, 3),
        "c_half_angle_deg": np.array(half, dtype=np.float64),
        "b_ptr": np.array(b_ptr, dtype=np.int64),
        "b_B": np.array(bores, dtype=np.float64).reshape(-1, 3),
    }


def _trusted(cls: type, **values: Any) -> Any:
    """An instance of a frozen dataclass from already-validated field values.

    Used for rows whose hash is then checked: it skips the validation that built them
    the first time (scipy's ``construct_fast`` idea). Every field must be given.
    """
    obj: Any = object.__new__(cls)
    for k, v in values.items():
        object.__setattr__(obj, k, v)
    return obj


_SCENARIO_FIELDS = frozenset(f.name for f in fields(Scenario))


class StoredSuite:
    """The rows of one suite file, rebuilt into scenarios on access.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    spec : SuiteSpec
        The suite it must hold (its current definition).

    Raises
    ------
    StaleSuiteFileError
        If the file is not a suite file of this format, names another definition of the
        suite, or its digest does not match its hashes.
    """

    def __init__(self, path: str | os.PathLike[str], spec: Any) -> None:
        self.path = Path(path)
        with np.load(self.path, allow_pickle=False) as z:
            try:
                header = json.loads(str(z["header"]))
            except (KeyError, ValueError) as exc:
                raise StaleSuiteFileError(
                    f"{self.path} is not an attgym suite file (no readable header); "
                    f"rebuild the suite files with `{REBUILD}`"
                ) from exc
            a = {k: z[k] for k in z.files if k != "header"}
        self.header = header
        self.hashes: tuple[str, ...] = tuple(a["hash"].tolist())
        want = _header(spec, len(self.hashes), _digest(self.hashes))
        want["suite"] = header.get("suite")  # a prefix file may come from another version
        for key, value in want.items():
            if header.get(key) != value:
                raise StaleSuiteFileError(
                    f"suite file {self.path} is stale: its {key} is {header.get(key)!r}, "
                    f"the suite {spec.name}-v{spec.version} needs {value!r}; rebuild the suite "
                    f"files with `{REBUILD}`"
                )
        # Python lists of Python floats: rows rebuild without numpy scalars.
        self._cols = {k: v.tolist() for k, v in a.items()}

    def __len__(self) -> int:
        return len(self.hashes)

    def scenario(self, i: int, name: str) -> Scenario:
        """Instance ``i`` rebuilt from its row, its hash checked against the stored one.

        Parameters
        ----------
        i : int
            Row, ``0 <= i < len(self)``.
        name : str
            Its :attr:`Scenario.name`.

        Raises
        ------
        StaleSuiteFileError
            If the rebuilt instance's hash is not the stored one.
        """
        c = self._cols
        M = c["M"][i]
        sc = _trusted(
            Spacecraft,
            I_B=tuple(tuple(r) for r in c["I_B"][i]),
            Gs_B=tuple(tuple(r[:M]) for r in c["Gs_B"][i]),
            I_ws=c["I_ws"][i],
            I_wt=c["I_wt"][i],
        )
        cons: list[KeepOut | KeepIn] = []
        for j in range(c["c_ptr"][i], c["c_ptr"][i + 1]):
            bs = tuple(tuple(b) for b in c["b_B"][c["b_ptr"][j] : c["b_ptr"][j + 1]])
            d, beta = tuple(c["c_direction_N"][j]), c["c_half_angle_deg"][j]
            if c["c_keep_in"][j]:
                cons.append(_trusted(KeepIn, boresights_B=bs, direction_N=d, half_angle_deg=beta))
            else:
                cons.append(
                    _trusted(KeepOut, boresight_B=bs[0], direction_N=d, half_angle_deg=beta)
                )
        n_ctrl = c["n_ctrl"][i]
        values: dict[str, Any] = {
            "spacecraft": sc,
            "constraints": tuple(cons),
            "sigma_BN_start": tuple(c["sigma_BN_start"][i]),
            "omega_BN_B_start": tuple(c["omega_BN_B_start"][i]),
            "sigma_BN_goal": tuple(c["sigma_BN_goal"][i]),
            "omega_BN_B_goal": tuple(c["omega_BN_B_goal"][i]),
            "Omega_start": tuple(c["Omega_start"][i][:M]),
            "N": c["N"][i],
            "omega_avg": c["omega_avg"][i],
            "fit": c["fit"][i],
            "n_ctrl": None if n_ctrl < 0 else n_ctrl,
            "time_law": c["time_law"][i],
            "samples": c["samples"][i],
            "wheel_method": c["wheel_method"][i],
            "eta": c["eta"][i],
            "name": name,
        }
        assert values.keys() == _SCENARIO_FIELDS  # a new Scenario field needs a column
        out: Scenario = _trusted(Scenario, **values)
        if out.hash != self.hashes[i]:
            raise StaleSuiteFileError(
                f"instance {i} of {self.path} rebuilds with hash {out.hash}, the file says "
                f"{self.hashes[i]}: the file is damaged; rebuild the suite files with `{REBUILD}`"
            )
        return out


# -- locating and loading ------------------------------------------------------------------
def stored_file(spec: Any) -> tuple[Path, int] | None:
    """The shipped file that holds a suite's instances, and how many of its rows it uses.

    Parameters
    ----------
    spec : SuiteSpec
        ``spec.stored`` rows of ``DATA_DIR / (spec.data_id or spec.id) + ".npz"``
        (``test-v1`` reads the first 100 rows of ``test-v2``'s file).

    Returns
    -------
    (Path, int) or None
        ``None`` for a suite without a stored file (``paper``, custom suites).
    """
    if not spec.stored or spec.seed_base is None:
        return None
    return DATA_DIR / f"{spec.data_id or spec.id}.npz", int(spec.stored)


_LOADED: dict[tuple[str, str], StoredSuite] = {}


def load(spec: Any) -> StoredSuite | None:
    """The stored rows of a suite (read once per process), or ``None`` if it has none.

    Parameters
    ----------
    spec : SuiteSpec

    Raises
    ------
    StaleSuiteFileError
        If the suite should have a file and it is missing, stale, or shorter than
        ``spec.stored``.
    """
    where = stored_file(spec)
    if where is None:
        return None
    path, n = where
    key = (str(path), spec.id)
    hit = _LOADED.get(key)
    if hit is None:
        if not path.is_file():
            raise StaleSuiteFileError(
                f"the suite file {path} of {spec.id} is missing; rebuild the suite files "
                f"with `{REBUILD}`"
            )
        hit = StoredSuite(path, spec)
        if len(hit) < n:
            raise StaleSuiteFileError(
                f"suite file {path} holds {len(hit)} instances, {spec.id} stores {n}; "
                f"rebuild the suite files with `{REBUILD}`"
            )
        _LOADED[key] = hit
    return hit


# -- building ------------------------------------------------------------------------------
def _draw(args: tuple[int, Mapping[str, Any]]) -> Scenario:
    from attgym.scenarios.sampling import sample

    seed, kwargs = args
    return sample(seed, **kwargs)


def _draw_all(spec: Any, indices: Sequence[int], workers: int) -> list[Scenario]:
    """Instances ``indices`` of a suite drawn afresh (in ``workers`` processes)."""
    jobs = [(spec.seed_base + i, dict(spec.sample_kwargs)) for i in indices]
    if workers <= 1:
        return [_draw(j) for j in jobs]
    with ProcessPoolExecutor(workers) as ex:
        return list(ex.map(_draw, jobs, chunksize=16))


def build(
    specs: Sequence[Any],
    *,
    out_dir: str | os.PathLike[str] = DATA_DIR,
    workers: int = 1,
    progress: bool = True,
) -> list[Path]:
    """Draw suites with :func:`sample` and write their files atomically.

    Parameters
    ----------
    specs : sequence of SuiteSpec
        Suites that own a file (``spec.stored > 0`` and no other ``data_id``); each file
        gets ``spec.stored`` instances.
    out_dir : path-like
        Destination folder (default the package's :data:`DATA_DIR`).
    workers : int
        Processes drawing in parallel (the instances do not depend on it).
    progress : bool
        Print a line per suite.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ValueError
        For a suite that does not own a stored file.
    """
    for spec in specs:
        if not spec.stored or spec.seed_base is None or spec.data_id not in ("", spec.id):
            raise ValueError(
                f"suite {spec.id!r} owns no stored file (stored={spec.stored}, "
                f"data_id={spec.data_id!r})"
            )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for spec in specs:
        n = int(spec.stored)
        t0 = time.perf_counter()
        arrays = encode(_draw_all(spec, range(n), workers))
        header = _header(spec, n, _digest(arrays["hash"].tolist()))
        path = out / f"{spec.id}.npz"
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{spec.id}.", suffix=".npz.tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                arrays["header"] = np.array(json.dumps(header, sort_keys=True))
                np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(path)
        if progress:
            print(
                f"{spec.id}: {n} instances drawn in {time.perf_counter() - t0:.1f} s -> {path} "
                f"({path.stat().st_size / 2**20:.2f} MiB)",
                flush=True,
            )
    return written


def check(specs: Sequence[Any], *, workers: int = 1, stride: int = 1) -> int:
    """Compare stored instances with fresh draws, hash for hash; return the mismatches.

    Parameters
    ----------
    specs : sequence of SuiteSpec
        Suites with a stored file.
    workers : int
        Processes drawing in parallel.
    stride : int
        Check every ``stride``-th instance.
    """
    bad = 0
    for spec in specs:
        stored = load(spec)
        if stored is None:
            raise ValueError(f"suite {spec.id!r} has no stored file")
        idx = list(range(0, int(spec.stored), stride))
        for i, sc in zip(idx, _draw_all(spec, idx, workers), strict=True):
            if sc.hash != stored.hashes[i]:
                bad += 1
                print(f"{spec.id}[{i}]: stored {stored.hashes[i]}, fresh draw {sc.hash}")
        print(f"{spec.id}: {len(idx)} instances checked, {bad} mismatches so far", flush=True)
    return bad
