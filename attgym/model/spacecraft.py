"""The spacecraft: hub inertia and a set of reaction wheels (paper section 3, eq. 17)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.core.dynamics import min_norm_map, rw_inertia
from attgym.model.limits import I_B_EIG_MAX, I_B_EIG_MIN, I_W_MAX, I_W_MIN, real_array, real_in
from attgym.records import field_names, from_fields, key_problems, record_dict

FloatArray = NDArray[np.float64]

#: Paper values (eqs. 31-32).
PAPER_I_B = ((1700.0, 0.0, 0.0), (0.0, 1700.0, 0.0), (0.0, 0.0, 1800.0))
PAPER_I_WS = 0.16
PAPER_I_WT = 0.16


@dataclass(frozen=True)
class Spacecraft:
    """Rigid hub with M >= 3 reaction wheels (docs/design.md §5).

    Parameters
    ----------
    I_B : array_like, shape (3, 3)
        Hub inertia about the centre of mass in B, kg m^2; symmetric positive definite,
        principal moments in [1e-5, 1e9] kg m^2.
    Gs_B : array_like, shape (3, M)
        Unit spin axes of the wheels in B, as columns; rank 3.
    I_ws : float
        Wheel inertia about its spin axis, kg m^2 (the same for all wheels), in
        [1e-9, 1e3].
    I_wt : float
        Wheel inertia about a transverse axis, kg m^2, in [1e-9, 1e3].

    Raises
    ------
    ValueError
        On entries that are not real numbers, a wrong shape, a non-finite entry or a value
        outside its range (:mod:`attgym.model.limits`, docs/limits.md).

    Notes
    -----
    Stored as nested tuples so that instances are hashable and serialise to JSON. The
    presets :meth:`three_wheel` and :meth:`four_wheel` are the paper's two wheel sets.
    """

    I_B: tuple[tuple[float, float, float], ...] = PAPER_I_B
    Gs_B: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    I_ws: float = PAPER_I_WS
    I_wt: float = PAPER_I_WT

    def __post_init__(self) -> None:
        I_B = real_array("I_B", self.I_B, (3, 3))
        if np.abs(I_B).max() > 3.0 * I_B_EIG_MAX:  # larger entries: an eigenvalue is too
            raise ValueError(
                f"I_B entries must be at most {I_B_EIG_MAX:g} kg m^2 in size (principal "
                f"moments in [{I_B_EIG_MIN:g}, {I_B_EIG_MAX:g}] kg m^2), got {I_B.tolist()}"
            )
        if not np.allclose(I_B, I_B.T, rtol=1e-12, atol=1e-12 * np.abs(I_B).max()):
            raise ValueError(f"I_B must be symmetric, got {I_B.tolist()}")
        eig = np.linalg.eigvalsh(I_B)
        if eig.min() <= 0.0:
            raise ValueError(f"I_B must be positive definite, got eigenvalues {eig.tolist()}")
        if eig.min() < I_B_EIG_MIN or eig.max() > I_B_EIG_MAX:
            raise ValueError(
                f"I_B's principal moments must lie in [{I_B_EIG_MIN:g}, {I_B_EIG_MAX:g}] "
                f"kg m^2, got eigenvalues {eig.tolist()}"
            )
        Gs = real_array("Gs_B", self.Gs_B)
        if Gs.ndim != 2 or Gs.shape[0] != 3 or Gs.shape[1] < 3:
            raise ValueError(f"Gs_B must have shape (3, M) with M >= 3, got {Gs.shape}")
        norms = np.linalg.norm(Gs, axis=0)
        if np.any(np.abs(norms - 1.0) > 1e-9):
            raise ValueError(
                "wheel spin axes (columns of Gs_B) must be unit vectors, "
                f"got norms {norms.tolist()}"
            )
        rank = int(np.linalg.matrix_rank(Gs, tol=1e-9))
        if rank < 3:
            raise ValueError(
                f"wheel spin axes Gs_B must span 3-D space (rank 3) to control all axes; "
                f"the axes {Gs.T.tolist()} have rank {rank}"
            )
        for name in ("I_ws", "I_wt"):
            real_in(
                name,
                getattr(self, name),
                I_W_MIN,
                I_W_MAX,
                "kg m^2",
                kind="a positive finite wheel inertia",
            )
        object.__setattr__(self, "I_B", tuple(tuple(float(x) for x in r) for r in I_B))
        object.__setattr__(self, "Gs_B", tuple(tuple(float(x) for x in r) for r in Gs))
        object.__setattr__(self, "I_ws", float(self.I_ws))
        object.__setattr__(self, "I_wt", float(self.I_wt))

    # -- presets ---------------------------------------------------------------
    @classmethod
    def three_wheel(
        cls, I_B: ArrayLike = PAPER_I_B, I_ws: float = PAPER_I_WS, I_wt: float = PAPER_I_WT
    ) -> Spacecraft:
        """Three wheels on the principal body axes b_x, b_y, b_z (paper cases a, b)."""
        return cls(
            I_B=_tup33(I_B),
            Gs_B=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            I_ws=I_ws,
            I_wt=I_wt,
        )

    @classmethod
    def four_wheel(
        cls,
        I_B: ArrayLike = PAPER_I_B,
        I_ws: float = PAPER_I_WS,
        I_wt: float = PAPER_I_WT,
        tilt_deg: float = 30.0,
    ) -> Spacecraft:
        """Four wheels along +b_x, -b_x, +b_y, -b_y tilted ``tilt_deg`` towards +b_z.

        The paper's redundant set (Fig. 4b, cases c, d); wheel order +x, -x, +y, -y.
        """
        if tilt_deg == 30.0:  # exact constants: the preset's bits (and hashes) are portable
            c, s = math.sqrt(3.0) / 2.0, 0.5
        else:
            c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
        cols = np.array([[c, 0.0, s], [-c, 0.0, s], [0.0, c, s], [0.0, -c, s]]).T
        return cls(
            I_B=_tup33(I_B), Gs_B=tuple(tuple(r) for r in cols.tolist()), I_ws=I_ws, I_wt=I_wt
        )

    # -- derived arrays -----------------------------------------------------------
    @property
    def M(self) -> int:
        """Number of wheels."""
        return len(self.Gs_B[0])

    @cached_property
    def I_B_array(self) -> FloatArray:
        """Hub inertia, (3, 3) kg m^2."""
        return _ro(np.array(self.I_B))

    @cached_property
    def Gs_B_array(self) -> FloatArray:
        """Spin axes, (3, M)."""
        return _ro(np.array(self.Gs_B))

    @cached_property
    def I_RW(self) -> FloatArray:
        """Hub plus transverse wheel inertia (eq. 17), (3, 3) kg m^2."""
        return _ro(rw_inertia(self.I_B_array, self.Gs_B_array, self.I_wt))

    @cached_property
    def Gs_pinv(self) -> FloatArray:
        """Minimum-norm map ``Gs^T (Gs Gs^T)^-1`` (eq. 19), (M, 3)."""
        return _ro(min_norm_map(self.Gs_B_array))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Spacecraft:
        """Inverse of :meth:`to_dict`; unknown or missing fields are an error naming them."""
        names = sorted(field_names(cls))
        unknown, missing = key_problems(d, names, names)
        if unknown or missing:
            raise ValueError(
                f"spacecraft dict: unknown field(s) {unknown}, missing field(s) {missing}; "
                f"the fields are {names}"
            )
        return from_fields(
            cls,
            d,
            {
                "I_B": _tup33,
                "Gs_B": lambda v: tuple(tuple(float(x) for x in r) for r in real_array("Gs_B", v)),
            },
        )

    def __getstate__(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("I_B", "Gs_B", "I_ws", "I_wt")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)


def _tup33(a: ArrayLike) -> tuple[tuple[float, float, float], ...]:
    arr = real_array("I_B", a, (3, 3))
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in arr)


def _ro(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a
