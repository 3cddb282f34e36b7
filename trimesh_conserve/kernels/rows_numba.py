"""
The constraint rows of the multi-region operations (``regions_numba.py``) and their
small solves, compiled; the numpy twin is ``rows_numpy.py``.

The rows of an operation are unit vectors (the ``N_R`` of its regions, then its box
planes), taken in label order then box order, and orthonormalised one by one
(modified Gram-Schmidt, the right-hand sides carried along): a row whose remainder
is no longer than ``rtol`` depends on the rows before it and is dropped. The rank is
the number of rows kept. Moves and shifts are then built from the kept rows as they
are, by cross products, which are accurate in every component (also for nearly
parallel rows, as very anisotropic voxels give); every row, kept or not, is checked
afterwards. Nothing is allocated per operation: a batch is cut into ``_CHUNKS``
contiguous pieces run in parallel, each working in its own rows of a scratch array.

Labels are indices ``0 .. L - 1`` of the real regions and ``L`` for ``outside``;
``vr_off, vr_lab`` list every vertex's real regions in increasing order.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _area, _cross, _face_edges
from .tolerances import KMAX, REF_SCALE, TINY

__all__ = ["region_ranks", "sheet_references", "turned_references", "face_cones",
           "turned_slots", "sheet_slots", "sheet_dihedral", "open_edges", "coincident"]

#: scratch rows per piece: the rows of both ends of an edge, then its merged rows
#: (regions and six box rows), then three kept rows as they are and four orthonormal
#: rows
_ROWS = 4 * KMAX + 13
#: pieces of a batch run in parallel (each with its scratch rows): more than the
#: threads of any machine, so that they share the work evenly
_CHUNKS = 256
#: the slot code of ``outside`` (``turned_slots``)
_NONE = 255


@njit(cache=True, inline="always")
def _piece(lo, hi, c):
    """The operations ``[start, stop)`` of piece c of the batch ``[lo, hi)``."""
    n = hi - lo
    return lo + (n * c) // _CHUNKS, lo + (n * (c + 1)) // _CHUNKS


@njit(cache=True, inline="always")
def _normals(P, v, vf_off, s_next, s_prev, codes, vr_off, S, base):
    """
    ``N_R`` of v's regions into rows ``base + k`` of S (k: the region's place among
    v's regions; columns 0-2) with the summed ``|A_f|`` of their faces (column 6);
    columns 3-5 and 7 set to zero. From the turned slots: every slot adds its turned
    area vector to the row of its turned back and takes it from that of its front
    (``codes``, ``_NONE`` for ``outside``). Returns the number of regions and the
    summed lengths of all of v's face area vectors.
    """
    count = vr_off[v + 1] - vr_off[v]
    for k in range(count):
        for c in range(8):
            S[base + k, c] = 0.0
    px, py, pz = P[v, 0], P[v, 1], P[v, 2]
    asum = 0.0
    for s in range(vf_off[v], vf_off[v + 1]):
        a, b = s_next[s], s_prev[s]
        ax, ay, az = _cross(P[a, 0] - px, P[a, 1] - py, P[a, 2] - pz,
                            P[b, 0] - px, P[b, 1] - py, P[b, 2] - pz)
        alen = np.sqrt(ax * ax + ay * ay + az * az)
        asum += alen
        kf, kb = codes[s, 0], codes[s, 1]
        if kb != _NONE:
            k = base + kb
            S[k, 0] += ax
            S[k, 1] += ay
            S[k, 2] += az
            S[k, 6] += alen
        if kf != _NONE:
            k = base + kf
            S[k, 0] -= ax
            S[k, 1] -= ay
            S[k, 2] -= az
            S[k, 6] += alen
    return count, asum


@njit(cache=True, inline="always")
def _orthonormalise(Q, q0, r, cx, cy, cz, g, rtol):
    """
    Remove from the row ``(c, g)`` its parts along the r orthonormal rows
    ``Q[q0:q0 + r]`` (modified Gram-Schmidt, the right-hand side carried along);
    keep the remainder as row r when it is longer than ``rtol``. Returns the new r.
    """
    for m in range(q0, q0 + r):
        p = cx * Q[m, 0] + cy * Q[m, 1] + cz * Q[m, 2]
        cx -= p * Q[m, 0]
        cy -= p * Q[m, 1]
        cz -= p * Q[m, 2]
        g -= p * Q[m, 3]
    nc = np.sqrt(cx * cx + cy * cy + cz * cz)
    if nc > rtol and r < 3:
        Q[q0 + r, 0] = cx / nc
        Q[q0 + r, 1] = cy / nc
        Q[q0 + r, 2] = cz / nc
        Q[q0 + r, 3] = g / nc
        return r + 1
    if nc > rtol:
        return r + 1  # a fourth independent row: round-off can give no more
    return r


@njit(cache=True)
def _vertex_rows(P, v, vf_off, s_next, s_prev, codes, box, vr_off, S, rtol):
    """
    Vertex v's unit constraint rows in S (regions in label order, a row that is
    round-off of its terms set to zero; columns 0-2), their orthonormal basis in
    rows ``_ROWS - 4 ..`` of S and the rows it kept, as they are, in rows
    ``_ROWS - 7 ..``. Returns (number of region rows, rank), rank -1 when v has more
    regions than the scratch holds.
    """
    q0 = _ROWS - 4
    if vr_off[v + 1] - vr_off[v] > KMAX:
        return 0, -1
    count, asum = _normals(P, v, vf_off, s_next, s_prev, codes, vr_off, S, 0)
    r = 0
    k0 = _ROWS - 7
    for k in range(count):
        nk = np.sqrt(S[k, 0] ** 2 + S[k, 1] ** 2 + S[k, 2] ** 2)
        if nk > TINY * asum:
            S[k, 0] /= nk
            S[k, 1] /= nk
            S[k, 2] /= nk
            before = r
            r = _orthonormalise(S, q0, r, S[k, 0], S[k, 1], S[k, 2], 0.0, rtol)
            if r > before and before < 3:  # keep the row itself too
                S[k0 + before, 0], S[k0 + before, 1] = S[k, 0], S[k, 1]
                S[k0 + before, 2] = S[k, 2]
        else:
            S[k, 0] = S[k, 1] = S[k, 2] = 0.0
    for a in range(3):
        if box[v, a]:
            ex, ey, ez = 1.0 if a == 0 else 0.0, 1.0 if a == 1 else 0.0, 1.0 if a == 2 else 0.0
            before = r
            r = _orthonormalise(S, q0, r, ex, ey, ez, 0.0, rtol)
            if r > before and before < 3:
                S[k0 + before, 0], S[k0 + before, 1], S[k0 + before, 2] = ex, ey, ez
    return count, r


@njit(cache=True, parallel=True)
def region_ranks(P, faces, ridx, L, vf_off, vf_faces, s_next, s_prev, codes, box, vr_off,
                 vr_lab, rtol, rank):
    """The numerical rank of every vertex's constraints (``rank``, written; 3 for a
    vertex with more regions than the kernels hold), from the turned slots."""
    scratch = np.zeros((_CHUNKS, _ROWS, 8))
    for c in prange(_CHUNKS):
        start, stop = _piece(0, len(P), c)
        for v in range(start, stop):
            _, r = _vertex_rows(P, v, vf_off, s_next, s_prev, codes, box, vr_off,
                                scratch[c], rtol)
            rank[v] = 3 if r < 0 else min(r, 3)


@njit(cache=True, parallel=True)
def sheet_references(P, faces, ridx, vf_off, vf_faces, out):
    """
    The guard's reference of every face (``out``, unit, written): the sum over its
    three corners of their ring area vectors within its sheet, the faces there of
    its label pair, each turned to its orientation (every face's area vector taken
    once, as the numpy twin: each is read by the nine or so faces around it, and the
    same values in the same order as taken where read). A local orientation of the
    sheet that a single folded face does not spoil, as the single surfaces take;
    zero where the sum vanishes.
    """
    A = np.zeros((len(faces), 3))
    for f in prange(len(faces)):
        A[f, 0], A[f, 1], A[f, 2] = _area(P, faces, f)
    for f in prange(len(faces)):
        a, b = ridx[f, 0], ridx[f, 1]
        rx = ry = rz = 0.0
        for c in range(3):
            v = faces[f, c]
            for s in range(vf_off[v], vf_off[v + 1]):
                g = vf_faces[s]
                if ridx[g, 0] == a and ridx[g, 1] == b:
                    rx += A[g, 0]
                    ry += A[g, 1]
                    rz += A[g, 2]
                elif ridx[g, 0] == b and ridx[g, 1] == a:
                    rx -= A[g, 0]
                    ry -= A[g, 1]
                    rz -= A[g, 2]
        r = np.sqrt(rx * rx + ry * ry + rz * rz)
        if r > 0.0:
            out[f, 0] = rx / r
            out[f, 1] = ry / r
            out[f, 2] = rz / r
        else:
            out[f, 0] = out[f, 1] = out[f, 2] = 0.0


@njit(cache=True, parallel=True)
def turned_references(face_ref, vf_faces, codes, out):
    """The reference of every vertex-face slot's face (``sheet_references``), turned
    as the slot turns the face (negated where ``codes[s, 2]``), in the fixed point of
    ``REF_SCALE`` (``out``, (3F, 3) int16, written): the guard reads it slot by slot,
    in the order of the slots."""
    for s in prange(len(vf_faces)):
        f = vf_faces[s]
        sign = -REF_SCALE if codes[s, 2] else REF_SCALE
        for k in range(3):
            out[s, k] = np.int16(np.rint(sign * face_ref[f, k]))


@njit(cache=True)
def open_edges(faces, regions, edge, bad):
    """
    Edges where some region's half-edges do not cancel (``bad``, (e,) bool, written;
    ``edge``: the edge of every half-edge 3 f + k): two checksums per edge, the
    signed sums of two 30-bit hashes of the labels, as the numpy twin (exact in
    int64 here, in float64 there).
    """
    s1 = np.zeros(len(bad), dtype=np.int64)
    s2 = np.zeros(len(bad), dtype=np.int64)
    for f in range(len(faces)):
        h1 = (regions[f, 1] * 2654435761) % (1 << 30) - (regions[f, 0] * 2654435761) % (1 << 30)
        h2 = (regions[f, 1] * 40503) % (1 << 30) - (regions[f, 0] * 40503) % (1 << 30)
        for k in range(3):
            e = edge[3 * f + k]
            if faces[f, k] < faces[f, (k + 1) % 3]:
                s1[e] += h1
                s2[e] += h2
            else:
                s1[e] -= h1
                s2[e] -= h2
    for e in range(len(bad)):
        bad[e] = s1[e] != 0 or s2[e] != 0


@njit(cache=True, inline="always")
def _mix(h):
    # the 64-bit finaliser of MurmurHash3: every bit of h reaches the low bits (the
    # low mantissa bits of coordinates on a grid are all zero)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xC4CEB9FE1A85EC53)
    h ^= h >> np.uint64(33)
    return h


#: points per bucket of ``_same_bits``, about: the bucket's table (two int64 slots
#: per point) stays in the cache
_BUCKET = 1 << 12


@njit(cache=True, parallel=True)
def _hash_all(bits, h):
    for i in prange(len(bits)):
        h[i] = _mix(_mix(_mix(bits[i, 0]) ^ bits[i, 1]) ^ bits[i, 2])


@njit(cache=True, parallel=True)
def _same_bits(bits, out):
    """
    ``out[i] = True`` where the bits of point i equal another point's. The points
    are split into buckets by the high bits of their hash (a counting sort), and
    each bucket is an open-addressing table of its own, keyed by the low bits,
    buckets in parallel. One table over every point read it at random: at 256³
    (3M points, a 64 MiB table) that took 0.4-0.5 s, most of it in cache misses.
    """
    n = len(bits)
    h = np.zeros(n, dtype=np.uint64)
    _hash_all(bits, h)
    shift = 64
    buckets = 1
    while buckets * _BUCKET < n:
        buckets *= 2
        shift -= 1
    start = np.zeros(buckets + 1, dtype=np.int64)
    for i in range(n):
        b = np.int64(h[i] >> np.uint64(shift)) if shift < 64 else 0
        start[b + 1] += 1
    for b in range(buckets):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    ids = np.zeros(n, dtype=np.int64)
    for i in range(n):
        b = np.int64(h[i] >> np.uint64(shift)) if shift < 64 else 0
        ids[fill[b]] = i
        fill[b] += 1
    for b in prange(buckets):
        lo, hi = start[b], start[b + 1]
        size = 1
        while size < 2 * (hi - lo):
            size *= 2
        table = np.full(size, -1, dtype=np.int64)
        mask = np.uint64(size - 1)
        for k in range(lo, hi):
            i = ids[k]
            slot = np.int64(h[i] & mask)
            while True:
                j = table[slot]
                if j < 0:
                    table[slot] = i
                    break
                if (bits[j, 0] == bits[i, 0] and bits[j, 1] == bits[i, 1]
                        and bits[j, 2] == bits[i, 2]):
                    out[i] = True
                    out[j] = True
                    break
                slot = (slot + 1) & (size - 1)


def coincident(P, out):
    """Vertices at exactly the position of another vertex (``out``, (n,) bool, set
    where so), by a hash table of their coordinates' bits (-0.0 taken as 0.0)."""
    bits = np.ascontiguousarray(np.asarray(P, dtype=np.float64) + 0.0).view(np.uint64)
    _same_bits(bits, out)


