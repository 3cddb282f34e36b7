"""
numpy twins of the compiled curve sweeps in ``curve_numba.py``.
"""

import numpy as np

from ._batch import batches as _batches, dot as _dot

__all__ = ["sweep_area_node", "sweep_area_edge", "curve_signed_areas"]

_TINY = 1e-13


def _orient(a, b, c):
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _cross_segments(p1, p2, p3, p4):
    d1 = _orient(p3, p4, p1)
    d2 = _orient(p3, p4, p2)
    d3 = _orient(p1, p2, p3)
    d4 = _orient(p1, p2, p4)
    return (d1 * d2 < 0.0) & (d3 * d4 < 0.0)


def sweep_area_node(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    for lo, hi, K in _batches(order, offsets):
        p = prev[K]
        q = nxt[K]
        X0, X1, X2 = P[p], P[K], P[q]
        c = X2 - X0
        ll = _dot(c, c)
        ok = ll != 0.0
        perp = np.column_stack((-c[:, 1], c[:, 0]))
        a2 = _dot(perp, X1 - X0)  # thesis Alg 2: (X2 - X0)^perp . (X1 - X0) = 2A
        target = 0.5 * (X0 + X2) + (a2 / np.where(ok, ll, 1.0))[:, None] * perp
        d = relax * (target - X1)
        new = X1 + d
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            pp = prev[p]
            qq = nxt[q]
            m = (pp >= 0) & (pp != q)
            bad[m] |= _cross_segments(new[m], X2[m], P[pp[m]], X0[m])
            m = (qq >= 0) & (qq != p)
            bad[m] |= _cross_segments(X0[m], new[m], X2[m], P[qq[m]])
            bad &= ok
        apply = ok & ~bad
        P[K[apply]] = new[apply]
        moved[lo:hi] = np.where(apply, np.sqrt(_dot(d, d)), 0.0)
        rejected[lo:hi] = bad


def sweep_area_edge(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    for lo, hi, K in _batches(order, offsets):
        k2 = nxt[K]
        p = prev[K]
        q = nxt[k2]
        X0 = P[p]
        x3 = P[q] - X0
        x1 = P[K] - X0
        x2 = P[k2] - X0
        ll = np.sqrt(_dot(x3, x3))
        ok = ll != 0.0
        ls = np.where(ok, ll, 1.0)
        n = np.column_stack((-x3[:, 1], x3[:, 0])) / ls[:, None]

        def cr(a, b):
            return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

        d0 = cr(x1, x2) + cr(x2, x3)
        h = -0.75 * d0 / ls  # thesis Alg 3: h = 3 A / (2 l)
        t1 = x3 / 3.0 + h[:, None] * n
        t2 = 2.0 * x3 / 3.0 + h[:, None] * n
        q1 = x1 + relax * (t1 - x1)
        q2 = x2 + relax * (t2 - x2)
        dq = cr(q1, q2) + cr(q2, x3)
        slope = cr(q1 - q2 - x3, n)
        ok &= np.abs(slope) > _TINY * ll
        c = (d0 - dq) / np.where(ok, slope, 1.0)
        q1 = q1 + c[:, None] * n
        q2 = q2 + c[:, None] * n
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            zero = np.zeros_like(x3)
            bad |= _cross_segments(zero, q1, q2, x3)
            pp = prev[p]
            qq = nxt[q]
            m = (pp >= 0) & (pp != q)
            a = P[pp[m]] - X0[m]
            bad[m] |= (_cross_segments(q1[m], q2[m], a, zero[m])
                       | _cross_segments(q2[m], x3[m], a, zero[m]))
            m = (qq >= 0) & (qq != p)
            b = P[qq[m]] - X0[m]
            bad[m] |= (_cross_segments(zero[m], q1[m], x3[m], b)
                       | _cross_segments(q1[m], q2[m], x3[m], b))
            bad &= ok
        apply = ok & ~bad
        n1 = X0 + q1
        n2 = X0 + q2
        d1 = n1 - P[K]
        d2 = n2 - P[k2]
        P[K[apply]] = n1[apply]
        P[k2[apply]] = n2[apply]
        moved[lo:hi] = np.where(
            apply, np.maximum(np.sqrt(_dot(d1, d1)), np.sqrt(_dot(d2, d2))), 0.0)
        rejected[lo:hi] = bad

def curve_signed_areas(P, offsets):
    """Shoelace signed area of every curve, closed back to its first point."""
    n = len(P)
    sizes = np.diff(offsets)
    curve = np.repeat(np.arange(len(sizes)), sizes)
    nxt = np.arange(1, n + 1)
    last = offsets[1:] - 1
    nxt[last[sizes > 0]] = offsets[:-1][sizes > 0]
    origin = P[offsets[:-1]][curve]
    a = P - origin
    b = P[nxt] - origin
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return 0.5 * np.bincount(curve, weights=cross, minlength=len(sizes))
