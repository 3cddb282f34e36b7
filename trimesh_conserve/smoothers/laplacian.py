"""
Baseline smoothers: Laplacian (thesis section 2.3, eq. 2.1-2.2), Taubin lambda|mu
(section 2.4, Alg 1) and global least-squares Laplacian (section 2.3, "global").

They conserve nothing; they are here as references and building blocks, for meshes
and for curves alike. Boundary vertices (end points of open curves) and ``fixed``
vertices do not move.

References
----------
.. [1] G. Taubin, "A signal processing approach to fair surface design",
   SIGGRAPH 1995.
.. [2] L. Liu et al., "Non-iterative approach for global mesh optimization",
   Computer-Aided Design 39 (2007) - the barycenter constraints of thesis Fig. 2.7.
.. [3] The thesis on non-parametric area-, volume- and mass-conserving smoothing
   that this package follows: Laplacian smoothing in section 2.3 (eq. 2.1-2.2),
   Taubin smoothing in section 2.4 (Alg 1, Note 2.2).
"""

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import factorized

from ..options import check_positive, check_taubin, check_weights
from ..registry import serves
from .base import Smoother

__all__ = ["LaplacianSmoother", "TaubinSmoother", "GlobalLaplacianSmoother",
           "weight_matrix", "WEIGHTS"]

WEIGHTS = ("umbrella", "edge", "cotangent")


def _check_weights(weights, geometry):
    check_weights(weights, WEIGHTS)
    if weights == "cotangent" and geometry.kind != "surface":
        raise ValueError("cotangent weights need triangles: use 'umbrella' or 'edge' on curves")
    return weights


def weight_matrix(geometry, weights="umbrella", positions=None):
    """
    Row-normalised weight matrix W of thesis eq. 2.1, so that L(X) = W X - X.

    Parameters
    ----------
    geometry : SurfaceGeometry or CurveGeometry
    weights : {"umbrella", "edge", "cotangent"}
      ``umbrella`` w_ij = 1/d_i; ``edge`` w_ij proportional to 1/|X_j - X_i|;
      ``cotangent`` w_ij proportional to cot(alpha_ij) + cot(beta_ij), clipped below
      at a small positive value so that rows stay convex.

    Returns
    -------
    W : (n, n) scipy.sparse.csr_matrix
    """
    P = geometry.positions if positions is None else positions
    off, idx = geometry.neighbors_csr()
    n = len(off) - 1
    rows = np.repeat(np.arange(n), np.diff(off))
    if weights == "umbrella":
        w = np.ones(len(idx))
    elif weights == "edge":
        length = np.linalg.norm(P[idx] - P[rows], axis=1)
        w = 1.0 / np.maximum(length, 1e-300)
    else:
        faces = geometry.table.faces
        tri = P[faces]
        # cotangent of the angle at corner k, for the edge opposite it
        w_rows, w_cols, w_vals = [], [], []
        for k in range(3):
            a = tri[:, (k + 1) % 3] - tri[:, k]
            b = tri[:, (k + 2) % 3] - tri[:, k]
            cot = np.einsum("ij,ij->i", a, b) / np.maximum(
                np.linalg.norm(np.cross(a, b), axis=1), 1e-300)
            i = faces[:, (k + 1) % 3]
            j = faces[:, (k + 2) % 3]
            w_rows += [i, j]
            w_cols += [j, i]
            w_vals += [cot, cot]
        C = sp.coo_matrix(
            (np.concatenate(w_vals), (np.concatenate(w_rows), np.concatenate(w_cols))),
            shape=(n, n)).tocsr()
        C.sum_duplicates()
        w = np.asarray(C[rows, idx]).ravel()
        scale = np.abs(w).max() if len(w) else 1.0
        w = np.maximum(w, 1e-6 * scale)
    W = sp.csr_matrix((w, idx, off), shape=(n, n))
    s = np.asarray(W.sum(axis=1)).ravel()
    inv = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)
    return sp.diags(inv) @ W