@njit(cache=True, parallel=True)
def face_cones(P, faces, out):
    """Six times the signed volume of every face's cone from the origin (``out``)."""
    for f in prange(len(faces)):
        ux, uy, uz, vx, vy, vz = _face_edges(P, faces, f)
        cx, cy, cz = _cross(ux, uy, uz, vx, vy, vz)
        a = faces[f, 0]
        out[f] = P[a, 0] * cx + P[a, 1] * cy + P[a, 2] * cz


@njit(cache=True, parallel=True)
def turned_slots(faces, ridx, vf_off, vf_faces, corner, vr_off, vr_lab, s_next, s_prev,
                 codes):
    """
    The turned slots of every vertex (``s_next``, ``s_prev``: the other corners of
    each slot's face, turned so that the vertex's smallest region is its back) and
    the places of the turned front and back among the vertex's regions (``codes``
    (3F, 3) uint8: front, back, ``_NONE`` for ``outside``, then 1 where the face is
    turned). All outputs written.
    """
    n = len(vf_off) - 1
    for v in prange(n):
        r0, r1 = vr_off[v], vr_off[v + 1]
        lo = vr_lab[r0] if r1 > r0 else -1
        for s in range(vf_off[v], vf_off[v + 1]):
            f = vf_faces[s]
            p = corner[s] % 3
            a = faces[f, (p + 1) % 3]
            b = faces[f, (p + 2) % 3]
            front, back = ridx[f, 0], ridx[f, 1]
            if back != lo:
                a, b = b, a
                front, back = back, front
            s_next[s] = a
            s_prev[s] = b
            codes[s, 2] = 1 if a != faces[f, (p + 1) % 3] else 0
            codes[s, 0] = codes[s, 1] = _NONE
            for k in range(r0, r1):
                if k - r0 < _NONE:
                    if vr_lab[k] == front:
                        codes[s, 0] = k - r0
                    if vr_lab[k] == back:
                        codes[s, 1] = k - r0


