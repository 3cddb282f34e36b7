"""
Compiled check of faces kept apart (the second half of the region guard): pairs of
faces that share one vertex and pass through each other, star by star. The numpy
twin is ``apart_numpy.py``; both make the same decisions with the same arithmetic.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _cross
from .tolerances import CROSS_EPS

__all__ = ["star_crossings", "face_grid", "zone_crossings"]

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
def star_crossings(P, faces, vf_off, vf_faces, vertices, flags, disk, s_next, s_prev):
    """
    Pairs of faces around the vertices ``vertices`` that share only that vertex and
    pass through each other (the edge opposite it in one crosses the inside of the
    other); sets ``flags[f] = 1`` for both faces of each and returns their number.
    Where ``disk[v]``, the slots ``s_next, s_prev`` of v (its faces' other corners,
    turned alike) close into one fan, and a star that ``_embedded`` finds embedded
    has no such pair and is not tested pair by pair (the same decisions).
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
                        (piece + 1) * n // _PIECES, flags, buf[piece], ids[piece], disk,
                        s_next, s_prev)
    return count


@njit(cache=True, inline="always")
def _embedded(P, v, lo, hi, s_next, s_prev):
    """
    True if the fan of v's slots ``lo:hi`` (faces ``v, s_next[s], s_prev[s]``, turned
    alike, every neighbour once as a next and once as a prev corner) is embedded,
    seen along its area vector N: every face turns the way of N (``n . N > 0``), and
    the ray from v through the middle of the first face's sector lies in the sector
    of no other face (``a . w > 0 > b . w``, ``w = u x N``). The fan's cycles then
    wind once in all, so the faces' sectors do not overlap, and two faces that share
    only v meet only at v. Every test has a relative margin of ``CROSS_EPS``: near a
    tie it returns False, and the faces are tested pair by pair.
    """
    vx, vy, vz = P[v, 0], P[v, 1], P[v, 2]
    nx = ny = nz = 0.0
    for s in range(lo, hi):
        a, b = s_next[s], s_prev[s]
        cx, cy, cz = _cross(P[a, 0] - vx, P[a, 1] - vy, P[a, 2] - vz,
                            P[b, 0] - vx, P[b, 1] - vy, P[b, 2] - vz)
        nx, ny, nz = nx + cx, ny + cy, nz + cz
    a, b = s_next[lo], s_prev[lo]
    wx, wy, wz = _cross(P[a, 0] + P[b, 0] - 2.0 * vx, P[a, 1] + P[b, 1] - 2.0 * vy,
                        P[a, 2] + P[b, 2] - 2.0 * vz, nx, ny, nz)
    nn = nx * nx + ny * ny + nz * nz
    ww = wx * wx + wy * wy + wz * wz
    e2 = CROSS_EPS * CROSS_EPS
    inside = 0
    for s in range(lo, hi):
        a, b = s_next[s], s_prev[s]
        ax, ay, az = P[a, 0] - vx, P[a, 1] - vy, P[a, 2] - vz
        bx, by, bz = P[b, 0] - vx, P[b, 1] - vy, P[b, 2] - vz
        cx, cy, cz = _cross(ax, ay, az, bx, by, bz)
        o = cx * nx + cy * ny + cz * nz
        if not (o > 0.0 and o * o > e2 * (cx * cx + cy * cy + cz * cz) * nn):
            return False
        pa = ax * wx + ay * wy + az * wz
        pb = bx * wx + by * wy + bz * wz
        if (pa * pa <= e2 * (ax * ax + ay * ay + az * az) * ww
                or pb * pb <= e2 * (bx * bx + by * by + bz * bz) * ww):
            return False
        if pa > 0.0 and pb < 0.0:
            inside += 1
    return inside == 1


