"""
Compiled construction of the arrays of a SurfaceTable and of the tables of an
interface mesh with regions (one pass of counting sorts and per-vertex lists).
``tables_numpy.py`` builds the same arrays by vectorised sorting and names any
problem it finds.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _area

__all__ = ["build_surface_tables", "build_region_tables", "edge_reach", "edge_classes",
           "box_planes"]


@njit(cache=True)
def _sorted_unique(buf, k):
    """Sort buf[:k] in place (insertion sort, short lists) and return the unique count."""
    for a in range(1, k):
        x = buf[a]
        b = a - 1
        while b >= 0 and buf[b] > x:
            buf[b + 1] = buf[b]
            b -= 1
        buf[b + 1] = x
    u = 0
    for a in range(k):
        if a == 0 or buf[a] != buf[u - 1]:
            buf[u] = buf[a]
            u += 1
    return u


@njit(cache=True)
def _find(arr, lo, hi, x):
    """
    Position of x in the sorted arr[lo:hi] (binary search). x must be present: for
    an absent x this is where it would be inserted, not -1.
    """
    while lo < hi:
        mid = (lo + hi) // 2
        if arr[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _slot_table(faces, n):
    """Vertex -> face slots by a counting sort (every vertex's slots in face order):
    offsets, faces, corners ``3 f + k``, and the most slots of one vertex."""
    m = faces.shape[0]
    it = faces.dtype
    vf_off = np.zeros(n + 1, dtype=it)
    for f in range(m):
        for k in range(3):
            vf_off[faces[f, k] + 1] += 1
    maxslots = 0
    for i in range(n):
        maxslots = max(maxslots, vf_off[i + 1])
        vf_off[i + 1] += vf_off[i]
    pos = vf_off[:-1].copy()
    vf_faces = np.zeros(3 * m, dtype=it)
    corner = np.zeros(3 * m, dtype=it)
    for f in range(m):
        for k in range(3):
            v = faces[f, k]
            vf_faces[pos[v]] = f
            corner[pos[v]] = 3 * f + k
            pos[v] += 1
    return vf_off, vf_faces, corner, maxslots


@njit(cache=True)
def _unique_edges(vv_off, vv_idx):
    """The edges ``(i, j)``, ``i < j``, in increasing order, from the ascending
    neighbour lists, and the edge of every slot ``i -> j`` with ``j > i`` (-1 in the
    others)."""
    n = len(vv_off) - 1
    edges = np.zeros((vv_off[n] // 2, 2), dtype=vv_idx.dtype)
    vv_edge = np.full(vv_off[n], -1, dtype=vv_idx.dtype)
    e = 0
    for i in range(n):
        for s in range(vv_off[i], vv_off[i + 1]):
            j = vv_idx[s]
            if j > i:
                edges[e, 0] = i
                edges[e, 1] = j
                vv_edge[s] = e
                e += 1
    return edges, vv_edge


@njit(cache=True)
def build_surface_tables(faces, n, pin=False):
    """
    The arrays of a SurfaceTable in one compiled pass (counting sorts and per-vertex
    lists), equal to the numpy construction. ``status`` is 0 when the surface is a
    consistently wound manifold, 1 when an edge has more than two faces, 2 when two
    faces traverse an edge in the same direction; with ``pin`` neither is a problem
    (edges with more than two faces get twins, wings and faces -1, and the table holds
    the vertices of both kinds fixed).
    """
    m = faces.shape[0]
    it = faces.dtype
    vf_off, vf_faces, corner, maxslots = _slot_table(faces, n)
    vf_next = np.zeros(3 * m, dtype=it)
    vf_prev = np.zeros(3 * m, dtype=it)
    for s in range(3 * m):
        f, k = vf_faces[s], corner[s] % 3
        vf_next[s] = faces[f, (k + 1) % 3]
        vf_prev[s] = faces[f, (k + 2) % 3]
    buf = np.zeros(2 * maxslots + 1, dtype=it)
    vv_off = np.zeros(n + 1, dtype=it)
    for i in range(n):
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            buf[k] = vf_next[s]
            buf[k + 1] = vf_prev[s]
            k += 2
        vv_off[i + 1] = vv_off[i] + _sorted_unique(buf, k)
    vv_idx = np.zeros(vv_off[n], dtype=it)
    for i in range(n):
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            buf[k] = vf_next[s]
            buf[k + 1] = vf_prev[s]
            k += 2
        u = _sorted_unique(buf, k)
        for a in range(u):
            vv_idx[vv_off[i] + a] = buf[a]
    n_edges = vv_off[n] // 2
    edges, vv_edge = _unique_edges(vv_off, vv_idx)
    for i in range(n):
        for s in range(vv_off[i], vv_off[i + 1]):
            j = vv_idx[s]
            if j < i:
                vv_edge[s] = vv_edge[_find(vv_idx, vv_off[j], vv_off[j + 1], i)]
    halfedge_edge = np.zeros(3 * m, dtype=it)
    count = np.zeros(n_edges, dtype=np.int64)
    forward = np.zeros(n_edges, dtype=np.int64)
    first = np.full(n_edges, -1, dtype=np.int64)
    twin = np.full(3 * m, -1, dtype=it)
    wings = np.full((n_edges, 2), -1, dtype=it)
    edge_faces = np.full((n_edges, 2), -1, dtype=it)
    for f in range(m):
        for k in range(3):
            a = faces[f, k]
            b = faces[f, (k + 1) % 3]
            h = 3 * f + k
            eid = vv_edge[_find(vv_idx, vv_off[a], vv_off[a + 1], b)]
            halfedge_edge[h] = eid
            count[eid] += 1
            slot = 0 if a < b else 1
            forward[eid] += 1 - slot
            wings[eid, slot] = faces[f, (k + 2) % 3]
            edge_faces[eid, slot] = f
            if first[eid] < 0:
                first[eid] = h
            else:
                twin[h] = first[eid]
                twin[first[eid]] = h
    status = 0
    nonmanifold = False
    for eid in range(n_edges):
        if count[eid] > 2:
            nonmanifold = True
            wings[eid, 0] = -1
            wings[eid, 1] = -1
            edge_faces[eid, 0] = -1
            edge_faces[eid, 1] = -1
        elif count[eid] == 2 and forward[eid] != 1 and status == 0 and not pin:
            status = 2
    if nonmanifold and status == 0 and not pin:
        status = 1
    if nonmanifold:
        # twins only on manifold edges
        for h in range(3 * m):
            if count[halfedge_edge[h]] > 2:
                twin[h] = -1
    return (status, vf_off, vf_faces, vf_next, vf_prev, vv_off, vv_idx, edges,
            halfedge_edge, twin, wings, edge_faces, count)


#: vertex pieces of the per-vertex lists, run in parallel (each with its own buffer)
_PIECES = 64


@njit(cache=True, inline="always")
def _keep(buf, k, off, lists, i, fill):
    """The distinct values of ``buf[:k]`` (sorted) as vertex i's list: their count into
    ``off[i + 1]``, or with ``fill`` the values into ``lists`` from ``off[i]``."""
    u = _sorted_unique(buf, k)
    if fill:
        for a in range(u):
            lists[off[i] + a] = buf[a]
    else:
        off[i + 1] = u


@njit(cache=True)
def _vertex_lists(faces, ridx, n_labels, vf_off, vf_faces, corner, buf, lo, hi, vv_off, vv_idx,
                  vr_off, vr_lab, fill):
    """The neighbours (ascending) and real regions (ascending, without the index
    ``n_labels`` of ``outside``) of the vertices ``lo .. hi - 1``: their counts into
    the offsets' next slots, or with ``fill`` the lists themselves."""
    for i in range(lo, hi):
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            f, c = vf_faces[s], corner[s] % 3
            buf[k] = faces[f, (c + 1) % 3]
            buf[k + 1] = faces[f, (c + 2) % 3]
            k += 2
        _keep(buf, k, vv_off, vv_idx, i, fill)
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            f = vf_faces[s]
            for c in range(2):
                if ridx[f, c] != n_labels:
                    buf[k] = ridx[f, c]
                    k += 1
        _keep(buf, k, vr_off, vr_lab, i, fill)


@njit(cache=True, parallel=True)
def _region_lists(faces, ridx, n_labels, vf_off, vf_faces, corner, buf, vv_off, vv_idx, vr_off,
                  vr_lab, fill):
    """:func:`_vertex_lists` over every vertex, in ``len(buf)`` pieces in parallel."""
    n = len(vf_off) - 1
    pieces = buf.shape[0]
    step = (n + pieces - 1) // pieces
    for p in prange(pieces):
        _vertex_lists(faces, ridx, n_labels, vf_off, vf_faces, corner, buf[p], p * step,
                      min(n, (p + 1) * step), vv_off, vv_idx, vr_off, vr_lab, fill)


@njit(cache=True, parallel=True)
def _halfedge_edges(faces, vv_off, vv_idx, vv_edge, halfedge_edge):
    """The edge of every half-edge ``3 f + k``."""
    for f in prange(faces.shape[0]):
        for k in range(3):
            a = faces[f, k]
            b = faces[f, (k + 1) % 3]
            lo, hi = min(a, b), max(a, b)
            halfedge_edge[3 * f + k] = vv_edge[_find(vv_idx, vv_off[lo], vv_off[lo + 1], hi)]


@njit(cache=True)
def build_region_tables(faces, ridx, n, n_labels):
    """
    The tables of an interface mesh with regions in one compiled pass (counting
    sorts and per-vertex lists), equal to the numpy construction: vertex -> face
    slots and their corners ``3 f + k``, the unique edges (ascending ``(lo, hi)``),
    the edge of every half-edge and the faces around every edge, vertex ->
    neighbours (ascending) and vertex -> real regions (label indices ascending,
    ``n_labels`` being ``outside``'s index and left out).
    """
    m = faces.shape[0]
    it = faces.dtype
    vf_off, vf_faces, corner, maxslots = _slot_table(faces, n)
    buf = np.zeros((_PIECES, 2 * maxslots + 1), dtype=it)
    vv_off = np.zeros(n + 1, dtype=it)
    vr_off = np.zeros(n + 1, dtype=np.int64)
    vv_idx = np.zeros(0, dtype=it)
    vr_lab = np.zeros(0, dtype=np.int32)
    _region_lists(faces, ridx, n_labels, vf_off, vf_faces, corner, buf, vv_off, vv_idx, vr_off,
                  vr_lab, False)
    for i in range(n):
        vv_off[i + 1] += vv_off[i]
        vr_off[i + 1] += vr_off[i]
    vv_idx = np.zeros(vv_off[n], dtype=it)
    vr_lab = np.zeros(vr_off[n], dtype=np.int32)
    _region_lists(faces, ridx, n_labels, vf_off, vf_faces, corner, buf, vv_off, vv_idx, vr_off,
                  vr_lab, True)
    n_edges = vv_off[n] // 2
    edges, vv_edge = _unique_edges(vv_off, vv_idx)
    halfedge_edge = np.zeros(3 * m, dtype=it)
    _halfedge_edges(faces, vv_off, vv_idx, vv_edge, halfedge_edge)
    counts = np.zeros(n_edges, dtype=np.int64)
    for h in range(3 * m):
        counts[halfedge_edge[h]] += 1
    return vf_off, vf_faces, corner, edges, halfedge_edge, counts, vv_off, vv_idx, vr_off, vr_lab


@njit(cache=True, parallel=True)
def edge_reach(P, edges):
    """The longest extent of an edge along each axis, (3,): every edge read once,
    its two ends as rows (three gathers of columns took 3x longer at 256³)."""
    pieces = _PIECES
    m = len(edges)
    part = np.zeros((pieces, 3))
    for k in prange(pieces):
        for e in range(k * m // pieces, (k + 1) * m // pieces):
            a = edges[e, 0]
            b = edges[e, 1]
            for c in range(3):
                part[k, c] = max(part[k, c], abs(P[a, c] - P[b, c]))
    out = np.zeros(3)
    for k in range(pieces):
        for c in range(3):
            out[c] = max(out[c], part[k, c])
    return out


@njit(cache=True, parallel=True)
def edge_classes(edges, movable, rank, line_nb, line_edge, free3, pinned, vv_off, vv_idx,
                 mixed_pairs):
    """
    The pair operations of the region sweeps, every edge read once: ``(interface,
    triple, mixed, kind)`` as ``RegionGeometry`` documents them (``kind`` 0, 1 along
    a line, 2 of two classes). ``pinned`` are the vertices held where a region
    touches itself across an edge; a pair of two classes beside one is not taken.
    """
    n = len(movable)
    beside = np.zeros(n, dtype=np.bool_)
    for v in prange(n):
        near = pinned[v]
        for s in range(vv_off[v], vv_off[v + 1]):
            near = near or pinned[vv_idx[s]]
        beside[v] = near
    m = len(edges)
    interface = np.zeros(m, dtype=np.bool_)
    triple = np.zeros(m, dtype=np.bool_)
    mixed = np.zeros(m, dtype=np.bool_)
    kind = np.zeros(m, dtype=np.int8)
    for e in prange(m):
        a = edges[e, 0]
        b = edges[e, 1]
        r1 = rank[a]
        r2 = rank[b]
        both = movable[a] and movable[b]
        line = line_edge[e]
        b_of_a = line_nb[a, 0] == b or line_nb[a, 1] == b
        a_of_b = line_nb[b, 0] == a or line_nb[b, 1] == a
        interface[e] = both and r1 == 1 and r2 == 1 and not line
        tri = both and r1 == 2 and r2 == 2 and line and b_of_a and a_of_b
        triple[e] = tri
        line_a = movable[a] and r1 == 2
        line_b = movable[b] and r2 == 2
        mix = ((line and ((free3[a] and line_b and a_of_b) or (free3[b] and line_a and b_of_a)))
               or (both and not line and ((r1 == 1 and r2 == 2) or (r1 == 2 and r2 == 1))))
        mix = mix and not beside[a] and not beside[b] and mixed_pairs
        mixed[e] = mix
        kind[e] = 2 if mix else (1 if tri else 0)
    return interface, triple, mixed, kind


@njit(cache=True)
def box_planes(P, faces, on_box, box):
    """Mark in ``box`` (n, 3) the axis of every face on the outer box (``on_box``) at
    its three corners: the largest component of its area vector (the first of equal
    ones), as ``np.argmax`` of ``np.cross``."""
    for f in range(len(faces)):
        if not on_box[f]:
            continue
        cx, cy, cz = _area(P, faces, f)
        cx, cy, cz = abs(cx), abs(cy), abs(cz)
        axis = 0
        if cy > cx:
            axis = 1
        if cz > max(cx, cy):
            axis = 2
        for k in range(3):
            box[faces[f, k], axis] = True
