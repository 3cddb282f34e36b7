"""
Construction of the arrays of a SurfaceTable by vectorised sorting (argsort of
edge keys, CSR offsets), with the problem named when the faces are not a
consistently wound manifold. ``tables_numba.py`` builds the same arrays in one
compiled pass.
"""

import numpy as np

from ..arrays import csr_offsets, triangle_edges, vertex_faces, vertex_neighbours

__all__ = ["build_surface_tables", "build_region_tables", "edge_reach", "edge_classes",
           "box_planes"]


def build_surface_tables(faces, n, pin=False):
    """
    The arrays of a SurfaceTable, in the order of the compiled
    ``tables_numba.build_surface_tables`` (its first item, the status, is always 0
    here: problems raise instead).

    Raises
    ------
    ValueError
      Unless ``pin``: for an edge with more than two faces and for an edge that
      both its faces traverse in the same direction (with ``pin`` the table holds
      the vertices of both fixed).
    """
    faces = np.ascontiguousarray(faces)
    it = faces.dtype
    m = len(faces)
    # directed half-edges h = 3f + k : faces[f, k] -> faces[f, (k+1) % 3]
    src = faces.ravel()
    dst = faces[:, [1, 2, 0]].ravel()
    edges, halfedge_edge, counts, order = triangle_edges(faces, n)
    if counts.max() > 2 and not pin:
        bad = int(np.count_nonzero(counts > 2))
        lo, hi = edges[np.argmax(counts > 2)]
        sorted_faces = np.sort(faces, axis=1)
        n_dup = len(faces) - len(np.unique(sorted_faces, axis=0))
        hint = (f"{n_dup} faces are duplicates (remove them with "
                "`mesh.update_faces(mesh.unique_faces())`); " if n_dup else "")
        raise ValueError(
            f"{bad} edges are shared by more than two faces (e.g. vertices "
            f"{int(lo)}-{int(hi)}): the surface is non-manifold; {hint}split it "
            "into manifold pieces, or pass non_manifold='pin' (--non-manifold pin on "
            "the command line) to hold the vertices of those edges fixed"
        )
    n_edges = len(edges)

    # twins: groups of two
    h_pair = order[counts[halfedge_edge[order]] == 2]
    # in sorted order the two members of a pair are consecutive
    h1 = h_pair[0::2]
    h2 = h_pair[1::2]
    same_dir = src[h1] == src[h2]
    if same_dir.any() and not pin:
        e = h1[np.argmax(same_dir)]
        raise ValueError(
            f"{int(same_dir.sum())} edges are traversed in the same direction by both "
            f"of their faces (e.g. vertices {int(src[e])}-{int(dst[e])}): the winding "
            "is inconsistent; call `mesh.fix_normals()` first"
        )
    twin = np.full(3 * m, -1, dtype=it)
    twin[h1] = h2
    twin[h2] = h1
    del h1, h2, h_pair, order
    # wings and faces per edge: slot 0 = half-edge lo->hi, slot 1 = hi->lo
    third = faces[:, [2, 0, 1]].ravel()
    fwd = src < dst
    slot = np.where(fwd, 0, 1)
    edge_wings = np.full((n_edges, 2), -1, dtype=it)
    edge_faces = np.full((n_edges, 2), -1, dtype=it)
    edge_wings[halfedge_edge, slot] = third
    edge_faces[halfedge_edge, slot] = np.arange(3 * m, dtype=it) // 3
    del fwd, slot
    edge_wings[counts > 2] = -1
    edge_faces[counts > 2] = -1

    # vertex -> faces
    vf_offsets, vf_faces, vf_order = vertex_faces(faces, n)
    vf_next = dst[vf_order]
    vf_prev = third[vf_order]
    del vf_order, third, dst, src

    # vertex -> neighbours, ascending
    vv_offsets, vv_indices = vertex_neighbours(edges, n)
    return (0, vf_offsets, vf_faces, vf_next, vf_prev, vv_offsets, vv_indices,
            edges.astype(it), halfedge_edge, twin, edge_wings, edge_faces, counts)



