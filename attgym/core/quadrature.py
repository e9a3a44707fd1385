"""Composite Gauss-Legendre quadrature of the cost integrals (paper eqs. 15-29).

The rule of wheel method "exact" (docs/design.md §5): the trajectory's non-empty knot
spans are cut into panels (:func:`quadrature_panels`), each integrated by a
Gauss-Legendre rule of at most :data:`GL_MAX` nodes (:func:`quadrature_nodes`). On a
panel the torques and motor powers are replaced by their interpolating polynomials
through the nodes: the torque norms (C0, C1) are integrated from the interpolants by a
finer rule (:func:`fine_points`), the positive motor work ``E_plus`` exactly between the
roots of the interpolated powers (:func:`bracket_points`), and ``W_net`` by the
Gauss-Legendre sum (:func:`panel_integrals`).

The module holds the tables of the rules (:data:`GL_X`, :data:`GL_W` and the
interpolation tables of :func:`interpolation_tables`), the NumPy reference of a panel's
integrals, :func:`panel_integrals`, and its compiled twin :func:`_panel_integrals`
(numba), which the compiled cost integration calls panel by panel. The
tests hold the two together to 1e-12. Pure functions of arrays; the compiled ones check
no inputs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.polynomial import legendre as leg
from numpy.typing import NDArray
from scipy.optimize import brentq

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


#: Largest Gauss-Legendre order of one panel; a knot span that gets more nodes is split
#: into equal panels (docs/design.md §5).
GL_MAX = 48


#: Sub-panels of the fine rule that integrates the interpolated torque norms.
FINE_SUB = 4


def gauss_legendre_table(n_max: int = GL_MAX) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] for orders 1..n_max.

    Returns
    -------
    x, w : ndarray, shape (n_max + 1, n_max)
        Row ``g`` holds the ``g`` nodes / weights of the order-``g`` rule (zero padded).
    """
    x = np.zeros((n_max + 1, n_max))
    w = np.zeros((n_max + 1, n_max))
    for g in range(1, n_max + 1):
        xg, wg = np.polynomial.legendre.leggauss(g)
        x[g, :g] = 0.5 * (xg + 1.0)
        w[g, :g] = 0.5 * wg
    return x, w


GL_X, GL_W = gauss_legendre_table()


def fine_points(g: int, n_sub: int = FINE_SUB) -> np.ndarray:
    """Nodes of the fine rule of an order-``g`` panel, ``xi`` in [-1, 1], ascending.

    The order-``g`` Gauss-Legendre nodes of ``n_sub`` equal sub-panels; shape
    (n_sub * g,). Symmetric: ``xi[n_sub g - 1 - f] = -xi[f]``. Each has the weight
    ``GL_W[g, f % g] / n_sub`` (on [0, 1]).
    """
    sub = (np.arange(n_sub)[:, None] + GL_X[g, None, :g]) * (2.0 / n_sub) - 1.0
    return sub.ravel()


def bracket_points(g: int) -> np.ndarray:
    """Where the sign of an interpolated power is checked, ``xi`` ascending, shape (2g + 1,).

    ``-1``, the ``g`` nodes with the midpoints between consecutive nodes, and ``1``.
    """
    xi = 2.0 * GL_X[g, :g] - 1.0
    pts = np.empty(2 * g + 1)
    pts[0] = -1.0
    pts[1:-1:2] = xi
    pts[2:-1:2] = 0.5 * (xi[:-1] + xi[1:])
    pts[-1] = 1.0
    return pts


def _lagrange(g: int, pts: np.ndarray) -> np.ndarray:
    """Lagrange basis of the order-``g`` nodes at ``pts``, shape (len(pts), g).

    Barycentric form with the Gauss-Legendre weights ``(-1)^j sqrt((1 - xi_j^2) w_j)``.
    """
    xi = 2.0 * GL_X[g, :g] - 1.0
    lam = (-1.0) ** np.arange(g) * np.sqrt((1.0 - xi * xi) * 2.0 * GL_W[g, :g])
    d = pts[:, None] - xi[None, :]
    hit = np.abs(d) < 1e-15
    d[hit] = 1.0
    basis = lam / d
    basis /= basis.sum(axis=1, keepdims=True)
    rows = hit.any(axis=1)
    basis[rows] = hit[rows].astype(float)
    return basis


