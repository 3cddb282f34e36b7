"""
numpy twins of the compiled curve sweeps in ``curve_numba.py``.
"""

import numpy as np

from ._batch import batches as _batches, dot as _dot
from .tolerances import TINY

__all__ = ["sweep_area_node", "sweep_area_edge", "curve_signed_areas"]


def _orient(a, b, c):
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _cross_segments(p1, p2, p3, p4):
    d1 = _orient(p3, p4, p1)
    d2 = _orient(p3, p4, p2)
    d3 = _orient(p1, p2, p3)
    d4 = _orient(p1, p2, p4)
    return (d1 * d2 < 0.0) & (d3 * d4 < 0.0)


_GUARD_CHUNK = 8192


def _window_crosses(P, cols, whole, run, K, new1, K2, new2):
    """
    Vectorised twin of ``curve_numba._window_crosses`` for a batch: ``cols`` (B, W)
    and ``whole`` (B,) rows of ``CurveTable.guard_window``, ``K`` / ``K2`` the moved
    points (``K2`` = -2 for none) with their new positions.
    """
    out = np.zeros(len(K), dtype=bool)
    width = cols.shape[1]
    side = (width - run) // 2
    moved = np.arange(side - 1, side + run)  # start columns of the moved segments
    others = np.concatenate((np.arange(0, side - 1), np.arange(side + run, width - 1)))
    for lo in range(0, len(K), _GUARD_CHUNK):
        sl = slice(lo, lo + _GUARD_CHUNK)
        g = cols[sl].astype(np.int64)
        B = len(g)
        k, k2 = K[sl][:, None], K2[sl][:, None]
        xy = P[np.where(g >= 0, g, 0)]                             # (B, W, 2)
        xy = np.where((g == k)[..., None], new1[sl][:, None, :], xy)
        xy = np.where((g == k2)[..., None], new2[sl][:, None, :], xy)
        valid = g >= 0
        first = np.argmax(valid, axis=1)
        last = width - 1 - np.argmax(valid[:, ::-1], axis=1)
        # the other segments' end columns: outside the run, the closing one, and for an
        # edge window its far moved segment (tested against the first only)
        a = np.broadcast_to(others, (B, len(others)))
        b = a + 1
        a = np.column_stack((a, np.where(whole[sl] > 0, last, 0)))
        b = np.column_stack((b, np.where(whole[sl] > 0, first, 0)))
        ok_o = np.column_stack((np.ones((B, len(others)), bool), whole[sl] > 0))
        if run == 2:
            a = np.column_stack((a, np.full(B, side + 1)))
            b = np.column_stack((b, np.full(B, side + 2)))
            ok_o = np.column_stack((ok_o, np.ones(B, bool)))
        rows = np.arange(B)[:, None]
        ja, jb = g[rows, a], g[rows, b]                            # (B, T)
        ok_o &= (ja >= 0) & (jb >= 0)
        ia, ib = g[:, moved], g[:, moved + 1]                      # (B, M)
        share = ((ia[:, :, None] == ja[:, None, :]) | (ia[:, :, None] == jb[:, None, :])
                 | (ib[:, :, None] == ja[:, None, :]) | (ib[:, :, None] == jb[:, None, :]))
        test = ok_o[:, None, :] & ~share                           # (B, M, T)
        if run == 2:
            test[:, 1:, -1] = False  # the far moved segment is tested against the first
        p1 = np.broadcast_to(xy[:, moved][:, :, None, :], test.shape + (2,))
        p2 = np.broadcast_to(xy[:, moved + 1][:, :, None, :], test.shape + (2,))
        p3 = np.broadcast_to(xy[rows, a][:, None, :, :], test.shape + (2,))
        p4 = np.broadcast_to(xy[rows, b][:, None, :, :], test.shape + (2,))
        cross = _cross_segments(p1.reshape(-1, 2), p2.reshape(-1, 2), p3.reshape(-1, 2),
                                p4.reshape(-1, 2)).reshape(test.shape)
        out[sl] = (cross & test).any(axis=(1, 2))
    return out


def sweep_area_node(P, order, offsets, prev, nxt, cols, whole, relax, guard, moved,
                    rejected):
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
        ok &= np.isfinite(d).all(axis=1)  # never write a non-finite coordinate
        new = X1 + d
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            bad = _window_crosses(P, cols[K], whole[K], 1, K, new, np.full_like(K, -2),
                                  new) & ok
        apply = ok & ~bad
        P[K[apply]] = new[apply]
        moved[lo:hi] = np.where(apply, np.sqrt(_dot(d, d)), 0.0)
        rejected[lo:hi] = bad


def sweep_area_edge(P, order, offsets, prev, nxt, cols, whole, relax, guard, moved,
                    rejected):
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
        ok &= np.abs(slope) > TINY * ll
        c = (d0 - dq) / np.where(ok, slope, 1.0)
        q1 = q1 + c[:, None] * n
        q2 = q2 + c[:, None] * n
        ok &= np.isfinite(q1).all(axis=1) & np.isfinite(q2).all(axis=1)
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            bad = _window_crosses(P, cols[K], whole[K], 2, K, X0 + q1, k2, X0 + q2) & ok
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
