"""
Compiled junction pair moves of a region map and the check that no two segments of
its chains meet. The numpy twin is ``plane_numpy.py``, where the arguments are
described; the formulas are in :mod:`trimesh_conserve.regions.pairs`. Both run the
same batches and the same bucket grid.
"""

import numpy as np
from numba import njit, prange

__all__ = ["junction_pass", "segment_hits"]

_LOW = np.iinfo(np.int64).min


@njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True, inline="always")
def _meet(p1x, p1y, p2x, p2y, p3x, p3y, p4x, p4y):
    """Segments p1p2 and p3p4 meet (touching and collinear overlap included)."""
    if (min(p1x, p2x) > max(p3x, p4x) or min(p3x, p4x) > max(p1x, p2x)
            or min(p1y, p2y) > max(p3y, p4y) or min(p3y, p4y) > max(p1y, p2y)):
        return False
    d1 = _orient(p3x, p3y, p4x, p4y, p1x, p1y)
    d2 = _orient(p3x, p3y, p4x, p4y, p2x, p2y)
    d3 = _orient(p1x, p1y, p2x, p2y, p3x, p3y)
    d4 = _orient(p1x, p1y, p2x, p2y, p4x, p4y)
    return d1 * d2 <= 0.0 and d3 * d4 <= 0.0


@njit(cache=True, inline="always")
def _window_point(P, along, op, c, i, k, nJx, nJy, nqx, nqy):
    """Point i (0 = J) of chain c of the window after the move: (x, y, exists)."""
    if i == 0:
        return nJx, nJy, True
    if c == k and i == 1:
        return nqx, nqy, True
    p = along[op, c, i - 1]
    if p < 0:
        return 0.0, 0.0, False
    return P[p, 0], P[p, 1], True


@njit(cache=True)
def _window_crosses(P, along, op, k, nJx, nJy, nqx, nqy):
    W = along.shape[2]
    n = 3 * W
    for u in range(n):
        cu, iu = u // W, u % W
        for v in range(u + 1, n):
            cv, iv = v // W, v % W
            changed = (((cu == k) and iu < 2) or ((cu != k) and iu == 0)
                       or ((cv == k) and iv < 2) or ((cv != k) and iv == 0))
            if not changed:
                continue
            if (cu == cv and abs(iu - iv) <= 1) or (iu == 0 and iv == 0):
                continue
            ax, ay, oa = _window_point(P, along, op, cu, iu, k, nJx, nJy, nqx, nqy)
            bx, by, ob = _window_point(P, along, op, cu, iu + 1, k, nJx, nJy, nqx, nqy)
            cx, cy, oc = _window_point(P, along, op, cv, iv, k, nJx, nJy, nqx, nqy)
            dx, dy, od = _window_point(P, along, op, cv, iv + 1, k, nJx, nJy, nqx, nqy)
            if oa and ob and oc and od and _meet(ax, ay, bx, by, cx, cy, dx, dy):
                return True
    return False


@njit(cache=True, inline="always")
def _sign(left, right):
    """+1 if a region is on a chain's left, -1 on its right, 0 if on neither."""
    return (1.0 if left else 0.0) - (1.0 if right else 0.0)


