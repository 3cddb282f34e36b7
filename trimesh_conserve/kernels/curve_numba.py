"""
Compiled curve sweeps (thesis Alg 2, Alg 3 = Alg 6) and per-curve signed areas.
The numpy twin is ``curve_numpy.py``. ``prev[k]`` / ``nxt[k]`` are the neighbours
of point k along its curve (-1 past the end of an open curve); ``cols[k]``,
``whole[k]`` are the points near the window that starts at k, whose segments the
guard tests for crossings (``CurveTable.guard_window``); the other arguments are
those of the surface sweeps (``surface_numba``).
"""

import numpy as np
from numba import njit, prange

from .tolerances import TINY

__all__ = ["sweep_area_node", "sweep_area_edge", "curve_signed_areas"]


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
def _cross_moved(p3x, p3y, p4x, p4y, j0, j1, i0, i1, i2, i3, run,
                 q0x, q0y, q1x, q1y, q2x, q2y, q3x, q3y):
    """A segment (j0, j1) against the moved segments q0 q1, q1 q2 (and q2 q3)."""
    if j0 != i0 and j1 != i0 and j0 != i1 and j1 != i1:
        if _cross_segments(q0x, q0y, q1x, q1y, p3x, p3y, p4x, p4y):
            return True
    if j0 != i1 and j1 != i1 and j0 != i2 and j1 != i2:
        if _cross_segments(q1x, q1y, q2x, q2y, p3x, p3y, p4x, p4y):
            return True
    if run == 2 and j0 != i2 and j1 != i2 and j0 != i3 and j1 != i3:
        if _cross_segments(q2x, q2y, q3x, q3y, p3x, p3y, p4x, p4y):
            return True
    return False


@njit(cache=True)
def _window_crosses(P, cols, whole, run, k, ax, ay, k2, bx, by):
    """
    True if a moved segment of the window properly crosses a segment of its
    neighbourhood that shares no end point with it (k moved to (ax, ay), k2 to
    (bx, by); ``cols`` one row of ``CurveTable.guard_window``).
    """
    width = cols.shape[0]
    side = (width - run) // 2
    # the moved chain q0 q1 q2 (q3): the fixed point before, the moved points, after
    i0 = cols[side - 1]
    i1 = cols[side]
    i2 = cols[side + 1]
    i3 = cols[side + 2] if run == 2 else -1
    q0x, q0y = P[i0, 0], P[i0, 1]
    q1x, q1y = ax, ay
    if run == 1:
        q2x, q2y = P[i2, 0], P[i2, 1]
        q3x, q3y = q2x, q2y
    else:
        q2x, q2y = bx, by
        q3x, q3y = P[i3, 0], P[i3, 1]
    lox = min(min(q0x, q1x), min(q2x, q3x))
    hix = max(max(q0x, q1x), max(q2x, q3x))
    loy = min(min(q0y, q1y), min(q2y, q3y))
    hiy = max(max(q0y, q1y), max(q2y, q3y))
    # edge window: its two outer moved segments
    if run == 2 and _cross_segments(q0x, q0y, q1x, q1y, q2x, q2y, q3x, q3y):
        return True
    first = -1
    last = -1
    for c in range(width - 1):
        j0 = cols[c]
        if j0 >= 0 and first < 0:
            first = c
        if j0 >= 0:
            last = c
        if c >= side - 1 and c < side + run:
            continue  # a moved segment
        j1 = cols[c + 1]
        if j0 < 0 or j1 < 0:
            continue
        p3x, p3y = P[j0, 0], P[j0, 1]
        p4x, p4y = P[j1, 0], P[j1, 1]
        if (max(p3x, p4x) < lox or min(p3x, p4x) > hix
                or max(p3y, p4y) < loy or min(p3y, p4y) > hiy):
            continue
        if _cross_moved(p3x, p3y, p4x, p4y, j0, j1, i0, i1, i2, i3, run,
                        q0x, q0y, q1x, q1y, q2x, q2y, q3x, q3y):
            return True
    if whole:  # the segment that closes a short loop
        if cols[width - 1] >= 0:
            last = width - 1
        j0 = cols[last]
        j1 = cols[first]
        p3x, p3y = P[j0, 0], P[j0, 1]
        p4x, p4y = P[j1, 0], P[j1, 1]
        if _cross_moved(p3x, p3y, p4x, p4y, j0, j1, i0, i1, i2, i3, run,
                        q0x, q0y, q1x, q1y, q2x, q2y, q3x, q3y):
            return True
    return False


@njit(cache=True, parallel=True)
def sweep_area_node(P, order, offsets, prev, nxt, cols, whole, relax, guard, moved,
                    rejected):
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
            if guard and _window_crosses(P, cols[k], whole[k], 1, k, newx, newy, -2, 0.0,
                                         0.0):
                rejected[t] = 1
                continue
            P[k, 0] = newx
            P[k, 1] = newy
            moved[t] = np.sqrt(dx * dx + dy * dy)


@njit(cache=True, parallel=True)
def sweep_area_edge(P, order, offsets, prev, nxt, cols, whole, relax, guard, moved,
                    rejected):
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
            if abs(slope) <= TINY * ll:
                continue
            c = (d0 - dq) / slope
            q1x += c * nx
            q1y += c * ny
            q2x += c * nx
            q2y += c * ny
            if not np.isfinite(q1x + q1y + q2x + q2y):
                continue
            if guard and _window_crosses(P, cols[k], whole[k], 2, k, x0 + q1x, y0 + q1y,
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
