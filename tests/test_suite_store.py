"""The stored suite files: equal to fresh draws, refused when stale or damaged."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from attgym.scenarios import sample, store
from attgym.scenarios.__main__ import owners
from attgym.scenarios.suites import SUITE_VERSIONS, TRAIN_KWARGS, Suite, SuiteSpec, get_suite

STORED = {sid: sp.stored for sid, sp in owners().items()}


def _fresh(sid: str, i: int):
    spec = SUITE_VERSIONS[sid]
    return sample(spec.seed_base + i, name=f"{sid}/{i}", **spec.sample_kwargs)


def test_the_stored_suites() -> None:
    assert STORED == {"train-v1": 3000, "val-v1": 300, "test-v2": 2000, "hard-v2": 300}
    assert SUITE_VERSIONS["test-v1"].stored == SUITE_VERSIONS["hard-v1"].stored == 100


@pytest.mark.parametrize("sid", sorted(STORED))
def test_stored_instances_equal_fresh_draws(sid: str) -> None:
    """Every 20th stored instance (and the last) equals a fresh draw, hash for hash."""
    suite = get_suite(sid, STORED[sid])
    n = len(suite)
    for i in [*range(0, n, 20), n - 1]:
        fresh = _fresh(sid, i)
        assert suite[i] == fresh
        assert suite.hash_of(i) == fresh.hash == suite[i].hash
        assert suite[i].name == fresh.name


@pytest.mark.slow
@pytest.mark.parametrize("sid", sorted(STORED))
def test_every_stored_instance_equals_a_fresh_draw(sid: str) -> None:
    assert store.check([SUITE_VERSIONS[sid]], workers=2) == 0


def test_older_versions_read_the_prefix_of_the_newer_file() -> None:
    """test-v1 is the first 100 rows of test-v2's file, under its own name."""
    where = store.stored_file(SUITE_VERSIONS["test-v1"])
    assert where is not None and where[0].name == "test-v2.npz"
    v1 = get_suite("test-v1")
    assert v1[99] == _fresh("test-v1", 99)
    assert v1[99].name == "test-v1/99"
    assert v1.hashes() == get_suite("test", 100).hashes()


def test_indices_beyond_the_file_and_custom_suites_are_drawn() -> None:
    n = STORED["val-v1"]
    big = get_suite("val", n + 2)
    assert big[n + 1] == _fresh("val-v1", n + 1)
    custom = Suite(SuiteSpec("mine", 1, 77_000_000, 3, 10, TRAIN_KWARGS), 3)
    assert store.stored_file(custom.spec) is None
    assert custom[2] == sample(77_000_002, name="mine-v1/2", **TRAIN_KWARGS)
    assert store.stored_file(SUITE_VERSIONS["paper-v1"]) is None


def test_loading_is_fast_and_lazy() -> None:
    """Opening a file rebuilds nothing; a row is rebuilt, and checked, on first access."""
    rows = store.StoredSuite(store.DATA_DIR / "train-v1.npz", SUITE_VERSIONS["train-v1"])
    assert len(rows) == STORED["train-v1"]
    sc = rows.scenario(5, "x")
    assert sc.hash == rows.hashes[5] and sc.name == "x"
    assert sc.spacecraft.I_RW.shape == (3, 3)  # derived arrays of a rebuilt row work


def _rewrite(src: Path, dst: Path, header: dict | None = None, **changes: np.ndarray) -> Path:
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    if header is not None:
        arrays["header"] = np.array(json.dumps(header))
    arrays.update(changes)
    np.savez_compressed(dst, **arrays)
    return dst


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("format_version", 0),
        ("seed_base", 1),
        ("scenario_schema", 99),
        ("sample_kwargs", {"N": [5, 5]}),
        ("digest", "0" * 16),
        ("size", 7),
    ],
)
def test_stale_header_is_refused(tmp_path: Path, field: str, value: object) -> None:
    src = store.DATA_DIR / "val-v1.npz"
    with np.load(src) as z:
        header = json.loads(str(z["header"]))
    header[field] = value
    f = _rewrite(src, tmp_path / "val-v1.npz", header)
    with pytest.raises(
        store.StaleSuiteFileError, match=rf"stale: its {field} is .*python -m attgym"
    ):
        store.StoredSuite(f, SUITE_VERSIONS["val-v1"])


def test_damaged_row_is_refused(tmp_path: Path) -> None:
    src = store.DATA_DIR / "val-v1.npz"
    with np.load(src) as z:
        eta = z["omega_avg"].copy()
    eta[3] = 0.031
    rows = store.StoredSuite(
        _rewrite(src, tmp_path / "v.npz", omega_avg=eta), SUITE_VERSIONS["val-v1"]
    )
    rows.scenario(2, "ok")
    with pytest.raises(store.StaleSuiteFileError, match=r"instance 3 .* damaged"):
        rows.scenario(3, "bad")


def test_not_a_suite_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "x.npz"
    np.savez(f, a=np.zeros(3))
    with pytest.raises(store.StaleSuiteFileError, match="not an attgym suite file"):
        store.StoredSuite(f, SUITE_VERSIONS["val-v1"])


def test_build_writes_the_same_instances(tmp_path: Path) -> None:
    """A rebuilt file (atomic: no temporary left behind) holds the shipped rows."""
    store.build([SUITE_VERSIONS["hard-v2"]], out_dir=tmp_path, progress=False, workers=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard-v2.npz"]
    with np.load(tmp_path / "hard-v2.npz") as new, np.load(store.DATA_DIR / "hard-v2.npz") as old:
        assert sorted(new.files) == sorted(old.files)
        for k in new.files:
            np.testing.assert_array_equal(new[k], old[k])
    with pytest.raises(ValueError, match="owns no stored file"):
        store.build([SUITE_VERSIONS["test-v1"]], out_dir=tmp_path)