@njit(cache=True, parallel=True)
def sheet_slots(vf_off, vf_faces, corner, candidate, halfedge_edge, edges, s_next, s_prev,
                codes, sheet, wings):
    """
    Which candidates are sheet vertices (``sheet``: every neighbour once as a next
    and once as a prev corner of its turned slots) and the wings of their edges
    (``wings``; see ``RegionGeometry._sheet_tables``). ``sheet`` written, ``wings``
    only where a sheet vertex has an edge.
    """
    n = len(vf_off) - 1
    for v in prange(n):
        ok = candidate[v]
        if ok:
            for s in range(vf_off[v], vf_off[v + 1]):
                x = s_next[s]
                as_next = 0
                as_prev = 0
                for s2 in range(vf_off[v], vf_off[v + 1]):
                    if s_next[s2] == x:
                        as_next += 1
                    if s_prev[s2] == x:
                        as_prev += 1
                if as_next != 1 or as_prev != 1:
                    ok = False
                    break
        sheet[v] = ok
    for v in prange(n):
        if not sheet[v]:
            continue
        for s in range(vf_off[v], vf_off[v + 1]):
            f = vf_faces[s]
            p = corner[s] % 3
            k = (p + 2) % 3 if codes[s, 2] else p  # the half-edge v -> s_next
            e = halfedge_edge[3 * f + k]
            wings[e, 0 if edges[e, 0] == v else 1] = s_prev[s]