@njit(cache=True)
def _stars(P, faces, vf_off, vf_faces, vertices, k0, k1, flags, B, ix, disk, s_next, s_prev):
    """``star_crossings`` of the stars of ``vertices[k0:k1]``, with the blocks ``B``
    (coordinates) and ``ix`` (corners, face) for one star's faces."""
    count = 0
    for k in range(k0, k1):
        v = vertices[k]
        lo, hi = vf_off[v], vf_off[v + 1]
        if disk[v] and hi - lo >= 3 and _embedded(P, v, lo, hi, s_next, s_prev):
            continue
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
def _grown(P, faces, f):
    """Face f's bounding sphere (centre, radius), grown a little to hold as float32."""
    cx, cy, cz, r = _sphere(P, faces, f)
    return cx, cy, cz, r * (1.0 + 1e-5) + 1e-5 * (abs(cx) + abs(cy) + abs(cz))


@njit(cache=True, inline="always")
def _cell(x, lo, inv, n):
    """The cell of ``x`` along one axis of a grid of n cells of size ``1 / inv`` from
    lo, clipped to the grid (a face beyond it goes to its last cell, and so does a
    query: the grid's box needs to hold nothing)."""
    return min(max(np.int64(np.floor((x - lo) * inv)), 0), n - 1)