def interpolation_tables(
    n_max: int = GL_MAX, n_sub: int = FINE_SUB
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interpolation tables of the order-``g`` node sets, flat, for g = 1..n_max.

    Each ``*_off[g]`` (int64, shape (n_max + 1,)) is where the order-``g`` table starts.

    Returns
    -------
    fine, fine_off
        (g, n_sub g / 2): column ``f`` maps the node values to the interpolant's values
        at fine points ``f`` and ``n_sub g - 1 - f`` (:func:`fine_points`), using the
        symmetry of the rule: with ``S_j = F_j + F_{g-1-j}`` and ``D_j = F_j - F_{g-1-j}``
        (j < g // 2) the column holds ``a_j`` then ``b_j`` (then, for odd g, ``c`` of the
        middle node ``m``), and ``p(xi_f) = E + O``, ``p(-xi_f) = E - O`` with
        ``E = sum a_j S_j + c F_m``, ``O = sum b_j D_j``. Stored by rows, so that a row
        (one node, every fine point) is contiguous.
    brk, brk_off
        (2 g + 1, g): the Lagrange basis at :func:`bracket_points`.
    leg, leg_off
        (g, g): node values -> Legendre coefficients (in ``xi``) of the interpolant, the
        exact discrete transform ``c_n = (2n + 1)/2 sum_j w_j P_n(xi_j) f_j``.
    """
    tabs: dict[str, list[np.ndarray]] = {"fine": [], "brk": [], "leg": []}
    offs = {k: np.zeros(n_max + 1, dtype=np.int64) for k in tabs}
    for g in range(1, n_max + 1):
        xi = 2.0 * GL_X[g, :g] - 1.0
        half = g // 2
        A = _lagrange(g, fine_points(g, n_sub))[: n_sub * g // 2]
        lo, hi = A[:, :half], A[:, g - 1 : g - 1 - half : -1]
        sym = [0.5 * (lo + hi), 0.5 * (lo - hi)] + ([A[:, half : half + 1]] if g % 2 else [])
        new = {
            "fine": np.ascontiguousarray(np.hstack(sym).T),
            "brk": _lagrange(g, bracket_points(g)),
            "leg": (np.arange(g)[:, None] + 0.5)
            * np.polynomial.legendre.legvander(xi, g - 1).T
            * (2.0 * GL_W[g, :g]),
        }
        for k, t in new.items():
            offs[k][g] = sum(x.size for x in tabs[k])
            tabs[k].append(t.ravel())
    return (
        np.concatenate(tabs["fine"]), offs["fine"],
        np.concatenate(tabs["brk"]), offs["brk"],
        np.concatenate(tabs["leg"]), offs["leg"],
    )  # fmt: skip


FINE, FINE_OFF, BRK, BRK_OFF, LEG, LEG_OFF = interpolation_tables()


def quadrature_panels(knots: FloatArray, samples: int) -> tuple[FloatArray, FloatArray, IntArray]:
    """Panels of the composite Gauss-Legendre rule of method "exact" (docs/design.md §5).

    Every non-empty knot span is split into ``P = ceil(samples / (spans * 48))`` equal
    panels; the ``n = spans * P`` panels share ``max(samples, 3 n)`` nodes, the first
    ``samples mod n`` panels one more than the others (at least 3, at most 48 each).
    The integrands are smooth inside a knot span, so they are smooth on every panel.

    Parameters
    ----------
    knots : ndarray
        Clamped knot vector in ``u = t / T``.
    samples : int
        Requested number of nodes (the scenario's ``samples``).

    Returns
    -------
    ua, ub : ndarray, shape (n,)
        Panel ends in ``u``.
    order : ndarray of int64, shape (n,)
        Nodes of each panel.
    """
    brk = np.unique(knots)
    spans = brk.size - 1
    per_span = -(-samples // (spans * GL_MAX))
    n = spans * per_span
    base, extra = divmod(samples, n)
    if base < 3:
        base, extra = 3, 0
    frac = np.arange(per_span + 1) / per_span
    edges = brk[:-1, None] + np.diff(brk)[:, None] * frac[None, :]
    order = np.full(n, base, dtype=np.int64)
    order[:extra] += 1
    return edges[:, :-1].ravel(), edges[:, 1:].ravel(), order


def quadrature_nodes(knots: FloatArray, samples: int, T: float) -> tuple[FloatArray, FloatArray]:
    """Nodes and weights of the composite Gauss-Legendre rule (method "exact").

    The nodes of :func:`quadrature_panels`, panel after panel: the times at which the
    trajectory, the wheel speeds and the torques are evaluated for the cost integrals.
    The weights integrate smooth integrands (``W_net``); the costs themselves are
    integrated by :func:`panel_integrals`.

    Returns
    -------
    t, w : ndarray, shape (max(samples, 3 panels),)
        Nodes in s and weights in s.
    """
    ua, ub, order = quadrature_panels(knots, samples)
    x = np.concatenate([GL_X[g, :g] for g in order])
    w = np.concatenate([GL_W[g, :g] for g in order])
    h = np.repeat(ub - ua, order)
    return (np.repeat(ua, order) + h * x) * T, h * w * T


#: Legendre recurrence ``P_{n+1} = A_n xi P_n - B_n P_{n-1}`` and ``1 / (2n + 1)``.
_REC_A = np.array([(2 * n + 1) / (n + 1) for n in range(GL_MAX + 1)])
_REC_B = np.array([n / (n + 1) for n in range(GL_MAX + 1)])
_INV_2N1 = np.array([1.0 / (2 * n + 1) for n in range(GL_MAX + 1)])


@njit(cache=True)
def _legendre(c: np.ndarray, g: int, xi: float) -> tuple[float, float, float]:  # pragma: no cover
    """``p(xi) = sum_n c_n P_n(xi)`` (n < g), ``p'(xi)`` and ``int_{-1}^{xi} p``.

    Uses ``P'_{n+1} = P'_{n-1} + (2n + 1) P_n`` and, for n >= 1,
    ``int_{-1}^{xi} P_n = (P_{n+1} - P_{n-1}) / (2n + 1)``.
    """
    val = c[0]
    der = 0.0
    area = c[0] * (xi + 1.0)
    p_prev = 1.0
    p_cur = xi
    d_prev = 0.0
    d_cur = 1.0
    for n in range(1, g):
        val += c[n] * p_cur
        der += c[n] * d_cur
        p_next = _REC_A[n] * xi * p_cur - _REC_B[n] * p_prev
        area += c[n] * (p_next - p_prev) * _INV_2N1[n]
        d_next = d_prev + (2 * n + 1) * p_cur
        p_prev = p_cur
        p_cur = p_next
        d_prev = d_cur
        d_cur = d_next
    return val, der, area


def _positive_part(c: FloatArray, xi: FloatArray) -> float:
    """``int_{-1}^{1} max(p, 0) dxi`` of the Legendre series ``c``.

    The roots of ``p`` are located (``brentq``) in every bracket where its sign changes
    between consecutive points ``xi`` (ascending, from -1 to 1); ``p`` is integrated
    exactly (``legint``) on the pieces where it is positive. Roots that come in pairs
    between two points are not seen: their lobe is below the interpolation error.
    """
    v = leg.legval(xi, c)
    pos = v > 0.0
    ends = [-1.0]
    signs = [bool(pos[0])]
    for j in np.nonzero(pos[:-1] != pos[1:])[0]:
        ends.append(brentq(leg.legval, xi[j], xi[j + 1], args=(c,), xtol=1e-13))
        signs.append(bool(pos[j + 1]))
    ends.append(1.0)
    A = leg.legval(np.array(ends), leg.legint(c, lbnd=-1.0))
    return math.fsum(float(b - a) for a, b, up in zip(A[:-1], A[1:], signs, strict=True) if up)


@njit(cache=True)
def _root_area(
    c: np.ndarray, g: int, xl: float, xr: float, vl: float, vr: float
) -> float:  # pragma: no cover
    """``int_{-1}^{r} p`` at a root ``r`` of the Legendre series in [xl, xr].

    ``(vl > 0) != (vr > 0)``. Newton's method from the secant point, kept in the bracket
    (bisection where a step leaves it), until a step is below 1e-9; the last step is
    taken in the Taylor expansion of the integral, ``A(x - s) = A - p s + p' s^2 / 2``
    (the integral of ``max(p, 0)`` depends on the root to second order only).
    """
    x = (xl * vr - xr * vl) / (vr - vl)
    if not xl <= x <= xr:
        x = 0.5 * (xl + xr)
    pos_l = vl > 0.0
    area = 0.0
    for _ in range(60):
        v, d, area = _legendre(c, g, x)
        if v == 0.0:
            return area
        if (v > 0.0) == pos_l:
            xl = x
        else:
            xr = x
        if d != 0.0:
            step = v / d
            if abs(step) <= 1e-9 and xl <= x - step <= xr:
                return area - v * step + 0.5 * d * step * step
            x_new = x - step
        else:
            x_new = xl - 1.0
        if not xl < x_new < xr:
            x_new = 0.5 * (xl + xr)
        x = x_new
    return area


@njit(cache=True)
def _bracket_xi(f: int, g: int) -> float:  # pragma: no cover
    """``xi`` of bracket point ``f`` of an order-``g`` panel (see :func:`bracket_points`)."""
    if f == 0:
        return -1.0
    if f == 2 * g:
        return 1.0
    if f % 2 == 1:
        return 2.0 * GL_X[g, f // 2] - 1.0
    return 0.5 * ((2.0 * GL_X[g, f // 2 - 1] - 1.0) + (2.0 * GL_X[g, f // 2] - 1.0))


def panel_integrals(
    L0: FloatArray, Lr: FloatArray, W: FloatArray, h: float
) -> tuple[float, float, float, float]:
    """``C0, C1, E_plus, W_net`` of one panel from the integrands at its ``g`` nodes.

    The rule (docs/design.md §5), the same in :func:`_panel_integrals`: the
    torques ``L0`` and ``L_r`` and the powers ``W`` are smooth on a panel, so each
    component is replaced by its interpolating polynomial of degree ``g - 1`` through
    the nodes. ``W_net`` is the Gauss-Legendre sum. The norms ``|L0|``, ``|L_r|`` are not
    smooth where a torque nearly vanishes, so they are integrated from the interpolants
    by the order-``g`` rule on ``FINE_SUB`` equal sub-panels (:func:`fine_points`).
    ``max(W_i, 0)`` has a kink where ``W_i`` changes sign: its interpolant is integrated
    exactly between its roots, bracketed by the sign changes over the panel ends, the
    nodes and the midpoints between them (:func:`bracket_points`).

    Parameters
    ----------
    L0, Lr : ndarray, shape (g, 3)
        Euler torque (eq. 15) and wheel torque ``Gs u_s`` (eq. 27) at the nodes, N m.
    W : ndarray, shape (g, M)
        Motor powers at the nodes, W.
    h : float
        Panel length, s.

    Returns
    -------
    C0, C1, E_plus, W_net : float
        N m s, N m s, J, J.
    """
    g = L0.shape[0]
    xi = 2.0 * GL_X[g, :g] - 1.0
    wg = GL_W[g, :g]
    coef = np.asarray(
        np.linalg.solve(leg.legvander(xi, g - 1), np.hstack([L0, Lr, W])), dtype=np.float64
    )
    fine = leg.legval(fine_points(g), coef[:, :6]).T  # (FINE_SUB g, 6)
    wf = h * np.tile(wg, FINE_SUB) / FINE_SUB
    C0 = float(wf @ np.linalg.norm(fine[:, 0:3], axis=1))
    C1 = float(wf @ np.linalg.norm(fine[:, 3:6], axis=1))
    xb = bracket_points(g)
    E_plus = 0.5 * h * math.fsum(_positive_part(coef[:, 6 + m], xb) for m in range(W.shape[1]))
    W_net = float(h * wg @ W.sum(axis=1))
    return C0, C1, E_plus, W_net


@njit(cache=True, inline="always")
def _sym_pair(
    Fx: np.ndarray, Fy: np.ndarray, Fz: np.ndarray, j: int, jj: int
) -> tuple[float, float, float, float, float, float]:  # pragma: no cover
    """``S_j = F_j + F_jj`` and ``D_j = F_j - F_jj`` of a 3-vector integrand (``fine``)."""
    return (
        Fx[j] + Fx[jj],
        Fy[j] + Fy[jj],
        Fz[j] + Fz[jj],
        Fx[j] - Fx[jj],
        Fy[j] - Fy[jj],
        Fz[j] - Fz[jj],
    )


#: Rows of :func:`_panel_integrals`' work array ``E``: the sums ``E`` and ``O`` of the
#: three torque components at every fine point, and the norms' sum.
N_FINE_ROWS = 7


@njit(cache=True)
def _panel_integrals(
    F: np.ndarray,
    g: int,
    n_comp: int,
    h: float,
    V: np.ndarray,
    c: np.ndarray,
    E: np.ndarray,
    acc: np.ndarray,
    only: int = 0,
) -> None:  # pragma: no cover
    """Add ``C0, C1, E_plus, W_net`` of one panel to ``acc``.

    The compiled twin of :func:`panel_integrals`, where the rule is described.

    ``F[:, :g]`` holds the integrands at the panel's nodes, one row a component:
    ``L0`` (rows 0-2), ``L_r`` (3-5) and the powers ``W`` (6 on); ``n_comp`` = 3
    integrates C0 alone. ``h`` is the panel length in s; ``V`` (2 GL_MAX + 1, M), ``c``
    (GL_MAX,) and ``E`` (N_FINE_ROWS, FINE_SUB GL_MAX / 2) are work arrays. ``only`` = 2
    adds C1 alone (the C0 norm and the powers are skipped).

    The interpolants at the fine points are accumulated node by node over all fine
    points at once (the same sums, term by term, as one fine point at a time).
    """
    half = g // 2
    odd = g % 2 == 1
    n_norm = 1 if n_comp == 3 else 2
    nf2 = FINE_SUB * g // 2
    base = FINE_OFF[g]
    E0 = E[0, :nf2]
    E1 = E[1, :nf2]
    E2 = E[2, :nf2]
    O0 = E[3, :nf2]
    O1 = E[4, :nf2]
    O2 = E[5, :nf2]
    LR = E[6, :nf2]
    for q in range(1 if only == 2 else 0, n_norm):
        k0 = 3 * q
        Fx = F[k0]
        Fy = F[k0 + 1]
        Fz = F[k0 + 2]
        for f in range(nf2):
            E0[f] = 0.0
            E1[f] = 0.0
            E2[f] = 0.0
            O0[f] = 0.0
            O1[f] = 0.0
            O2[f] = 0.0
        # two nodes a pass (half the loads and stores of the sums), then the odd one
        j = 0
        while j < half:
            two = j + 1 < half
            jj = g - 1 - j
            sx, sy, sz, dx, dy, dz = _sym_pair(Fx, Fy, Fz, j, jj)
            a_row = FINE[base + j * nf2 : base + (j + 1) * nf2]
            b_row = FINE[base + (half + j) * nf2 : base + (half + j + 1) * nf2]
            if two:
                tx, ty, tz, ex, ey, ez = _sym_pair(Fx, Fy, Fz, j + 1, jj - 1)
                a2_row = FINE[base + (j + 1) * nf2 : base + (j + 2) * nf2]
                b2_row = FINE[base + (half + j + 1) * nf2 : base + (half + j + 2) * nf2]
                for f in range(nf2):
                    a = a_row[f]
                    b = b_row[f]
                    a2 = a2_row[f]
                    b2 = b2_row[f]
                    E0[f] = E0[f] + a * sx + a2 * tx
                    E1[f] = E1[f] + a * sy + a2 * ty
                    E2[f] = E2[f] + a * sz + a2 * tz
                    O0[f] = O0[f] + b * dx + b2 * ex
                    O1[f] = O1[f] + b * dy + b2 * ey
                    O2[f] = O2[f] + b * dz + b2 * ez
                j += 2
            else:
                for f in range(nf2):
                    a = a_row[f]
                    b = b_row[f]
                    E0[f] += a * sx
                    E1[f] += a * sy
                    E2[f] += a * sz
                    O0[f] += b * dx
                    O1[f] += b * dy
                    O2[f] += b * dz
                j += 1
        if odd:
            rc = base + 2 * half * nf2
            c_row = FINE[rc : rc + nf2]
            mx = Fx[half]
            my = Fy[half]
            mz = Fz[half]
            for f in range(nf2):
                cm = c_row[f]
                E0[f] += cm * mx
                E1[f] += cm * my
                E2[f] += cm * mz
        for f in range(nf2):
            e0 = E0[f]
            e1 = E1[f]
            e2 = E2[f]
            o0 = O0[f]
            o1 = O1[f]
            o2 = O2[f]
            left = np.sqrt((e0 + o0) ** 2 + (e1 + o1) ** 2 + (e2 + o2) ** 2)
            right = np.sqrt((e0 - o0) ** 2 + (e1 - o1) ** 2 + (e2 - o2) ** 2)
            LR[f] = left + right
        tot = 0.0
        r = 0  # f % g
        for f in range(nf2):
            tot += GL_W[g, r] * LR[f]
            r = 0 if r == g - 1 else r + 1
        acc[q] += h * tot / FINE_SUB
    if only == 2:
        return
    nb = 2 * g + 1
    n_w = n_comp - 6
    # the powers at the bracket points, all motors at once (odd points are the nodes)
    for f in range(0, nb, 2):
        row = BRK_OFF[g] + f * g
        for m in range(n_w):
            V[f, m] = 0.0
        for j in range(g):
            a = BRK[row + j]
            for m in range(n_w):
                V[f, m] += a * F[6 + m, j]
    for f in range(1, nb, 2):
        for m in range(n_w):
            V[f, m] = F[6 + m, f // 2]
    for m in range(n_w):
        k = 6 + m
        wsum = 0.0
        for e in range(g):
            wsum += GL_W[g, e] * F[k, e]
        acc[3] += h * wsum
        changes = False
        for f in range(1, nb):
            if (V[f, m] > 0.0) != (V[f - 1, m] > 0.0):
                changes = True
                break
        if not changes:
            if V[0, m] > 0.0:
                acc[2] += h * wsum
            continue
        # max(W, 0) has kinks here: integrate the interpolant between its roots
        for n in range(g):
            row = LEG_OFF[g] + n * g
            cn = 0.0
            for j in range(g):
                cn += LEG[row + j] * F[k, j]
            c[n] = cn
        up = V[0, m] > 0.0
        a_lo = 0.0
        pos = 0.0
        for f in range(nb - 1):
            if (V[f, m] > 0.0) != (V[f + 1, m] > 0.0):
                a_r = _root_area(
                    c, g, _bracket_xi(f, g), _bracket_xi(f + 1, g), V[f, m], V[f + 1, m]
                )
                if up:
                    pos += a_r - a_lo
                a_lo = a_r
                up = V[f + 1, m] > 0.0
        if up:
            pos += _legendre(c, g, 1.0)[2] - a_lo
        acc[2] += 0.5 * h * pos
