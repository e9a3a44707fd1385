"""Named, versioned benchmark suites of maneuver instances (docs/design.md §8).

A suite is a fixed list of instances drawn by :func:`attgym.scenarios.sample` from a
range of seeds with fixed sampler arguments, or, for ``paper``, the paper's four cases.
Seed ranges are disjoint between suites, so no instance of ``test`` or ``hard`` is
ever a training instance:

========  =======  ==============================  ============  ==========================
Suite     Version  Seeds                           Default size  Distribution
========  =======  ==============================  ============  ==========================
train     1        10_000_000 + i, i < 1_000_000   200           :data:`TRAIN_KWARGS`
val       1        40_000_000 + i, i < 1_000_000   300           as ``train`` (model selection)
test      2        20_000_000 + i, i < 1_000_000   2000          as ``train``
hard      2        30_000_000 + i, i < 1_000_000   300           :data:`HARD_KWARGS` (OOD)
paper     1        none (cases "a".."d")           4             :func:`paper_case`
========  =======  ==============================  ============  ==========================

Earlier versions stay loadable by id (``get_suite("test-v1")`` or ``version=1``):
``test`` v1 and ``hard`` v1 are the first 100 instances of the same seeds (v2 grew
them so that the suites separate solvers: a 95% interval of a median cost ratio over
100 instances is several percent wide). ``val`` is for model selection and ``test``
only for the final score: never select a model on ``test``.

``train`` and ``test`` are the same distribution on disjoint seeds (generalisation to
new instances); ``hard`` is out of distribution: more and wider cones, a denser grid,
a lighter hub with products of inertia, always-active constraints and larger slews. The
default train size of 200 instances follows Procgen's convention; every instance of a
suite of that size stays in the environment's per-process instance cache.

Suites are data: the instances of ``train`` (3000), ``val`` (300), ``test`` (2000) and
``hard`` (300) are drawn once and shipped as compressed arrays
(:mod:`attgym.scenarios.store`), so a process reads them in milliseconds instead of
drawing each (10-40 ms); the stored rows are checked against the suite's definition
and their hashes, and the tests compare them with fresh draws. Larger sizes draw the
instances beyond the stored ones, and custom suites draw all of theirs.

Each instance's :attr:`~attgym.model.scenario.Scenario.name` is ``"<suite>-v<version>/<i>"``
(not part of its hash). The version of a suite changes whenever its instances would
change (generator, arguments or seeds); :meth:`Suite.manifest` records name, version,
seeds and hashes next to stored results.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from attgym.model.limits import is_bool, is_integer
from attgym.model.scenario import Scenario
from attgym.scenarios.sampling import sample
from attgym.scenarios.store import StoredSuite, load

__all__ = [
    "HARD_KWARGS",
    "SUITES",
    "SUITE_VERSIONS",
    "TRAIN_KWARGS",
    "Suite",
    "SuiteSpec",
    "get_suite",
    "suite_spec",
]

#: Sampler arguments of ``train`` and ``test`` (the training distribution).
TRAIN_KWARGS: Mapping[str, Any] = MappingProxyType(
    {
        "n_cones": (1, 4),
        "keep_in_prob": 0.25,
        "N": (5, 7),
        "wheels": (3, 4),
        "rest_to_rest_prob": 0.5,
        "inertia": (1500.0, 2000.0),
        "inertia_tilt": False,
        "keep_out_deg": (10.0, 35.0),
        "keep_in_deg": (70.0, 110.0),
        "rate_max": 0.03,
        "wheel_speed_max": 500.0,
        "omega_avg": 0.03,
        "min_slew_deg": 45.0,
        "min_hops": 3,
        "active_prob": 0.75,
    }
)

#: Sampler arguments of ``hard`` (out of distribution).
HARD_KWARGS: Mapping[str, Any] = MappingProxyType(
    {
        **TRAIN_KWARGS,
        "n_cones": (3, 6),
        "keep_in_prob": 0.4,
        "N": (8, 9),
        "inertia": (300.0, 550.0),
        "inertia_tilt": True,
        "keep_out_deg": (15.0, 40.0),
        "rest_to_rest_prob": 0.25,
        "min_slew_deg": 60.0,
        "min_hops": 4,
        "active_prob": 1.0,
    }
)

#: Seeds per sampled suite (seed ranges are ``base + [0, SEED_RANGE)``).
SEED_RANGE = 1_000_000

PAPER_CASES = ("a", "b", "c", "d")


@dataclass(frozen=True)
class SuiteSpec:
    """Definition of one named suite.

    Attributes
    ----------
    name : str
    version : int
    seed_base : int or None
        First seed; ``None`` for ``paper`` (fixed cases, no seeds).
    default_size : int
    max_size : int
    sample_kwargs : mapping
        Arguments of :func:`attgym.scenarios.sample` (empty for ``paper``).
    description : str
    stored : int
        Instances shipped as data (:mod:`attgym.scenarios.store`); 0: drawn when used.
    data_id : str
        Stem of the suite file (default the suite's own id; an earlier version reads the
        first ``stored`` rows of its successor's file).
    """

    name: str
    version: int
    seed_base: int | None
    default_size: int
    max_size: int
    sample_kwargs: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    stored: int = 0
    data_id: str = ""

    @property
    def id(self) -> str:
        """``"<name>-v<version>"``."""
        return f"{self.name}-v{self.version}"


def _specs() -> tuple[SuiteSpec, ...]:
    return (
        SuiteSpec(
            "train", 1, 10_000_000, 200, SEED_RANGE, TRAIN_KWARGS,
            "training instances: 1-4 cones, N 5-7, 3 or 4 wheels", stored=3000,
        ),
        SuiteSpec(
            "val", 1, 40_000_000, 300, SEED_RANGE, TRAIN_KWARGS,
            "validation instances of the training distribution, for model selection",
            stored=300,
        ),
        SuiteSpec(
            "test", 1, 20_000_000, 100, SEED_RANGE, TRAIN_KWARGS,
            "held-out instances of the training distribution (the first 100 of test v2)",
            stored=100, data_id="test-v2",
        ),
        SuiteSpec(
            "test", 2, 20_000_000, 2000, SEED_RANGE, TRAIN_KWARGS,
            "held-out instances of the training distribution", stored=2000,
        ),
        SuiteSpec(
            "hard", 1, 30_000_000, 100, SEED_RANGE, HARD_KWARGS,
            "out of distribution (the first 100 of hard v2)", stored=100, data_id="hard-v2",
        ),
        SuiteSpec(
            "hard", 2, 30_000_000, 300, SEED_RANGE, HARD_KWARGS,
            "out of distribution: 3-6 cones, N 8-9, light tilted hub, always active",
            stored=300,
        ),
        SuiteSpec(
            "paper", 1, None, len(PAPER_CASES), len(PAPER_CASES), {},
            "the paper's cases (a)-(d) (Calaon & Schaub, IAC-22, Table 1)",
        ),
    )  # fmt: skip


#: Every suite version by id, ``"<name>-v<version>"``.
SUITE_VERSIONS: Mapping[str, SuiteSpec] = MappingProxyType(
    {f"{sp.name}-v{sp.version}": sp for sp in _specs()}
)

#: The current (latest) version of each suite, by name.
SUITES: Mapping[str, SuiteSpec] = MappingProxyType(
    {sp.name: sp for sp in sorted(SUITE_VERSIONS.values(), key=lambda sp: sp.version)}
)


class Suite:
    """A fixed, versioned list of instances, built on first access and kept.

    Instances of the named suites are read from the package's suite files
    (:mod:`attgym.scenarios.store`), all stored rows of the suite on the first access
    (about 0.1 ms each, each checked against its stored hash: 0.25 s for the 3000
    training instances); others, and indices beyond a file's size, are drawn by
    :func:`~attgym.scenarios.sample` when first accessed.

    Build it with :func:`get_suite`.

    Parameters
    ----------
    spec : SuiteSpec
    size : int
        Number of instances, ``1..spec.max_size``.

    Attributes
    ----------
    name : str
    version : int
    seeds : tuple of int
        The seeds of the instances, in order (empty for ``paper``).
    labels : tuple of str
        Seeds as strings, or the paper's case letters.
    """

    def __init__(self, spec: SuiteSpec, size: int) -> None:
        self.spec = spec
        self.name = spec.name
        self.version = spec.version
        if spec.seed_base is None:
            self.seeds: tuple[int, ...] = ()
            self.labels: tuple[str, ...] = PAPER_CASES[:size]
        else:
            self.seeds = tuple(range(spec.seed_base, spec.seed_base + size))
            self.labels = tuple(str(s) for s in self.seeds)
        self._scenarios: dict[int, Scenario] = {}
        self._hashes: dict[int, str] = {}
        self._stored: StoredSuite | bool | None = False  # False: not looked up yet

    def _rows(self) -> StoredSuite | None:
        """The suite's stored rows (:mod:`attgym.scenarios.store`), looked up once."""
        if self._stored is False:
            self._stored = load(self.spec)
        assert self._stored is not True
        return self._stored

    @property
    def id(self) -> str:
        """``"<name>-v<version>"``."""
        return f"{self.name}-v{self.version}"

    def __len__(self) -> int:
        return len(self.labels)

    def __repr__(self) -> str:
        return f"Suite({self.id!r}, size={len(self)})"

    def check_index(self, i: int) -> int:
        """Validate an instance index (negative counts from the end); return it in ``0..len-1``."""
        if not is_integer(i):
            raise TypeError(f"suite index {i!r} must be an int")
        n = len(self)
        if not -n <= int(i) < n:
            raise IndexError(f"index {i} is out of range for suite {self.id} of {n} instances")
        return int(i) % n

    def __getitem__(self, i: int) -> Scenario:
        """Instance ``i`` (built on first access, then kept)."""
        i = self.check_index(i)
        sc = self._scenarios.get(i)
        if sc is None:
            label = f"{self.id}/{i}"
            rows = self._rows()
            if self.spec.seed_base is None:
                from attgym.scenarios.paper import paper_case

                sc = paper_case(self.labels[i]).replace(name=label)
            elif rows is not None and i < len(rows):
                # every stored row of the suite at once (about 0.1 ms each, hash checked),
                # so that no later access, an environment's reset, pays for one
                for j in range(min(len(self), len(rows))):
                    self._scenarios[j] = rows.scenario(j, f"{self.id}/{j}")
                    self._hashes[j] = rows.hashes[j]
                return self._scenarios[i]
            else:
                sc = sample(self.seeds[i], name=label, **self.spec.sample_kwargs)
            self._scenarios[i] = sc
        return sc

    def __iter__(self) -> Iterator[Scenario]:
        for i in range(len(self)):
            yield self[i]

    def hash_of(self, i: int) -> str:
        """:attr:`Scenario.hash` of instance ``i`` (kept after the first call)."""
        i = self.check_index(i)
        h = self._hashes.get(i)
        if h is None:
            sc = self[i]  # a stored instance records its (checked) hash here
            h = self._hashes.get(i) or self._hashes.setdefault(i, sc.hash)
        return h

    def hashes(self) -> tuple[str, ...]:
        """Hashes of all instances, in order (draws them all)."""
        return tuple(self.hash_of(i) for i in range(len(self)))

    def digest(self) -> str:
        """16-hex-digit identity of the whole suite (id and instance hashes)."""
        text = self.id + ":" + ",".join(self.hashes())
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def manifest(self) -> dict[str, Any]:
        """JSON-able record of the suite: name, version, size, seeds, labels, hashes, digest."""
        return {
            "name": self.name,
            "version": self.version,
            "size": len(self),
            "seeds": list(self.seeds),
            "labels": list(self.labels),
            "sample_kwargs": {
                k: list(v) if isinstance(v, tuple) else v
                for k, v in self.spec.sample_kwargs.items()
            },
            "hashes": list(self.hashes()),
            "digest": self.digest(),
        }

    def __reduce__(self) -> tuple[Any, ...]:
        # A named suite pickles by id and size (unpickling returns the process's shared
        # suite, instances drawn again on access); a custom one by its spec.
        if SUITE_VERSIONS.get(self.id) is self.spec:
            return (get_suite, (self.id, len(self)))
        return (Suite, (self.spec, len(self)))


@functools.cache
def _suite(suite_id: str, size: int) -> Suite:
    return Suite(SUITE_VERSIONS[suite_id], size)


def suite_spec(name: str, version: int | None = None) -> SuiteSpec:
    """The definition of a suite by name (latest version) or id ``"<name>-v<version>"``.

    Parameters
    ----------
    name : str
        ``"train"``, ``"val"``, ``"test"``, ``"hard"``, ``"paper"``, or an id such as
        ``"test-v1"``.
    version : int, optional
        The version; default the one in ``name``'s id, else the latest.

    Returns
    -------
    SuiteSpec

    Raises
    ------
    ValueError
        On an unknown name or version, listing the known ones.
    """
    if not isinstance(name, str):
        raise ValueError(f"suite name {name!r} must be a string")
    if name in SUITE_VERSIONS and version is None:
        return SUITE_VERSIONS[name]
    base = name
    if name not in SUITES and "-v" in name:
        head, _, v = name.rpartition("-v")
        if head in SUITES and v.isdigit() and version is None:
            base, version = head, int(v)
    if base not in SUITES:
        raise ValueError(
            f"unknown suite {name!r}; the suites are {sorted(SUITES)} "
            f"(versions: {sorted(SUITE_VERSIONS)})"
        )
    if version is None:
        return SUITES[base]
    spec = SUITE_VERSIONS.get(f"{base}-v{version}")
    if spec is None or is_bool(version):
        raise ValueError(
            f"suite {base!r} has no version {version!r}; the versions are "
            f"{sorted(k for k in SUITE_VERSIONS if SUITE_VERSIONS[k].name == base)}"
        )
    return spec


def get_suite(name: str, size: int | None = None, version: int | None = None) -> Suite:
    """The suite ``name`` with ``size`` instances (shared within the process).

    Parameters
    ----------
    name : str
        ``"train"``, ``"val"``, ``"test"``, ``"hard"`` or ``"paper"`` (the latest
        version), or a suite id such as ``"test-v1"``.
    size : int, optional
        Number of instances; default the suite's default size (train 200, val 300, test
        2000, hard 300, paper 4; test v1 and hard v1: 100). A suite of size ``n`` is the
        first ``n`` instances of every larger one.
    version : int, optional
        The suite version (default: the one in the id, else the latest).

    Returns
    -------
    Suite

    Raises
    ------
    ValueError
        On an unknown name or version, or a size outside ``1..max_size``.
    """
    spec = suite_spec(name, version)
    if size is None:
        size = spec.default_size
    if not is_integer(size) or not 1 <= size <= spec.max_size:
        raise ValueError(
            f"size={size!r} of suite {spec.name!r} must be an integer in [1, {spec.max_size}]"
        )
    return _suite(f"{spec.name}-v{spec.version}", int(size))