@njit(cache=True, inline="always")
def _unit(P, faces, f):
    ax, ay, az = _area(P, faces, f)
    n = np.sqrt(ax * ax + ay * ay + az * az)
    if n > 0.0:
        return ax / n, ay / n, az / n
    return ax, ay, az


@njit(cache=True, parallel=True)
def sheet_dihedral(P, faces, f0, f1, sign):
    """Mean angle in degrees between the normals of the face pairs ``(f0[k], f1[k])``,
    the second turned by ``sign[k]``; a face of no area counts as 90 degrees."""
    total = 0.0
    for k in prange(len(f0)):
        ax, ay, az = _unit(P, faces, f0[k])
        bx, by, bz = _unit(P, faces, f1[k])
        c = sign[k] * (ax * bx + ay * by + az * bz)
        total += np.arccos(min(max(c, -1.0), 1.0))
    return np.degrees(total / len(f0)) if len(f0) else 0.0


@njit(cache=True)
def _edge_terms(P, i, j, vf_off, s_next, s_prev, codes, vr_off, S):
    """
    ``N_R(x1)`` (rows ``0 ..`` of S) and ``N_R(x2)`` (rows ``KMAX ..``) of edge (i, j),
    and ``w_R`` with the summed ``|y_f|`` of its terms (columns 3-5 and 7 of x1's
    rows): the regions of the faces holding both ends are regions of both. The
    turned slot of x1 with x2 as next runs x1 -> x2 -> y (sign +1 for its back),
    the one with x2 as prev the other way.
    """
    ci, _ = _normals(P, i, vf_off, s_next, s_prev, codes, vr_off, S, 0)
    cj, _ = _normals(P, j, vf_off, s_next, s_prev, codes, vr_off, S, KMAX)
    for s in range(vf_off[i], vf_off[i + 1]):
        if s_next[s] == j:
            y, sf = s_prev[s], 1.0
        elif s_prev[s] == j:
            y, sf = s_next[s], -1.0
        else:
            continue
        yx, yy, yz = P[y, 0], P[y, 1], P[y, 2]
        ylen = np.sqrt(yx * yx + yy * yy + yz * yz)
        for side in range(2):
            k = codes[s, side]
            if k == _NONE:
                continue
            sign = sf if side == 1 else -sf
            S[k, 3] += sign * yx
            S[k, 4] += sign * yy
            S[k, 5] += sign * yz
            S[k, 7] += ylen
    return ci, cj