def build_region_tables(faces, ridx, n, n_labels):
    """
    The tables of an interface mesh with regions, in the order of the compiled
    ``tables_numba.build_region_tables``: vertex -> face slots and their corners,
    the unique edges, the edge of every half-edge and the faces around every edge,
    vertex -> neighbours and vertex -> real regions (``n_labels``, ``outside``'s
    index, left out).
    """
    faces = np.ascontiguousarray(faces)
    it = faces.dtype
    vf_offsets, vf_faces, corner = vertex_faces(faces, n)
    edges, halfedge_edge, counts, _ = triangle_edges(faces, n)
    vv_offsets, vv_indices = vertex_neighbours(edges, n)
    # (vertex, region) pairs: a vertex whose faces all have one label pair has those
    # two; the others (lines, corners) by one int64 key pass over their slots
    L1 = n_labels + 1
    per = np.diff(vf_offsets)
    slot_vertex = np.repeat(np.arange(n, dtype=np.int64), per)
    lo_f = np.minimum(ridx[:, 0], ridx[:, 1])[vf_faces]
    hi_f = np.maximum(ridx[:, 0], ridx[:, 1])[vf_faces]
    has = per > 0
    starts = vf_offsets[:-1][has]
    one = np.zeros(n, dtype=bool)
    lo_v = np.zeros(n, dtype=np.int64)
    hi_v = np.zeros(n, dtype=np.int64)
    if has.any():
        lo_v[has] = np.minimum.reduceat(lo_f, starts)
        hi_v[has] = np.maximum.reduceat(hi_f, starts)
        one[has] = ((np.maximum.reduceat(lo_f, starts) == lo_v[has])
                    & (np.minimum.reduceat(hi_f, starts) == hi_v[has]))
    del lo_f, hi_f
    v1 = np.flatnonzero(one)
    key1 = np.concatenate((v1 * L1 + lo_v[v1], v1 * L1 + hi_v[v1]))
    del lo_v, hi_v, v1
    many = ~one[slot_vertex]
    sv, sf = slot_vertex[many], vf_faces[many]
    key2 = np.unique(np.concatenate((sv * L1 + ridx[sf, 1], sv * L1 + ridx[sf, 0])))
    del sv, sf, many, slot_vertex
    key = np.concatenate((key1, key2))
    key = np.sort(key[(key % L1) != L1 - 1])
    del key1, key2
    vr_labels = (key % L1).astype(np.int32)
    vr_offsets = csr_offsets(key // L1, n)
    return (vf_offsets, vf_faces, corner.astype(it), edges, halfedge_edge, counts, vv_offsets,
            vv_indices, vr_offsets, vr_labels)


def edge_reach(P, edges):
    """The longest extent of an edge along each axis, (3,), as the numba twin."""
    out = np.zeros(3)
    for c in range(3):  # column by column: contiguous columns reduce faster
        x = np.ascontiguousarray(P[:, c], dtype=np.float64)
        if len(edges):
            out[c] = np.abs(x[edges[:, 0]] - x[edges[:, 1]]).max()
    return out


def edge_classes(edges, movable, rank, line_nb, line_edge, free3, pinned, vv_off, vv_idx,
                 mixed_pairs):
    """The pair operations of every edge, ``(interface, triple, mixed, kind)``, as the
    numba twin, by whole-array masks."""
    a, b = edges[:, 0], edges[:, 1]
    both = movable[a] & movable[b]
    r1, r2 = rank[a], rank[b]
    interface = both & (r1 == 1) & (r2 == 1) & ~line_edge
    b_of_a = (line_nb[a, 0] == b) | (line_nb[a, 1] == b)  # b is a line neighbour of a
    a_of_b = (line_nb[b, 0] == a) | (line_nb[b, 1] == a)
    triple = both & (r1 == 2) & (r2 == 2) & line_edge & b_of_a & a_of_b
    # pairs of two classes: a junction and a movable line vertex it ends, or a line
    # vertex and a sheet neighbour
    line_a, line_b = movable[a] & (r1 == 2), movable[b] & (r2 == 2)
    mixed = ((line_edge & ((free3[a] & line_b & a_of_b) | (free3[b] & line_a & b_of_a)))
             | (both & ~line_edge & (((r1 == 1) & (r2 == 2)) | ((r1 == 2) & (r2 == 1)))))
    # not beside a vertex held where a region touches itself across an edge
    beside = pinned.copy()
    deg = np.diff(vv_off)
    beside[np.repeat(np.arange(len(pinned)), deg)[pinned[vv_idx]]] = True
    mixed &= ~beside[a] & ~beside[b]
    if not mixed_pairs:
        mixed[:] = False
    kind = triple.astype(np.int8)
    kind[mixed] = 2
    return interface, triple, mixed, kind


def box_planes(P, faces, on_box, box):
    """Mark the box axis of every face on the outer box at its corners, as the numba
    twin."""
    bf = np.flatnonzero(on_box)
    a = P[faces[bf, 0]]
    u = P[faces[bf, 1]] - a
    v = P[faces[bf, 2]] - a
    axis = np.argmax(np.abs(np.cross(u, v)), axis=1)
    for c in range(3):
        box[faces[bf, c], axis] = True
