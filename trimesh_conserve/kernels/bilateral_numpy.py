"""
numpy twin of ``bilateral_numba.py``: the same targets of the bilateral denoiser
with sparse matrices (scipy) in place of the loops over faces and vertices.
"""

import numpy as np
import scipy.sparse as sp

__all__ = ["face_neighbours", "neighbour_spacing", "bilateral_targets"]


def _vertex_faces(faces, n):
    m = len(faces)
    rows = np.repeat(np.arange(m), 3)
    return sp.csr_matrix((np.ones(3 * m), (rows, faces.ravel())), shape=(m, n))


def face_neighbours(faces, vf_off, vf_faces):
    vf = _vertex_faces(faces, len(vf_off) - 1)
    pairs = (vf @ vf.T).tocsr()  # faces sharing a vertex, itself included
    pairs.sort_indices()
    return pairs.indptr.astype(np.int64), pairs.indices.astype(np.int32)


def _frames(P, faces):
    a = P[faces[:, 0]]
    cr = np.cross(P[faces[:, 1]] - a, P[faces[:, 2]] - a)
    ln = np.sqrt(np.einsum("ij,ij->i", cr, cr))
    n = cr / np.where(ln > 0.0, ln, 1.0)[:, None]
    return n, 0.5 * ln, (a + P[faces[:, 1]] + P[faces[:, 2]]) / 3.0


def neighbour_spacing(P, faces, ptr, idx):
    rows = np.repeat(np.arange(len(faces)), np.diff(ptr))
    off = rows != idx
    if not off.any():
        return 1.0
    _, _, C = _frames(P, faces)
    d = C[rows[off]] - C[idx[off]]
    return float(np.sqrt(np.einsum("ij,ij->i", d, d)).mean())


def bilateral_targets(P, faces, vf_off, vf_faces, ptr, idx, sigma, sigma_s,
                      normal_iterations, vertex_iterations):
    m, n = len(faces), len(P)
    r = np.repeat(np.arange(m), np.diff(ptr))
    c = idx
    N, area, C = _frames(P, faces)
    d = C[r] - C[c]
    spatial = area[c] * np.exp(-np.einsum("ij,ij->i", d, d) / (2.0 * sigma_s ** 2))
    W = sp.csr_matrix((np.zeros(len(c)), idx, ptr), shape=(m, m))
    for _ in range(normal_iterations):
        e = N[r] - N[c]
        W.data = spatial * np.exp(-np.einsum("ij,ij->i", e, e) / (2.0 * sigma ** 2))
        M = W @ N
        ln = np.sqrt(np.einsum("ij,ij->i", M, M))
        N = np.where(ln[:, None] > 0.0, M / np.where(ln > 0.0, ln, 1.0)[:, None], N)
    deg = np.diff(vf_off).astype(np.float64)
    mean = sp.csr_matrix((np.repeat(1.0 / np.maximum(deg, 1.0), np.diff(vf_off)), vf_faces,
                          vf_off), shape=(n, m))
    nn = np.einsum("fi,fj->fij", N, N).reshape(m, 9)
    Mv = (mean @ nn).reshape(n, 3, 3)
    X = np.array(P, dtype=np.float64, copy=True)
    for _ in range(vertex_iterations):
        cen = (X[faces[:, 0]] + X[faces[:, 1]] + X[faces[:, 2]]) / 3.0
        # (1/|F_i|) sum over faces f of i of n_f (n_f . c_f) - n_f n_f^T x_i
        rhs = mean @ (N * np.einsum("ij,ij->i", N, cen)[:, None])
        X = X + rhs - np.einsum("vij,vj->vi", Mv, X)
    return X