@njit(cache=True, parallel=True)
def _cells(P, faces, lo, inv, dims, cell, rmax):
    """Every face's cell (of its centre; ``dims`` cells along each axis from ``lo``)
    or, for a face over half a cell in radius (listed apart), the number of cells;
    the largest radius of the others, per piece, into ``rmax``."""
    n = len(faces)
    nx, ny, nz = dims[0], dims[1], dims[2]
    half = 0.5 / inv
    for piece in prange(_PIECES):
        top = 0.0
        for f in range(piece * n // _PIECES, (piece + 1) * n // _PIECES):
            cx, cy, cz, r = _grown(P, faces, f)
            if not r <= half:  # a large face (or one not finite)
                cell[f] = nx * ny * nz
            else:
                cell[f] = (_cell(cx, lo[0], inv, nx) * ny + _cell(cy, lo[1], inv, ny)) * nz \
                    + _cell(cz, lo[2], inv, nz)
                top = max(top, r)
        rmax[piece] = top


@njit(cache=True, parallel=True)
def _sorted_spheres(P, faces, ids, C):
    for k in prange(len(ids)):
        cx, cy, cz, r = _grown(P, faces, ids[k])
        C[k, 0], C[k, 1], C[k, 2], C[k, 3] = cx, cy, cz, r


@njit(cache=True)
def face_grid(P, faces):
    """
    The faces on two grids, for ``zone_crossings`` (valid while the faces stay where
    they are; the ones that move: its ``stale``): the faces up to half a cell in
    radius on one (``_level``), the larger ones on a grid of their own, of four
    times their mean radius, whose faces over half of its cell are listed (in
    ``start[cells]:``). One grid with a list of the large faces checked every
    zone face against each: on a real facies volume after a sweep, 2,890 faces
    stretched past half a cell against 386k zone faces took 1.2-1.9 s per check.
    """
    small = _level(P, faces)
    cells = small[5][0] * small[5][1] * small[5][2]
    large = small[0][small[1][cells]:small[1][cells + 1]].astype(np.int64)
    big = _level(P, faces[large])
    return small, (large[big[0]].astype(np.int32), big[1], big[2], big[3], big[4], big[5],
                   big[6])


@njit(cache=True)
def _level(P, faces):
    """
    The faces sorted by the cell of their centre on a grid (cells of four times the
    mean sphere radius of a sample of at most 16k faces, over the box of the
    sample's corners, made coarser where that would give more than four cells per
    face), the faces over half a cell in radius last: (their ids, the start of every
    cell's block (the large faces from ``start[cells]``), their spheres in that
    order (float32, grown a little), the grid's corner, inverse cell size and cells
    along each axis, the largest radius of the others). The cells along the last
    axis are one block.
    """
    n = len(faces)
    step = max(1, n // 16384)
    mean, m = 0.0, 0
    lo = np.zeros(3)
    hi = np.zeros(3)
    for f in range(0, n, step):
        r = _sphere(P, faces, f)[3]
        if not np.isfinite(r):
            continue
        for k in range(3):
            for c in range(3):
                x = P[faces[f, k], c]
                lo[c] = x if m == 0 and k == 0 else min(lo[c], x)
                hi[c] = x if m == 0 and k == 0 else max(hi[c], x)
        mean += r
        m += 1
    span = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    h = 4.0 * mean / max(m, 1)
    if not h > 1e-12 * span:
        h = max(span, 1.0)
    dims = np.zeros(3, dtype=np.int64)
    limit = min(4 * n + 64, 2 ** 30)  # cells: ids of 32 bits
    while True:
        for c in range(3):
            dims[c] = np.int64((hi[c] - lo[c]) / h) + 1
        if dims[0] * dims[1] * dims[2] <= limit:
            break
        h *= 1.25
    cells = dims[0] * dims[1] * dims[2]
    cell = np.zeros(n, dtype=np.int32)  # faces: fewer than 2**31 (as the tables)
    rmax = np.zeros(_PIECES)
    _cells(P, faces, lo, 1.0 / h, dims, cell, rmax)
    start = np.zeros(cells + 2, dtype=np.int32)
    for f in range(n):
        start[cell[f] + 1] += 1
    for b in range(cells + 1):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    ids = np.zeros(n, dtype=np.int32)
    for f in range(n):
        b = cell[f]
        ids[fill[b]] = f
        fill[b] += 1
    C = np.zeros((n, 4), dtype=np.float32)
    _sorted_spheres(P, faces, ids, C)
    return ids, start, C, lo, 1.0 / h, dims, rmax.max()


@njit(cache=True, inline="always")
def _meet(C, k, fx, fy, fz, fr):
    """Does the sphere ``C[k]`` meet the sphere ``fx, fy, fz, fr``?"""
    dx, dy, dz = C[k, 0] - fx, C[k, 1] - fy, C[k, 2] - fz
    return dx * dx + dy * dy + dz * dz <= (fr + C[k, 3]) ** 2


@njit(cache=True)
def _test_pair(P, faces, in_zone, f, g, flags):
    """1 where f and g (whose spheres meet; g not a smaller zone face) share no
    vertex and pass through each other (then both flagged). Not inlined: the loops
    over the candidates stay small."""
    if g == f or (in_zone[g] and g < f):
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
def _one_side(P, faces, s, t):
    """The corners of face t strictly on one side of the plane of face s
    (``n = (b - a) x (c - a)``, ``n . (x - a)``, the same in the twin): then no edge
    of either passes through the other."""
    a, b, c = faces[s, 0], faces[s, 1], faces[s, 2]
    ax, ay, az = P[a, 0], P[a, 1], P[a, 2]
    nx, ny, nz = _cross(P[b, 0] - ax, P[b, 1] - ay, P[b, 2] - az,
                        P[c, 0] - ax, P[c, 1] - ay, P[c, 2] - az)
    above = below = 0
    for k in range(3):
        x = faces[t, k]
        d = (P[x, 0] - ax) * nx + (P[x, 1] - ay) * ny + (P[x, 2] - az) * nz
        above += d > 0.0
        below += d < 0.0
    return above == 3 or below == 3


@njit(cache=True, inline="always")
def _through(P, faces, f, g):
    """An edge of one of the faces f, g (which share no vertex) through the other;
    the planes first (``_one_side``: an edge of g through f needs corners of g on
    both sides of f's plane, and an edge of f through g a point of g on it)."""
    if _one_side(P, faces, f, g) or _one_side(P, faces, g, f):
        return False
    for s, t in ((f, g), (g, f)):
        for k in range(3):
            if _pierces(P, faces[s, k], faces[s, (k + 1) % 3], faces[t, 0], faces[t, 1],
                        faces[t, 2]):
                return True
    return False


@njit(cache=True, parallel=True)
def zone_crossings(P, faces, zone, in_zone, flags, grid, stale):
    """
    Pairs of a face of ``zone`` (``in_zone``: its mask) and any face, sharing no
    vertex, that pass through each other (an edge of one through the inside of the
    other, either way); sets ``flags`` to 1 for both and returns their number.
    ``grid`` is ``face_grid`` of the faces where they were; ``stale`` marks the
    faces moved since, which get a grid of their own here. Every pair whose spheres
    meet is a candidate: on each level, the faces up to half a cell in radius from
    the cells that the zone face's sphere, grown by the largest of their radii,
    reaches; the faces over half a cell of the second level from their list. A
    pair of two zone faces counts once.
    """
    if len(zone) == 0:
        return 0
    moved = np.flatnonzero(stale)
    own = face_grid(P, faces[moved])
    # the grids: the faces where they were (both levels; the large ones of the
    # first are the second's), and the moved faces' own, their ids mapped back
    a, b = grid[0], grid[1]
    c, d = own[0], own[1]
    cids, dids = moved[c[0]], moved[d[0]]
    count = np.zeros(_PIECES, dtype=np.int64)
    nz = len(zone)
    for piece in prange(_PIECES):
        q0, q1 = piece * nz // _PIECES, (piece + 1) * nz // _PIECES
        n = _zone_piece(P, faces, zone, in_zone, flags, a[0], a[1], a[2], a[3], a[4], a[5],
                        a[6], stale, True, False, q0, q1)
        n += _zone_piece(P, faces, zone, in_zone, flags, b[0], b[1], b[2], b[3], b[4], b[5],
                         b[6], stale, True, True, q0, q1)
        n += _zone_piece(P, faces, zone, in_zone, flags, cids, c[1], c[2], c[3], c[4], c[5],
                         c[6], stale, False, False, q0, q1)
        n += _zone_piece(P, faces, zone, in_zone, flags, dids, d[1], d[2], d[3], d[4], d[5],
                         d[6], stale, False, True, q0, q1)
        count[piece] = n
    return count.sum()


@njit(cache=True)
def _zone_piece(P, faces, zone, in_zone, flags, ids, start, C, lo, inv, dims, rsmall, stale,
                fresh, listed, q0, q1):
    """``zone_crossings`` of the zone faces ``zone[q0:q1]`` on one level of
    ``face_grid`` (with ``fresh``, only its faces not ``stale``; with ``listed``,
    its large faces too: those of the first level are the second's)."""
    if len(ids) == 0:
        return 0
    nx, ny, nz = dims[0], dims[1], dims[2]
    big = nx * ny * nz
    n = 0
    for q in range(q0, q1):
        f = zone[q]
        fx, fy, fz, fr = _grown(P, faces, f)
        fx, fy, fz, fr = np.float32(fx), np.float32(fy), np.float32(fz), np.float32(fr)
        reach = fr + rsmall
        i0, i1 = _cell(fx - reach, lo[0], inv, nx), _cell(fx + reach, lo[0], inv, nx)
        j0, j1 = _cell(fy - reach, lo[1], inv, ny), _cell(fy + reach, lo[1], inv, ny)
        k0, k1 = _cell(fz - reach, lo[2], inv, nz), _cell(fz + reach, lo[2], inv, nz)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                row = (i * ny + j) * nz
                for k in range(start[row + k0], start[row + k1 + 1]):
                    if _meet(C, k, fx, fy, fz, fr):
                        g = np.int64(ids[k])
                        if not (fresh and stale[g]):
                            n += _test_pair(P, faces, in_zone, f, g, flags)
        for k in range(start[big], start[big + 1] if listed else start[big]):
            if _meet(C, k, fx, fy, fz, fr):
                g = np.int64(ids[k])
                if not (fresh and stale[g]):
                    n += _test_pair(P, faces, in_zone, f, g, flags)
    return n
