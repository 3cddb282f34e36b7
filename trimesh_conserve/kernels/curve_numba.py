"""
Compiled curve sweeps (thesis Alg 2, Alg 3 = Alg 6) and per-curve signed areas.
The numpy twin is ``curve_numpy.py``. ``prev[k]`` / ``nxt[k]`` are the neighbours
of point k along its curve (-1 past the end of an open curve); ``segs[k]`` are the
segments near the window that starts at k, which the guard tests for crossings
(``CurveTable.guard_segments``); the other arguments are those of the surface
sweeps (``surface_numba``).
"""

import numpy as np
from numba import njit, prange

__all__ = ["sweep_area_node", "sweep_area_edge", "curve_signed_areas"]

_TINY = 1e-13


@njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _cross_segments(p1x, p1y, p2x, p2y, p3x, p3y, p4x, p4y):
    """True if the segments p1p2 and p3p4 cross properly."""
    d1 = _orient(p3x, p3y, p4x, p4y, p1x, p1y)
    d2 = _orient(p3x, p3y, p4x, p4y, p2x, p2y)
    d3 = _orient(p1x, p1y, p2x, p2y, p3x, p3y)
    d4 = _orient(p1x, p1y, p2x, p2y, p4x, p4y)
    return d1 * d2 < 0.0 and d3 * d4 < 0.0


@njit(cache=True, inline="always")
def _at(P, i, k, ax, ay, k2, bx, by):
    if i == k:
        return ax, ay
    if i == k2:
        return bx, by
    return P[i, 0], P[i, 1]


@njit(cache=True)
def _window_crosses(P, seg, k, ax, ay, k2, bx, by):
    """
    True if a segment of the neighbourhood ``seg`` (rows of end points, -1 unused)
    that touches a moved point (k at (ax, ay), k2 at (bx, by)) properly crosses
    another segment of it that shares no end point with it.
    """
    S = seg.shape[0]
    for i in range(S):
        i0 = seg[i, 0]
        i1 = seg[i, 1]
        if i0 < 0 or not (i0 == k or i1 == k or i0 == k2 or i1 == k2):
            continue
        p1x, p1y = _at(P, i0, k, ax, ay, k2, bx, by)
        p2x, p2y = _at(P, i1, k, ax, ay, k2, bx, by)
        for j in range(S):
            j0 = seg[j, 0]
            j1 = seg[j, 1]
            if j0 < 0 or j == i or j0 == i0 or j0 == i1 or j1 == i0 or j1 == i1:
                continue
            if j < i and (j0 == k or j1 == k or j0 == k2 or j1 == k2):
                continue  # a pair of moved segments is tested once
            p3x, p3y = _at(P, j0, k, ax, ay, k2, bx, by)
            p4x, p4y = _at(P, j1, k, ax, ay, k2, bx, by)
            if _cross_segments(p1x, p1y, p2x, p2y, p3x, p3y, p4x, p4y):
                return True
    return False


@njit(cache=True, parallel=True)
def sweep_area_node(P, order, offsets, prev, nxt, segs, relax, guard, moved, rejected):
    """Single-node area-conserving relaxation of curve points (thesis Alg 2)."""
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            k = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            p = prev[k]
            q = nxt[k]
            x0 = P[p, 0]
            y0 = P[p, 1]
            x2 = P[q, 0]
            y2 = P[q, 1]
            cx = x2 - x0
            cy = y2 - y0
            ll = cx * cx + cy * cy
            if ll == 0.0:
                continue
            # (X2 - X0)^perp . (X1 - X0) = 2 A, thesis Alg 2
            px = -cy
            py = cx
            a2 = px * (P[k, 0] - x0) + py * (P[k, 1] - y0)
            tx = 0.5 * (x0 + x2) + a2 / ll * px
            ty = 0.5 * (y0 + y2) + a2 / ll * py
            dx = relax * (tx - P[k, 0])
            dy = relax * (ty - P[k, 1])
            if not np.isfinite(dx + dy):
                continue  # never write a non-finite coordinate
            newx = P[k, 0] + dx
            newy = P[k, 1] + dy
            if guard and _window_crosses(P, segs[k], k, newx, newy, -2, 0.0, 0.0):
                rejected[t] = 1
                continue
            P[k, 0] = newx
            P[k, 1] = newy
            moved[t] = np.sqrt(dx * dx + dy * dy)


