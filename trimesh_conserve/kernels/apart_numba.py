"""
Compiled check of faces kept apart (the second half of the region guard): pairs of
faces that share one vertex and pass through each other, star by star. The numpy
twin is ``apart_numpy.py``; both make the same decisions with the same arithmetic.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _cross
from .tolerances import CROSS_EPS

__all__ = ["star_crossings", "zone_crossings"]

# faces of one star held in a block (a larger star gets blocks of its own)
_STAR = 64
# pieces the vertices are split into, one block each (load balance over threads)
_PIECES = 64


@njit(cache=True, inline="always")
def _pierces(P, p, q, a, b, c):
    """Does the segment ``P[p] P[q]`` pass through the inside of the triangle
    ``P[a] P[b] P[c]``? Strict in every parameter (``checks._edges_through``)."""
    dx, dy, dz = P[q, 0] - P[p, 0], P[q, 1] - P[p, 1], P[q, 2] - P[p, 2]
    e1x, e1y, e1z = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    e2x, e2y, e2z = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    hx, hy, hz = _cross(dx, dy, dz, e2x, e2y, e2z)
    det = e1x * hx + e1y * hy + e1z * hz
    size = ((e1x * e1x + e1y * e1y + e1z * e1z) * (dx * dx + dy * dy + dz * dz)
            * (e2x * e2x + e2y * e2y + e2z * e2z)) ** 0.5
    if not abs(det) > 1e-14 * size:
        return False
    inv = 1.0 / det
    wx, wy, wz = P[p, 0] - P[a, 0], P[p, 1] - P[a, 1], P[p, 2] - P[a, 2]
    u = (wx * hx + wy * hy + wz * hz) * inv
    qx, qy, qz = _cross(wx, wy, wz, e1x, e1y, e1z)
    v = (dx * qx + dy * qy + dz * qz) * inv
    r = (e2x * qx + e2y * qy + e2z * qz) * inv
    return (u > CROSS_EPS) and (v > CROSS_EPS) and (u + v < 1.0 - CROSS_EPS) and (
        r > CROSS_EPS) and (r < 1.0 - CROSS_EPS)


@njit(cache=True, parallel=True)
def star_crossings(P, faces, vf_off, vf_faces, vertices, flags):
    """
    Pairs of faces around the vertices ``vertices`` that share only that vertex and
    pass through each other (the edge opposite it in one crosses the inside of the
    other); sets ``flags[f] = 1`` for both faces of each and returns their number.
    Every pair of faces that share one vertex is in the star of that vertex, so the
    stars of all vertices hold every such crossing: a sheet folded onto itself at a
    vertex, or two sheets through each other at a triple line. The cheap test comes
    first: the ends of the opposite edge strictly on two sides of the other face's
    plane (``n . (x - v)`` with ``n = (c - v) x (d - v)``, the same in the twin), and
    the ends of the other's opposite edge on two sides of its plane: an edge of one
    face through the other needs both (a point inside ``v c d`` on the plane of
    ``v a b`` has ``c`` and ``d`` on its two sides).
    """
    # per piece of the vertices, the star's faces: the two corners after v, relative
    # to v, and the normal (a x b), so that each pair reads them from a small block
    buf = np.zeros((_PIECES, _STAR, 9))
    ids = np.zeros((_PIECES, _STAR, 3), dtype=np.int64)
    n = len(vertices)
    count = 0
    for piece in prange(_PIECES):
        count += _stars(P, faces, vf_off, vf_faces, vertices, piece * n // _PIECES,
                        (piece + 1) * n // _PIECES, flags, buf[piece], ids[piece])
    return count


@njit(cache=True)
def _stars(P, faces, vf_off, vf_faces, vertices, k0, k1, flags, B, ix):
    """``star_crossings`` of the stars of ``vertices[k0:k1]``, with the blocks ``B``
    (coordinates) and ``ix`` (corners, face) for one star's faces."""
    count = 0
    for k in range(k0, k1):
        v = vertices[k]
        lo, hi = vf_off[v], vf_off[v + 1]
        if hi - lo > _STAR:  # a star beyond the blocks (rare): blocks of its own
            B, ix = np.zeros((hi - lo, 9)), np.zeros((hi - lo, 3), dtype=np.int64)
        count += _star(P, faces, vf_faces, v, lo, hi, flags, B, ix)
    return count


