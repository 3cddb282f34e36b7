"""
Compiled targets of the bilateral denoiser (``method="bilateral"``): the faces
around every face, the bilateral normal filter and the vertex update. The numpy
twin is ``bilateral_numpy.py``: same names, same signatures, same results up to
round-off. See :mod:`trimesh_conserve.smoothers.bilateral` for the method.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _cross, _face_edges

__all__ = ["face_neighbours", "neighbour_spacing", "bilateral_targets"]


@njit(cache=True, inline="always")
def _seen(faces, f, k, g):
    """True if face g holds a corner of f before corner k (it was met already)."""
    for kk in range(k):
        v = faces[f, kk]
        if faces[g, 0] == v or faces[g, 1] == v or faces[g, 2] == v:
            return True
    return False


@njit(cache=True, parallel=True)
def face_neighbours(faces, vf_off, vf_faces):
    """
    The faces that share a vertex with every face, itself included, each once, as a
    CSR ``(ptr, idx)``: the neighbours of face f are ``idx[ptr[f]:ptr[f + 1]]``.
    """
    m = len(faces)
    counts = np.zeros(m + 1, dtype=np.int64)
    for f in prange(m):
        c = 0
        for k in range(3):
            v = faces[f, k]
            for s in range(vf_off[v], vf_off[v + 1]):
                if not _seen(faces, f, k, vf_faces[s]):
                    c += 1
        counts[f + 1] = c
    ptr = np.cumsum(counts)
    idx = np.zeros(ptr[m], dtype=np.int32)
    for f in prange(m):
        q = ptr[f]
        for k in range(3):
            v = faces[f, k]
            for s in range(vf_off[v], vf_off[v + 1]):
                g = vf_faces[s]
                if not _seen(faces, f, k, g):
                    idx[q] = g
                    q += 1
    return ptr, idx


@njit(cache=True, parallel=True)
def _centroids(P, faces, C):
    """Centroids of the faces, into C."""
    for f in prange(len(faces)):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        C[f, 0] = (P[a, 0] + P[b, 0] + P[c, 0]) / 3.0
        C[f, 1] = (P[a, 1] + P[b, 1] + P[c, 1]) / 3.0
        C[f, 2] = (P[a, 2] + P[b, 2] + P[c, 2]) / 3.0


@njit(cache=True, parallel=True)
def _frames(P, faces, N, A, C):
    """Unit normals, areas and centroids of the faces, into N, A, C."""
    for f in prange(len(faces)):
        ux, uy, uz, wx, wy, wz = _face_edges(P, faces, f)
        nx, ny, nz = _cross(ux, uy, uz, wx, wy, wz)
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        s = 1.0 / ln if ln > 0.0 else 1.0
        N[f, 0] = nx * s
        N[f, 1] = ny * s
        N[f, 2] = nz * s
        A[f] = 0.5 * ln
    _centroids(P, faces, C)


@njit(cache=True, parallel=True)
def neighbour_spacing(P, faces, ptr, idx):
    """Mean distance between the centroids of neighbouring faces (1.0 if none)."""
    m = len(faces)
    N = np.zeros((m, 3))
    A = np.zeros(m)
    C = np.zeros((m, 3))
    _frames(P, faces, N, A, C)
    per_face = np.zeros(m)
    per_count = np.zeros(m, dtype=np.int64)
    for f in prange(m):
        for q in range(ptr[f], ptr[f + 1]):
            g = idx[q]
            if g != f:
                dx = C[f, 0] - C[g, 0]
                dy = C[f, 1] - C[g, 1]
                dz = C[f, 2] - C[g, 2]
                per_face[f] += np.sqrt(dx * dx + dy * dy + dz * dz)
                per_count[f] += 1
    # summed in order, not by a parallel reduction: the same bits on any thread count
    total = 0.0
    count = 0
    for f in range(m):
        total += per_face[f]
        count += per_count[f]
    return total / count if count else 1.0


@njit(cache=True, parallel=True)
def bilateral_targets(P, faces, vf_off, vf_faces, ptr, idx, sigma, sigma_s,
                      normal_iterations, vertex_iterations):
    """
    Targets of one bilateral sweep: ``normal_iterations`` passes of the bilateral
    normal filter over the face neighbours ``(ptr, idx)`` (spatial weights from the
    areas and centroids of P, sigma ``sigma_s``; range weights sigma ``sigma``),
    then ``vertex_iterations`` Jacobi passes of the vertex update
    ``x_i += (1/|F_i|) sum_f n_f (n_f . (c_f - x_i))``. Returns the (n, 3) targets.
    """
    m = len(faces)
    n = len(P)
    N = np.zeros((m, 3))
    A = np.zeros(m)
    C = np.zeros((m, 3))
    _frames(P, faces, N, A, C)
    ks = 1.0 / (2.0 * sigma_s * sigma_s)
    kr = 1.0 / (2.0 * sigma * sigma)
    M = np.zeros((m, 3))
    for _ in range(normal_iterations):
        for f in prange(m):
            sx = 0.0
            sy = 0.0
            sz = 0.0
            for q in range(ptr[f], ptr[f + 1]):
                g = idx[q]
                dx = C[f, 0] - C[g, 0]
                dy = C[f, 1] - C[g, 1]
                dz = C[f, 2] - C[g, 2]
                ex = N[f, 0] - N[g, 0]
                ey = N[f, 1] - N[g, 1]
                ez = N[f, 2] - N[g, 2]
                w = A[g] * np.exp(-(dx * dx + dy * dy + dz * dz) * ks
                                  - (ex * ex + ey * ey + ez * ez) * kr)
                sx += w * N[g, 0]
                sy += w * N[g, 1]
                sz += w * N[g, 2]
            ln = np.sqrt(sx * sx + sy * sy + sz * sz)
            if ln > 0.0:
                M[f, 0] = sx / ln
                M[f, 1] = sy / ln
                M[f, 2] = sz / ln
            else:
                M[f, 0] = N[f, 0]
                M[f, 1] = N[f, 1]
                M[f, 2] = N[f, 2]
        for f in prange(m):
            N[f, 0] = M[f, 0]
            N[f, 1] = M[f, 1]
            N[f, 2] = M[f, 2]
    X = P.copy()
    Y = np.zeros((n, 3))
    for _ in range(vertex_iterations):
        _centroids(X, faces, C)
        for i in prange(n):
            deg = vf_off[i + 1] - vf_off[i]
            dx = 0.0
            dy = 0.0
            dz = 0.0
            for s in range(vf_off[i], vf_off[i + 1]):
                f = vf_faces[s]
                h = (N[f, 0] * (C[f, 0] - X[i, 0]) + N[f, 1] * (C[f, 1] - X[i, 1])
                     + N[f, 2] * (C[f, 2] - X[i, 2]))
                dx += h * N[f, 0]
                dy += h * N[f, 1]
                dz += h * N[f, 2]
            s = 1.0 / deg if deg > 0 else 0.0
            Y[i, 0] = X[i, 0] + dx * s
            Y[i, 1] = X[i, 1] + dy * s
            Y[i, 2] = X[i, 2] + dz * s
        for i in prange(n):
            X[i, 0] = Y[i, 0]
            X[i, 1] = Y[i, 1]
            X[i, 2] = Y[i, 2]
    return X
