"""
The triangles of the interface quads of a label volume (``extract.py``): two per
quad, split along the diagonal that keeps staircase lines from folding triangles
flat; where sides hold the middle vertices of necks, a fan from the first of them.
"""

import numpy as np


def edge_voxels(p, b):
    """
    The four voxels around every grid edge along axis b, from the padded volume p:
    the arrays ``v[(d1, d2)]`` of the voxels at offsets d1, d2 along the axes b + 1
    and b + 2, indexed by the edge's start corner, in the order (0, 0), (1, 1),
    (0, 1), (1, 0).
    """
    n = [s - 2 for s in p.shape]
    f, t = (b + 1) % 3, (b + 2) % 3
    out = []
    for d1, d2 in ((0, 0), (1, 1), (0, 1), (1, 0)):
        sl = [None] * 3
        sl[b] = slice(1, n[b] + 1)
        sl[f] = slice(d1, d1 + n[f] + 1)
        sl[t] = slice(d2, d2 + n[t] + 1)
        out.append(p[tuple(sl)])
    return out


def _line_edges(p, corner_shape, outside):
    """
    For every axis, which grid edges along it (by their start corner, an array of
    ``corner_shape``) lie on a line: their four voxels (the padded volume ``p``) hold
    three or more labels, ``outside`` included, or three are outside (an edge of the
    outer box).
    """
    n = [s - 2 for s in p.shape]
    out = []
    for b in range(3):
        a, c, d, e = edge_voxels(p, b)
        three = ((c != a).astype(np.int8) + ((d != a) & (d != c))
                 + ((e != a) & (e != c) & (e != d))) >= 2
        three |= ((a == outside).astype(np.int8) + (c == outside) + (d == outside)
                  + (e == outside)) >= 3
        line = np.zeros(corner_shape, dtype=bool)
        sl = [slice(None)] * 3
        sl[b] = slice(0, n[b])
        line[tuple(sl)] = three
        out.append(line.reshape(-1))
    return out


def _zigzag_quads(p, key, normal_axis, corner_shape, outside):
    """
    The quads to split along their diagonal 1-3 instead of 0-2: those with a corner
    where two of their sides lie on one line (the inner corner of a staircase line).
    Split through that corner, no triangle has three consecutive line vertices,
    which would fold flat as the line straightens.
    """
    line = _line_edges(p, corner_shape, outside)
    u = (normal_axis.astype(np.int64) + 1) % 3
    v = (normal_axis.astype(np.int64) + 2) % 3
    side = np.zeros((len(key), 4), dtype=bool)
    for a in range(3):
        q = np.flatnonzero(u == a)
        side[q, 0] = line[a][key[q, 0]]
        side[q, 2] = line[a][key[q, 3]]
        q = np.flatnonzero(v == a)
        side[q, 1] = line[a][key[q, 1]]
        side[q, 3] = line[a][key[q, 0]]
    corner = side & np.roll(side, 1, axis=1)  # corner c: sides c - 1 and c
    return (corner[:, 1] | corner[:, 3]) & ~(corner[:, 0] | corner[:, 2])


def _triangles(ids, mids, turn=None):
    """Two triangles per quad (along the diagonal 0-2, or 1-3 where ``turn``); where
    sides hold middle vertices, a fan from the first of them over the quad's corners
    and the other middles (k middles: k + 2 triangles, none with three points on one
    side); returns the faces and the triangles of every quad, in quad order (written
    in place: every quad's first triangle at ``start``, the sum of those before)."""
    q = len(ids)
    n_mid = (mids >= 0).sum(axis=1)
    per_quad = 2 + n_mid
    start = np.zeros(q, dtype=np.int64)
    np.cumsum(per_quad[:-1], out=start[1:])
    tri = np.zeros((int(per_quad.sum()), 3), dtype=np.int64)
    for c, (x, y) in enumerate(((0, 0), (1, 2), (2, 3))):
        tri[start, c] = ids[:, x]
        tri[start + 1, c] = ids[:, y]
    if turn is not None:
        tq = np.flatnonzero(turn & (n_mid == 0))
        for c, (x, y) in enumerate(((1, 1), (2, 3), (3, 0))):
            tri[start[tq], c] = ids[tq, x]
            tri[start[tq] + 1, c] = ids[tq, y]
    hq = np.flatnonzero(n_mid > 0)
    if len(hq):
        side = np.argmax(mids[hq] >= 0, axis=1)  # the fan's apex: the first middle
        turn4 = (side[:, None] + np.arange(4)[None, :]) % 4
        r = np.take_along_axis(ids[hq], turn4, axis=1)  # corners from that side's start
        m = np.take_along_axis(mids[hq], turn4, axis=1)  # middles of the sides in turn
        # the polygon after the apex: r1, m1, r2, m2, r3, m3, r0 (missing middles -1)
        ring = np.column_stack((r[:, 1], m[:, 1], r[:, 2], m[:, 2], r[:, 3], m[:, 3],
                                r[:, 0]))
        keep = ring >= 0
        # compact each ring to its points, in order
        order = np.argsort(~keep, axis=1, kind="stable")
        ring = np.take_along_axis(ring, order, axis=1)
        count = keep.sum(axis=1)  # 4 + (k - 1): the fan's k + 2 triangles
        apex = m[:, 0]
        for t in range(6):
            has = t + 1 < count
            rows = start[hq[has]] + t
            tri[rows, 0] = apex[has]
            tri[rows, 1] = ring[has, t]
            tri[rows, 2] = ring[has, t + 1]
    return tri, per_quad
