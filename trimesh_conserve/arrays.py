"""
Small array helpers shared across the package: unique integer rows, CSR layouts and
gathers over them, row-wise dot products. Ground floor: imports nothing of the
package.
"""

import numpy as np

__all__ = ["unique_rows", "csr_offsets", "csr_from_pairs", "gather", "segment_reduce", "dot",
           "triangle_edges", "vertex_faces", "vertex_neighbours", "edge_color_words"]


def unique_rows(rows, return_inverse=False, return_counts=False):
    """
    ``np.unique(rows, axis=0)`` for integer rows, through one int64 key per row (much
    faster than numpy's sort of row views); falls back to it when the key would
    overflow.

    Examples
    --------
    >>> unique_rows([[1, 2], [0, 5], [1, 2]]).tolist()
    [[0, 5], [1, 2]]
    """
    rows = np.asarray(rows, dtype=np.int64)
    lo = rows.min(axis=0) if len(rows) else np.zeros(rows.shape[1], np.int64)
    span = (rows.max(axis=0) - lo + 1) if len(rows) else np.ones(rows.shape[1], np.int64)
    if float(np.prod(span.astype(np.float64))) >= 2.0 ** 62:
        out = np.unique(rows, axis=0, return_inverse=return_inverse,
                        return_counts=return_counts)
        if return_inverse:
            out = list(out)
            out[1] = np.asarray(out[1]).reshape(-1)
            out = tuple(out)
        return out
    key = np.zeros(len(rows), dtype=np.int64)
    for c in range(rows.shape[1]):  # over the columns, not the rows
        key = key * span[c] + (rows[:, c] - lo[c])
    uniq, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True,
                                             return_counts=True)
    out = [rows[first]]
    if return_inverse:
        out.append(inverse.reshape(-1))
    if return_counts:
        out.append(counts)
    return out[0] if len(out) == 1 else tuple(out)


def csr_offsets(keys, n):
    """Offsets of a CSR layout for sorted integer keys in ``[0, n)``."""
    counts = np.bincount(keys, minlength=n)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets


def csr_from_pairs(src, dst, n):
    """
    ``(offsets, values)``: the ``dst`` of every ``src`` in ``[0, n)``, grouped by
    ``src`` in a stable order (the order the pairs were given in).
    """
    order = np.argsort(src, kind="stable")
    return csr_offsets(src[order], n), dst[order]


def gather(offsets, items):
    """Flat CSR slots of ``items`` and the start of every item's segment, and counts."""
    starts = offsets[items]
    counts = offsets[items + 1] - starts
    seg = np.zeros(len(items), dtype=np.int64)
    np.cumsum(counts[:-1], out=seg[1:])
    flat = np.repeat(starts - seg, counts) + np.arange(int(counts.sum()), dtype=np.int64)
    return flat, seg, counts


def segment_reduce(ufunc, values, offsets, empty):
    """``ufunc.reduceat`` over CSR segments, with ``empty`` for empty segments."""
    n = len(offsets) - 1
    out = np.zeros((n,) + values.shape[1:], dtype=values.dtype)
    out[...] = empty
    if len(values) == 0:
        return out
    nonempty = offsets[1:] > offsets[:-1]
    starts = offsets[:-1][nonempty]
    out[nonempty] = ufunc.reduceat(values, starts, axis=0)
    return out


def triangle_edges(faces, n):
    """
    The unique undirected edges of triangles over ``n`` vertices, from their
    half-edges ``h = 3 f + k`` (``faces[f, k] -> faces[f, (k + 1) % 3]``): the table
    code shared by single surfaces (:class:`~trimesh_conserve.SurfaceTable`) and
    interface meshes with regions.

    Returns
    -------
    edges : (e, 2) int
      ``edges[:, 0] < edges[:, 1]``, in increasing ``(lo, hi)`` order.
    halfedge_edge : (3m,) int
      The edge of every half-edge.
    counts : (e,) int
      Half-edges (faces) around every edge.
    order : (3m,) int64
      The half-edges sorted by their edge, in a stable order.
    """
    faces = np.ascontiguousarray(faces)
    it = faces.dtype
    src = faces.ravel()
    dst = faces[:, [1, 2, 0]].ravel()
    lo = np.minimum(src, dst)
    hi = np.maximum(src, dst)
    key = lo.astype(np.int64) * n + hi
    order = np.argsort(key, kind="stable")
    skey = key[order]
    del key
    start = np.ones(len(skey), dtype=bool)
    start[1:] = skey[1:] != skey[:-1]
    del skey
    group = (np.cumsum(start) - 1).astype(it)
    counts = np.bincount(group)
    halfedge_edge = np.zeros(len(src), dtype=it)
    halfedge_edge[order] = group
    first = order[np.flatnonzero(start)]
    edges = np.column_stack((lo[first], hi[first]))
    return edges, halfedge_edge, counts, order


def vertex_faces(faces, n):
    """
    Vertex -> faces in CSR form: the faces around vertex ``i`` are
    ``vf_faces[vf_offsets[i]:vf_offsets[i + 1]]``, in increasing order.

    Returns
    -------
    vf_offsets : (n + 1,) int
    vf_faces : (3m,) int
    slots : (3m,) int64
      The corner (half-edge ``3 f + k``) of every entry.
    """
    faces = np.ascontiguousarray(faces)
    src = faces.ravel()
    slots = np.argsort(src, kind="stable")
    return csr_offsets(src, n).astype(faces.dtype), (slots // 3).astype(faces.dtype), slots


def vertex_neighbours(edges, n):
    """
    Vertex -> neighbours in CSR form, each vertex's neighbours ascending.

    Returns
    -------
    vv_offsets : (n + 1,) int
    vv_indices : (2e,) int
    """
    a = np.concatenate((edges[:, 0], edges[:, 1]))
    b = np.concatenate((edges[:, 1], edges[:, 0]))
    order = np.argsort(a.astype(np.int64) * n + b, kind="stable")
    return csr_offsets(a, n).astype(edges.dtype), b[order]


def dot(a, b):
    """Row-wise dot products of two (k, d) arrays."""
    return np.einsum("ij,ij->i", a, b)


def edge_color_words(e0, e1, vv_offsets, vv_indices):
    """64-bit words enough for every greedy edge colour: the edges that conflict with
    one (an end equal or adjacent to one of its ends) are at most the sum of the
    degrees over the closed neighbourhoods of its two ends."""
    deg = np.diff(vv_offsets)
    closed_sum = deg + segment_reduce(np.add, deg[vv_indices], vv_offsets, 0)
    bound = int((closed_sum[e0] + closed_sum[e1]).max(initial=0))
    return bound // 64 + 1
