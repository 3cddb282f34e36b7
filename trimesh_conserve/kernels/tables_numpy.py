"""
Construction of the arrays of a SurfaceTable by vectorised sorting (argsort of
edge keys, CSR offsets), with the problem named when the faces are not a
consistently wound manifold. ``tables_numba.py`` builds the same arrays in one
compiled pass.
"""

import numpy as np

from ..arrays import triangle_edges, vertex_faces, vertex_neighbours

__all__ = ["build_surface_tables"]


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