class _Linear(Smoother):
    kinds = ("surface", "curve")
    conserves = None

    def _setup_linear(self, geometry, *, lamb, weights, fixed, feature_angle, backend,
                      weld, non_manifold):
        self._setup(geometry, fixed=fixed, feature_angle=feature_angle, backend=backend,
                    weld=weld, non_manifold=non_manifold)
        self.lamb = check_positive(lamb, "lamb")
        self.weights = _check_weights(weights, self.geometry)
        self._W = None
        # crease vertices are held too: the baselines know no constrained motion
        self._mask = self.geometry.unconstrained.astype(np.float64)[:, None]

    def _matrix(self):
        if self.weights == "umbrella":
            if self._W is None:
                self._W = weight_matrix(self.geometry, "umbrella")
            return self._W
        return weight_matrix(self.geometry, self.weights)

    def _step(self, factor, W=None):
        P = self.geometry.positions
        W = self._matrix() if W is None else W
        d = factor * (W @ P - P) * self._mask  # thesis eq. 2.2
        P += d
        return np.sqrt(np.einsum("ij,ij->i", d, d)).max() if len(d) else 0.0


@serves("laplacian")
class LaplacianSmoother(_Linear):
    """
    Explicit Laplacian smoothing, X <- X + lamb L(X), all vertices at once.

    Parameters
    ----------
    geometry : trimesh.Trimesh or trimesh.path.Path2D
    lamb : float
      Step, > 0 (trimesh's ``filter_laplacian`` calls it ``lamb`` as well).
    weights : {"umbrella", "edge", "cotangent"}

    Examples
    --------
    >>> import trimesh, trimesh_conserve as tc
    >>> s = tc.LaplacianSmoother(trimesh.creation.icosphere(), lamb=0.5).run(5)
    >>> bool(s.to_trimesh().volume < trimesh.creation.icosphere().volume)   # it shrinks
    True
    """

    method = "laplacian"
    options = ("lamb", "weights", "fixed", "feature_angle", "backend", "weld",
               "non_manifold")

    def __init__(self, geometry, *, lamb=0.5, weights="umbrella", fixed=None,
                 feature_angle=None, backend="auto", weld=True, non_manifold="raise"):
        self._setup_linear(geometry, lamb=lamb, weights=weights, fixed=fixed,
                           feature_angle=feature_angle, backend=backend, weld=weld,
                           non_manifold=non_manifold)
        self._start()

    def _sweep(self):
        return self._step(self.lamb), 0


@serves("taubin")
class TaubinSmoother(_Linear):
    """
    Taubin lambda|mu smoothing (thesis Alg 1): a step lamb > 0, then a step mu < -lamb.

    One sweep is the pair of steps. ``mu`` defaults to ``1 / (pass_band - 1 / lamb)``
    (thesis Note 2.2), which for lamb = 0.6307 and pass_band = 0.1 is -0.6732.
    A component of eigenvalue k of I - W is scaled by (1 - lamb k)(1 - mu k) per sweep.
    """

    method = "taubin"
    options = ("lamb", "mu", "pass_band", "weights", "fixed", "feature_angle", "backend",
               "weld", "non_manifold")

    def __init__(self, geometry, *, lamb=0.6307, mu=None, pass_band=None,
                 weights="umbrella", fixed=None, feature_angle=None, backend="auto",
                 weld=True, non_manifold="raise"):
        self._setup_linear(geometry, lamb=lamb, weights=weights, fixed=fixed,
                           feature_angle=feature_angle, backend=backend, weld=weld,
                           non_manifold=non_manifold)
        _, self.mu = check_taubin(self.lamb, mu, pass_band)
        self._start()

    def transfer(self, k):
        """Per-sweep gain (1 - lamb k)(1 - mu k) at eigenvalue k of I - W."""
        k = np.asarray(k, dtype=np.float64)
        return (1.0 - self.lamb * k) * (1.0 - self.mu * k)

    def _sweep(self):
        W = self._matrix()
        m1 = self._step(self.lamb, W)
        W = W if self.weights == "umbrella" else self._matrix()
        m2 = self._step(self.mu, W)
        return max(m1, m2), 0