@njit(cache=True, parallel=True)
def junction_pass(P, ops, k, j_pts, q_pts, r_pts, S, labels, along, relax, moved, rejected):
    """One batch of junction pair moves on chain ``k`` (in place on ``P``)."""
    o1, o2 = (k + 1) % 3, (k + 2) % 3
    for t in prange(len(ops)):
        op = ops[t]
        j0 = j_pts[op, 0]
        Jx, Jy = P[j0, 0], P[j0, 1]
        qi, ri = q_pts[op, k], r_pts[op, k]
        qx, qy = P[qi, 0], P[qi, 1]
        rx, ry = P[ri, 0], P[ri, 1]
        A, B = labels[op, k, 0], labels[op, k, 1]
        C = _LOW
        for o in (o1, o2):
            for side in range(2):
                lab = labels[op, o, side]
                if lab != A and lab != B and lab > C:
                    C = lab
        gCx = gCy = cAx = cAy = 0.0
        tx, ty = qx, qy
        seg = min(np.hypot(qx - Jx, qy - Jy), np.hypot(rx - qx, ry - qy))
        for o in (o1, o2):
            p = q_pts[op, o]
            ox, oy = P[p, 0], P[p, 1]
            tx += ox
            ty += oy
            seg = min(seg, np.hypot(ox - Jx, oy - Jy))
            px, py = (oy, -ox) if S[op, o] else (-oy, ox)
            sC = _sign(labels[op, o, 0] == C, labels[op, o, 1] == C)
            sA = _sign(labels[op, o, 0] == A, labels[op, o, 1] == A)
            gCx += 0.5 * sC * px
            gCy += 0.5 * sC * py
            cAx += 0.5 * sA * px
            cAy += 0.5 * sA * py
        # the junction's target move, with C's area held
        dJx = relax * (tx / 3.0 - Jx)
        dJy = relax * (ty / 3.0 - Jy)
        gg = gCx * gCx + gCy * gCy
        fine = gg > 1e-24 * ((Jx - qx) ** 2 + (Jy - qy) ** 2)
        if fine:
            f = (dJx * gCx + dJy * gCy) / gg
            dJx -= f * gCx
            dJy -= f * gCy
        sgn = 1.0 if S[op, k] else -1.0
        # A's change, affine in dq: c0 + dq . w (A is the left of chain k)
        c0 = dJx * cAx + dJy * cAy + 0.5 * sgn * (dJx * qy - dJy * qx)
        wx = 0.5 * sgn * (ry - Jy - dJy)
        wy = 0.5 * sgn * (-rx + Jx + dJx)
        dqx = relax * (0.5 * (Jx + dJx + rx) - qx)
        dqy = relax * (0.5 * (Jy + dJy + ry) - qy)
        ww = wx * wx + wy * wy
        fine = fine and ww > 0.0
        if fine:
            f = (c0 + dqx * wx + dqy * wy) / ww
            dqx -= f * wx
            dqy -= f * wy
        step = max(np.hypot(dJx, dJy), np.hypot(dqx, dqy))
        go = fine and step < 0.5 * seg and np.isfinite(step)
        nJx, nJy, nqx, nqy = Jx + dJx, Jy + dJy, qx + dqx, qy + dqy
        if go and _window_crosses(P, along, op, k, nJx, nJy, nqx, nqy):
            go = False
        if go:
            for c in range(3):
                P[j_pts[op, c], 0] = nJx
                P[j_pts[op, c], 1] = nJy
            P[qi, 0] = nqx
            P[qi, 1] = nqy
            moved[op] = step
            rejected[op] = 0
        else:
            moved[op] = 0.0
            rejected[op] = 1


@njit(cache=True)
def _hash(cx, cy, mask):
    return ((cx * 73856093) ^ (cy * 19349663)) & mask


@njit(cache=True, parallel=True)
def segment_hits(A, B, ends, h):
    """Flags of the segments that meet a segment they share no end point with."""
    n = len(A)
    hit = np.zeros(n, dtype=np.bool_)
    if n < 2:
        return hit
    bx, by = np.inf, np.inf
    for s in range(n):
        bx = min(bx, A[s, 0], B[s, 0])
        by = min(by, A[s, 1], B[s, 1])
    c0 = np.zeros((n, 2), dtype=np.int64)
    c1 = np.zeros((n, 2), dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    for s in prange(n):
        for a in range(2):
            base = bx if a == 0 else by
            c0[s, a] = np.int64(np.floor((min(A[s, a], B[s, a]) - base) / h))
            c1[s, a] = np.int64(np.floor((max(A[s, a], B[s, a]) - base) / h))
        count[s] = (c1[s, 0] - c0[s, 0] + 1) * (c1[s, 1] - c0[s, 1] + 1)
    first = np.zeros(n + 1, dtype=np.int64)
    first[0] = 0
    for s in range(n):
        first[s + 1] = first[s] + count[s]
    total = first[n]
    bits = 1
    while (1 << bits) < 2 * total:
        bits += 1
    size = 1 << bits
    mask = size - 1
    bucket = np.zeros(total, dtype=np.int64)
    for s in prange(n):
        ny = c1[s, 1] - c0[s, 1] + 1
        for e in range(count[s]):
            bucket[first[s] + e] = _hash(c0[s, 0] + e // ny, c0[s, 1] + e % ny, mask)
    # a counting sort of the entries by bucket (stable: segment order within one)
    start = np.zeros(size + 1, dtype=np.int64)
    for e in range(total):
        start[bucket[e] + 1] += 1
    for b in range(size):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    seg = np.zeros(total, dtype=np.int64)
    for s in range(n):
        for e in range(first[s], first[s + 1]):
            b = bucket[e]
            seg[fill[b]] = s
            fill[b] += 1
    for b in prange(size):
        for x in range(start[b], start[b + 1]):
            i = seg[x]
            for y in range(x + 1, start[b + 1]):
                j = seg[y]
                if i == j:
                    continue
                if (ends[i, 0] == ends[j, 0] or ends[i, 0] == ends[j, 1]
                        or ends[i, 1] == ends[j, 0] or ends[i, 1] == ends[j, 1]):
                    continue
                if _meet(A[i, 0], A[i, 1], B[i, 0], B[i, 1],
                         A[j, 0], A[j, 1], B[j, 0], B[j, 1]):
                    hit[i] = True  # only ever set: the same flags on any thread count
                    hit[j] = True
    return hit