@njit(cache=True, inline="always")
def _star(P, faces, vf_faces, v, lo, hi, flags, B, ix):
    """The crossing pairs of the star of ``v`` (its faces ``vf_faces[lo:hi]``): each
    face's corners after ``v`` and its normal read once into ``B``, ``ix``."""
    vx, vy, vz = P[v, 0], P[v, 1], P[v, 2]
    for s in range(lo, hi):
        f = vf_faces[s]
        j = 0 if faces[f, 0] == v else (1 if faces[f, 1] == v else 2)
        a, b = faces[f, (j + 1) % 3], faces[f, (j + 2) % 3]
        r = s - lo
        ax, ay, az = P[a, 0] - vx, P[a, 1] - vy, P[a, 2] - vz
        bx, by, bz = P[b, 0] - vx, P[b, 1] - vy, P[b, 2] - vz
        fx, fy, fz = _cross(ax, ay, az, bx, by, bz)
        B[r, 0], B[r, 1], B[r, 2], B[r, 3], B[r, 4], B[r, 5] = ax, ay, az, bx, by, bz
        B[r, 6], B[r, 7], B[r, 8] = fx, fy, fz
        ix[r, 0], ix[r, 1], ix[r, 2] = a, b, f
    count = 0
    m = hi - lo
    for r in range(m):
        a, b = ix[r, 0], ix[r, 1]
        for t in range(r + 1, m):
            c, d = ix[t, 0], ix[t, 1]
            if a == c or a == d or b == c or b == d:  # an edge shared
                continue
            sa = B[t, 6] * B[r, 0] + B[t, 7] * B[r, 1] + B[t, 8] * B[r, 2]
            sb = B[t, 6] * B[r, 3] + B[t, 7] * B[r, 4] + B[t, 8] * B[r, 5]
            if not ((sa < 0.0 and sb > 0.0) or (sa > 0.0 and sb < 0.0)):
                continue
            sc = B[r, 6] * B[t, 0] + B[r, 7] * B[t, 1] + B[r, 8] * B[t, 2]
            sd = B[r, 6] * B[t, 3] + B[r, 7] * B[t, 4] + B[r, 8] * B[t, 5]
            if not ((sc < 0.0 and sd > 0.0) or (sc > 0.0 and sd < 0.0)):
                continue
            f, g = ix[r, 2], ix[t, 2]
            if (_pierces(P, a, b, faces[g, 0], faces[g, 1], faces[g, 2])
                    or _pierces(P, c, d, faces[f, 0], faces[f, 1], faces[f, 2])):
                flags[f] = 1
                flags[g] = 1
                count += 1
    return count


@njit(cache=True, inline="always")
def _sphere(P, faces, f):
    a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
    cx = (P[a, 0] + P[b, 0] + P[c, 0]) / 3.0
    cy = (P[a, 1] + P[b, 1] + P[c, 1]) / 3.0
    cz = (P[a, 2] + P[b, 2] + P[c, 2]) / 3.0
    r2 = 0.0
    for v in (a, b, c):
        dx, dy, dz = P[v, 0] - cx, P[v, 1] - cy, P[v, 2] - cz
        r2 = max(r2, dx * dx + dy * dy + dz * dz)
    return cx, cy, cz, np.sqrt(r2)


@njit(cache=True, inline="always")
def _bucket(i, j, k, mask):
    h = np.uint64(i * 73856093) ^ np.uint64(j * 19349663) ^ np.uint64(k * 83492791)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    return np.int64(h & mask)


@njit(cache=True, parallel=True)
def _spheres(P, faces, S):
    for f in prange(len(faces)):
        cx, cy, cz, r = _sphere(P, faces, f)
        S[f, 0], S[f, 1], S[f, 2] = cx, cy, cz
        S[f, 3] = r * (1.0 + 1e-5) + 1e-5 * (abs(cx) + abs(cy) + abs(cz))  # float32: not less