@njit(cache=True, parallel=True)
def sweep_area_edge(P, order, offsets, prev, nxt, segs, relax, guard, moved, rejected):
    """
    Edge area-conserving relaxation of curve points (thesis Alg 3 = TSUR 2-D, Alg 6).

    Window (X0, X1, X2, X3) with X1 = point k: X1 and X2 go to 1/3 and 2/3 along
    X0X3 at the common height that keeps the signed area of X0 X1 X2 X3; with
    ``relax`` < 1 they go part of the way and a common shift along the normal of
    X0X3 (the area is linear in it) restores the area.
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            k = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            k2 = nxt[k]
            p = prev[k]
            q = nxt[k2]
            x0 = P[p, 0]
            y0 = P[p, 1]
            x3 = P[q, 0] - x0
            y3 = P[q, 1] - y0
            x1 = P[k, 0] - x0
            y1 = P[k, 1] - y0
            x2 = P[k2, 0] - x0
            y2 = P[k2, 1] - y0
            ll = np.sqrt(x3 * x3 + y3 * y3)
            if ll == 0.0:
                continue
            nx = -y3 / ll
            ny = x3 / ll
            # twice the signed area of X0 X1 X2 X3
            d0 = (x1 * y2 - y1 * x2) + (x2 * y3 - y2 * x3)
            h = -0.75 * d0 / ll  # thesis Alg 3: h = 3 A / (2 l)
            t1x = x3 / 3.0 + h * nx
            t1y = y3 / 3.0 + h * ny
            t2x = 2.0 * x3 / 3.0 + h * nx
            t2y = 2.0 * y3 / 3.0 + h * ny
            q1x = x1 + relax * (t1x - x1)
            q1y = y1 + relax * (t1y - y1)
            q2x = x2 + relax * (t2x - x2)
            q2y = y2 + relax * (t2y - y2)
            # common normal shift c restoring the area exactly (linear in c)
            dq = (q1x * q2y - q1y * q2x) + (q2x * y3 - q2y * x3)
            slope = (q1x - q2x - x3) * ny - (q1y - q2y - y3) * nx
            if abs(slope) <= _TINY * ll:
                continue
            c = (d0 - dq) / slope
            q1x += c * nx
            q1y += c * ny
            q2x += c * nx
            q2y += c * ny
            if not np.isfinite(q1x + q1y + q2x + q2y):
                continue
            if guard and _window_crosses(P, segs[k], k, x0 + q1x, y0 + q1y,
                                         k2, x0 + q2x, y0 + q2y):
                rejected[t] = 1
                continue
            dx1 = x0 + q1x - P[k, 0]
            dy1 = y0 + q1y - P[k, 1]
            dx2 = x0 + q2x - P[k2, 0]
            dy2 = y0 + q2y - P[k2, 1]
            P[k, 0] = x0 + q1x
            P[k, 1] = y0 + q1y
            P[k2, 0] = x0 + q2x
            P[k2, 1] = y0 + q2y
            moved[t] = max(np.sqrt(dx1 * dx1 + dy1 * dy1), np.sqrt(dx2 * dx2 + dy2 * dy2))


@njit(cache=True, parallel=True)
def curve_signed_areas(P, offsets):
    """Shoelace signed area of every curve, closed back to its first point."""
    nc = len(offsets) - 1
    out = np.zeros(nc)
    for c in prange(nc):
        lo = offsets[c]
        hi = offsets[c + 1]
        ox = P[lo, 0]
        oy = P[lo, 1]
        total = 0.0
        for k in range(lo, hi):
            m = k + 1 if k + 1 < hi else lo
            ax = P[k, 0] - ox
            ay = P[k, 1] - oy
            bx = P[m, 0] - ox
            by = P[m, 1] - oy
            total += ax * by - ay * bx
        out[c] = 0.5 * total
    return out