@serves("global-laplacian")
class GlobalLaplacianSmoother(_Linear):
    """
    Global least-squares Laplacian smoothing (thesis section 2.3).

    One sweep solves, in the least-squares sense,
    ``laplacian_weight * L X' = 0`` (one row per vertex),
    ``anchor_weight * X'_a = X_a`` for the anchored vertices and
    ``barycenter_weight * (X'_a + X'_b + X'_c) / 3 = (X_a + X_b + X_c) / 3`` per face
    (thesis Fig. 2.7), with one sparse factorisation.

    Anchors are the boundary vertices, ``fixed`` vertices and crease vertices (with
    ``feature_angle``). With ``anchor_weight=None`` (the default) they are held
    exactly (eliminated from the system); with a number they become weighted rows.
    """

    method = "global-laplacian"
    options = ("laplacian_weight", "barycenter_weight", "anchor_weight", "weights", "fixed",
               "feature_angle", "backend", "weld", "non_manifold")

    def __init__(self, geometry, *, laplacian_weight=1.0, barycenter_weight=1.0,
                 anchor_weight=None, weights="umbrella", fixed=None,
                 feature_angle=None, backend="auto", weld=True, non_manifold="raise"):
        self._setup_linear(geometry, lamb=1.0, weights=weights, fixed=fixed,
                           feature_angle=feature_angle, backend=backend, weld=weld,
                           non_manifold=non_manifold)
        self.laplacian_weight = check_positive(laplacian_weight, "laplacian_weight")
        self.barycenter_weight = float(barycenter_weight)
        if self.barycenter_weight < 0:
            raise ValueError(f"`barycenter_weight` must be >= 0, got {barycenter_weight!r}")
        self.anchor_weight = (None if anchor_weight is None
                              else check_positive(anchor_weight, "anchor_weight"))
        geo = self.geometry
        self._anchors = ~geo.unconstrained
        if self.barycenter_weight == 0 and not self._anchors.any():
            raise ValueError(
                "the global Laplacian needs anchors or barycenter rows: with no fixed "
                "vertices set `barycenter_weight` > 0")
        self._start()

    def _system(self):
        geo = self.geometry
        n = geo.n_points
        W = self._matrix()
        L = (sp.eye(n, format="csr") - W) * self.laplacian_weight
        blocks = [L]
        rhs = [np.zeros((n, geo.positions.shape[1]))]
        if self.barycenter_weight > 0:
            if geo.kind == "surface":
                faces = geo.table.faces
            else:  # segments play the part of faces on curves
                c = geo.curves
                has = c.next >= 0
                faces = np.column_stack((np.flatnonzero(has), c.next[has]))
            k = faces.shape[1]
            rows = np.repeat(np.arange(len(faces)), k)
            B = sp.csr_matrix(
                (np.full(faces.size, self.barycenter_weight / k), (rows, faces.ravel())),
                shape=(len(faces), n))
            blocks.append(B)
            rhs.append(B @ geo.positions)
        if self.anchor_weight is not None and self._anchors.any():
            a = np.flatnonzero(self._anchors)
            A = sp.csr_matrix((np.full(len(a), self.anchor_weight), (np.arange(len(a)), a)),
                              shape=(len(a), n))
            blocks.append(A)
            rhs.append(A @ geo.positions)
        return sp.vstack(blocks, format="csr"), np.vstack(rhs)

    def _sweep(self):
        geo = self.geometry
        P = geo.positions
        M, b = self._system()
        if self.anchor_weight is None:
            held = self._anchors
        else:
            held = np.zeros(len(P), dtype=bool)
        free = np.flatnonzero(~held)
        if len(free) == 0:
            return 0.0, 0
        Mf = M[:, free]
        b = b - M[:, np.flatnonzero(held)] @ P[held]
        normal = (Mf.T @ Mf).tocsc()
        solve = factorized(normal)
        rhs = Mf.T @ b
        new = np.column_stack([solve(rhs[:, j]) for j in range(P.shape[1])])
        d = new - P[free]
        P[free] = new
        return float(np.sqrt(np.einsum("ij,ij->i", d, d)).max()), 0
