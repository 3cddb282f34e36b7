"""
How noisy is a mesh: an estimate of the standard deviation of its vertices' noise
along the normals, from the mesh alone, and the stopping rule built on it.

The umbrella operator ``L = I - A`` (``A`` the ring average) applied to the
positions and taken along the vertex normals, ``r = n . L x``, holds the noise
and the curvature. A second application, ``rho = L r``, removes the part of the
curvature that is locally constant and keeps the noise: for white noise of
standard deviation s along the normals, ``rho_i`` has standard deviation
``s sqrt(sum_j K_ij^2)`` with ``K = L L``, exactly, whatever the connectivity. The
estimate is the median of ``|rho_i| / sqrt(sum_j K_ij^2)`` times 1.4826 (the
median absolute deviation of a Gaussian), so that creases and corners, where
``rho`` is large, do not count: a clean CAD part or a smooth scan gives a small
value. A voxel staircase is rough everywhere and counts as noisy.

``sweeps="auto"`` stops a denoising run by the discrepancy principle (Morozov):
when the root-mean-square displacement of the movable vertices along their input
normals has reached the estimated noise, the surface has moved as far as the
noise was from it.
"""

import numpy as np
import scipy.sparse as sp

__all__ = ["noise_level", "vertex_normals", "normal_displacement", "coarseness",
           "AUTO_MAX_SWEEPS"]

#: the most sweeps that ``sweeps="auto"`` runs
AUTO_MAX_SWEEPS = 50

#: 1 / Phi^-1(3/4): the median absolute deviation of a unit Gaussian is 1 / this
_MAD = 1.482602218505602


def vertex_normals(positions, faces):
    """Unit area-weighted vertex normals ((n, 3); zero for an isolated vertex)."""
    P = np.asarray(positions, dtype=np.float64)
    a = P[faces[:, 0]]
    fn = np.cross(P[faces[:, 1]] - a, P[faces[:, 2]] - a)
    n = np.zeros_like(P)
    for k in range(3):
        for c in range(3):
            n[:, c] += np.bincount(faces[:, k], weights=fn[:, c], minlength=len(P))
    norm = np.sqrt(np.einsum("ij,ij->i", n, n))
    return n / np.where(norm > 0.0, norm, 1.0)[:, None]


def _umbrella(edges, n):
    """The umbrella operator L = I - A over the graph of the edges, and the degrees."""
    i, j = edges[:, 0], edges[:, 1]
    A = sp.csr_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    deg = np.asarray(A.sum(axis=1)).ravel()
    A = sp.diags(1.0 / np.maximum(deg, 1.0)) @ A
    return (sp.identity(n, format="csr") - A).tocsr(), deg


def noise_level(positions, faces=None, edges=None, movable=None):
    """
    Estimated standard deviation of a mesh's noise along its normals (see
    :mod:`trimesh_conserve.noise`): what ``sweeps="auto"`` smooths away.

    Parameters
    ----------
    positions : (n, 3) float or trimesh.Trimesh
      Vertex positions, or a mesh (then ``faces`` and ``edges`` are its own).
    faces : (m, 3) int
    edges : (e, 2) int
      The unique edges.
    movable : (n,) bool, optional
      Vertices to measure (boundary and fixed vertices are better left out).

    Returns
    -------
    sigma : float
      In the units of the positions; 0 for a mesh too small to tell.

    Examples
    --------
    >>> import numpy as np, trimesh, trimesh_conserve as tc
    >>> m = trimesh.creation.icosphere(4)
    >>> rng = np.random.default_rng(0)
    >>> noisy = m.copy()
    >>> noisy.vertices += m.vertex_normals * rng.normal(0, 0.01, (len(m.vertices), 1))
    >>> bool(0.009 < tc.noise_level(noisy) < 0.011)
    True
    """
    if hasattr(positions, "faces") and hasattr(positions, "edges_unique"):
        mesh = positions
        positions, faces, edges = mesh.vertices, mesh.faces, mesh.edges_unique
    if faces is None or edges is None:
        raise ValueError("noise_level needs `faces` and `edges` with positions "
                         "(or give a trimesh.Trimesh)")
    P = np.asarray(positions, dtype=np.float64)
    if not np.isfinite(P).all():
        raise ValueError("the positions contain NaN or inf: the noise of such a mesh is not "
                         "defined; repair them first (`mesh.remove_infinite_values()`)")
    faces = np.asarray(faces)
    n = len(P)
    L, deg = _umbrella(np.asarray(edges), n)
    r = np.einsum("ij,ij->i", vertex_normals(P, faces), L @ P)
    rho = L @ r
    K = L @ L
    scale = np.sqrt(np.asarray(K.multiply(K).sum(axis=1)).ravel())
    ok = (deg > 2) & (scale > 0.0)
    if movable is not None:
        ok &= np.asarray(movable, dtype=bool)
    if not ok.any():
        return 0.0
    return float(_MAD * np.median(np.abs(rho[ok]) / scale[ok]))


def normal_displacement(positions, initial, normals, movable):
    """Root-mean-square displacement of the movable vertices along the normals."""
    if not movable.any():
        return 0.0
    d = np.einsum("ij,ij->i", positions[movable] - initial[movable], normals[movable])
    return float(np.sqrt(np.mean(d * d)))


def _face_normals(P, faces):
    fn = np.cross(P[faces[:, 1]] - P[faces[:, 0]], P[faces[:, 2]] - P[faces[:, 0]])
    norm = np.sqrt(np.einsum("ij,ij->i", fn, fn))
    return fn / np.where(norm > 0.0, norm, 1.0)[:, None]


def _face_pairs(faces):
    """Pairs of faces that share an edge (consecutive faces of each edge)."""
    e = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]], axis=2).reshape(-1, 2)
    key = e[:, 0].astype(np.int64) * (int(faces.max()) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    face = order // 3
    return np.stack([face[:-1][same], face[1:][same]], axis=1)


def coarseness(positions, faces, edges, iterations=10):
    """
    How much of the normal variation between neighbouring faces is the shape's
    own rather than noise: the median normal difference (``|n_a - n_b|`` over the
    faces sharing an edge) after ``iterations`` Taubin steps (lambda 0.5, mu
    -0.53) over the median before.

    Noise on a finely meshed surface is mostly removed by the Taubin steps (about
    0.2 to 0.35 on scans and CAD parts with noise of a quarter edge length); on a
    coarse, low-poly mesh the faces turn by large angles from one to the next
    because of the shape, which the steps keep (0.55 to 1). A clean mesh gives
    about 1. Used by ``bilateral`` to widen its range weights on coarse meshes.

    Returns
    -------
    ratio : float
      In [0, about 1]; 0 when the mesh is flat.
    after : float
      The median normal difference after the Taubin steps.
    """
    P = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces)
    pairs = _face_pairs(faces)
    if not len(pairs):
        return 0.0, 0.0
    L, _ = _umbrella(np.asarray(edges), len(P))
    X = P.copy()
    for _ in range(iterations):
        X = X - 0.5 * (L @ X)
        X = X + 0.53 * (L @ X)

    def median_turn(Q):
        n = _face_normals(Q, faces)
        d = n[pairs[:, 0]] - n[pairs[:, 1]]
        return float(np.median(np.sqrt(np.einsum("ij,ij->i", d, d))))

    before, after = median_turn(P), median_turn(X)
    return (after / before if before > 0.0 else 0.0), after