@njit(cache=True)
def _grid(S, size):
    """The faces in buckets of the cells of their centres (cells of four times the
    mean sphere radius): the first face of a bucket and the next of every face; the
    larger faces (radius over half a cell) in a list of their own; the cell size."""
    mean = 0.0
    for f in range(len(S)):
        mean += S[f, 3]
    h = 4.0 * mean / max(len(S), 1)
    h = h if h > 0.0 else 1.0
    head = np.full(size, -1, dtype=np.int32)  # faces: fewer than 2**31 (as the tables)
    after = np.full(len(S), -1, dtype=np.int32)
    mask = np.uint64(size - 1)
    n_big = 0
    for f in range(len(S)):
        if S[f, 3] > 0.5 * h:
            n_big += 1
            continue
        b = _bucket(np.int64(np.floor(S[f, 0] / h)), np.int64(np.floor(S[f, 1] / h)),
                    np.int64(np.floor(S[f, 2] / h)), mask)
        after[f] = head[b]
        head[b] = f
    big = np.zeros(n_big, dtype=np.int64)
    n_big = 0
    for f in range(len(S)):
        if S[f, 3] > 0.5 * h:
            big[n_big] = f
            n_big += 1
    return head, after, big, h


@njit(cache=True, inline="always")
def _test_pair(P, faces, S, in_zone, f, g, flags):
    """1 where f and g (g not a smaller zone face) share no vertex, their spheres
    meet and they pass through each other (then both flagged)."""
    if g == f or (in_zone[g] and g < f):
        return 0
    dx, dy, dz = S[g, 0] - S[f, 0], S[g, 1] - S[f, 1], S[g, 2] - S[f, 2]
    if dx * dx + dy * dy + dz * dz > (S[f, 3] + S[g, 3]) ** 2:
        return 0
    for a in range(3):
        for b in range(3):
            if faces[f, a] == faces[g, b]:
                return 0
    if not _through(P, faces, f, g):
        return 0
    flags[f] = 1
    flags[g] = 1
    return 1


@njit(cache=True, inline="always")
def _through(P, faces, f, g):
    """An edge of one of the faces f, g (which share no vertex) through the other."""
    for s, t in ((f, g), (g, f)):
        for k in range(3):
            if _pierces(P, faces[s, k], faces[s, (k + 1) % 3], faces[t, 0], faces[t, 1],
                        faces[t, 2]):
                return True
    return False


@njit(cache=True, parallel=True)
def zone_crossings(P, faces, zone, in_zone, flags):
    """
    Pairs of a face of ``zone`` (``in_zone``: its mask) and any face, sharing no
    vertex, that pass through each other (an edge of one through the inside of the
    other, either way); sets ``flags`` to 1 for both and returns their number. Every
    pair whose spheres meet is a candidate: the faces up to half a cell in radius
    from hashed cells as far as the zone face's sphere reaches, the larger ones from
    their own list. A pair of two zone faces counts once.
    """
    if len(zone) == 0:  # no copies: no grid to build
        return 0
    size = 1
    while size < len(faces):
        size *= 2
    S = np.zeros((len(faces), 4), dtype=np.float32)  # every face's sphere, grown a little
    _spheres(P, faces, S)
    head, after, big, h = _grid(S, size)
    mask = np.uint64(size - 1)
    count = np.zeros(len(zone), dtype=np.int64)
    for k in prange(len(zone)):
        f = zone[k]
        i0, j0, k0 = np.int64(np.floor(S[f, 0] / h)), np.int64(np.floor(S[f, 1] / h)), \
            np.int64(np.floor(S[f, 2] / h))
        m = np.int64(np.ceil((S[f, 3] + 0.5 * h) / h))  # 1 unless f is a large face
        n = 0
        for di in range(-m, m + 1):
            for dj in range(-m, m + 1):
                for dk in range(-m, m + 1):
                    g = np.int64(head[_bucket(i0 + di, j0 + dj, k0 + dk, mask)])
                    while g >= 0:
                        if (np.int64(np.floor(S[g, 0] / h)) == i0 + di
                                and np.int64(np.floor(S[g, 1] / h)) == j0 + dj
                                and np.int64(np.floor(S[g, 2] / h)) == k0 + dk):
                            n += _test_pair(P, faces, S, in_zone, f, g, flags)
                        g = np.int64(after[g])
        for g in big:
            n += _test_pair(P, faces, S, in_zone, f, g, flags)
        count[k] = n
    return count.sum()
