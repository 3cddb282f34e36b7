"""
Feature-preserving denoising that keeps the volume exactly (``method="bilateral"``).

Each sweep computes a target for every vertex with a good non-conserving filter,
then follows the targets with exact edge operations:

1. **Normal filtering** (Zheng et al. 2011, local iterative form): every face normal
   becomes the normalised sum over the faces sharing a vertex with it (itself
   included) of ``a_j W_s(|c_i - c_j|) W_r(|n_i - n_j|) n_j``, with ``a`` the face
   areas, ``c`` the centroids and Gaussian weights ``W_s`` (sigma: the mean distance
   between the centroids of neighbouring faces of the input) and ``W_r`` (sigma
   ``sigma``). Across a crease the normals differ by more than ``sigma``, so a crease
   stays sharp; noise is averaged away. ``NORMAL_ITERATIONS`` passes per sweep.
2. **Vertex update** (Sun et al. 2007): ``x_i += (1/|F_i|) sum over faces f of i of
   n_f (n_f . (c_f - x_i))``, ``VERTEX_ITERATIONS`` passes, moves the vertices so that
   the faces become normal to the filtered normals. These positions are the targets.
3. **Exact following**: on every edge in turn (independent edges in parallel), both
   ends move by ``relax`` times the way to their targets plus the common shift
   ``h u`` of the volume-edge method (thesis Alg 5 in exact form), which removes what
   the pair would change of the volume and keeps the rest. The volume of every body
   is kept to round-off; the filter's shrinkage is what is removed.

Steps 1 and 2 (``bilateral_targets``) and step 3 (``sweep_target_edge``) are
compiled kernels with numpy twins.

References
----------
.. [1] Y. Zheng, H. Fu, O. K.-C. Au, C.-L. Tai, "Bilateral normal filtering for mesh
   denoising", IEEE TVCG 17 (2011) 1521-1530.
.. [2] X. Sun, P. L. Rosin, R. Martin, F. Langbein, "Fast and effective
   feature-preserving mesh denoising", IEEE TVCG 13 (2007) 925-938.
.. [3] A. Kuprat, A. Khamayseh, D. George, L. Larkey, "Volume conserving smoothing
   for piecewise linear curves, surfaces, and triple lines", J. Comput. Phys. 172
   (2001) 99-118.
"""

import numpy as np

from ..noise import coarseness
from ..options import check_positive
from ..registry import serves
from .volume import _VolumeSmoother

__all__ = ["BilateralSmoother", "auto_sigma", "NORMAL_ITERATIONS", "VERTEX_ITERATIONS",
           "FOLLOWING_PARAMETERS"]

#: the parameters of the smoothers that follow targets exactly (``bilateral``,
#: ``lowpass``), for their docstrings' ``{following}``
FOLLOWING_PARAMETERS = """\
fixed : (k,) int or (N,) bool, optional
      Vertices (indices of ``mesh.vertices``) that must not move.
    guard : bool
      Refuse moves that would flip or collapse an incident face.
    backend : {"auto", "numba", "numpy"}
    weld : bool
      Weld vertices at the same position (UV seams) for topology.
    non_manifold : {"raise", "pin"}
      Edges with more than two faces raise a ValueError, or have their end points
      held fixed.
"""

#: normal-filtering passes per sweep
NORMAL_ITERATIONS = 2
#: vertex-update passes per sweep
VERTEX_ITERATIONS = 3


#: ``sigma="auto"``: the range on finely meshed surfaces, and on coarse, low-poly ones
SIGMA_FINE, SIGMA_COARSE = 0.25, 0.8
#: ... chosen by :func:`trimesh_conserve.noise.coarseness`: fine up to the first ratio,
#: coarse from the second, linear between; and coarse only where the faces still turn
#: by at least ``COARSE_TURN`` after the Taubin steps (a flat CAD part stays fine)
COARSE_RATIO = (0.40, 0.50)
COARSE_TURN = 0.12

#: the smallest ``sigma``: exp(-d^2 / (2 sigma^2)) of a neighbour's normal difference
#: d of round-off size (1e-8) must not underflow
SIGMA_MIN = 1e-6

@serves("bilateral")
class BilateralSmoother(_VolumeSmoother):
    """
    Bilateral normal filtering followed exactly: feature-preserving denoising that
    keeps the volume to round-off (Zheng et al. 2011, Sun et al. 2007, made exact
    with the pair moves of Kuprat et al. 2001).

    Each sweep filters the face normals (``NORMAL_ITERATIONS`` bilateral passes over
    the faces sharing a vertex), moves copies of the vertices so that the faces
    become normal to them (``VERTEX_ITERATIONS`` passes): these are the targets. Then
    every interior edge moves both its ends toward their targets by ``relax`` times
    the way, plus the common shift along the pair's area vector that keeps the
    volume exactly. Creases and corners whose normals differ by more than ``sigma``
    stay sharp, so the method suits scanned and CAD meshes; it does not remove
    voxel staircases, whose steps are creases too (use ``volume-edge`` for those).
    On a clean mesh the targets are the vertices themselves, so it moves little.

    Parameters
    ----------
    geometry : trimesh.Trimesh
      Consistently wound; closed (positive volume) or open.
    relax : float in (0, 1]
      Fraction of the way to the target taken by each edge operation.
    sigma : float or "auto"
      Range of the normal weights, as a distance between unit normals (0.35 is
      about 20 degrees): larger smooths more and keeps fewer creases. ``"auto"``
      (default) takes ``SIGMA_FINE`` (0.25) on finely meshed surfaces and up to
      ``SIGMA_COARSE`` (0.8) on coarse, low-poly ones, whose faces turn by large
      angles because of the shape (:func:`trimesh_conserve.noise.coarseness`);
      with the fine value a low-poly mesh would keep its noise as creases. The
      value taken is ``smoother.sigma``.
    {following}
    monotone : bool
      Undo a sweep that raises the mean dihedral angle and stop there.

    Examples
    --------
    >>> import numpy as np, trimesh, trimesh_conserve as tc
    >>> m = trimesh.creation.box()
    >>> m = m.subdivide().subdivide()
    >>> rng = np.random.default_rng(0)
    >>> m.vertices += rng.normal(0, 0.01, m.vertices.shape)
    >>> s = tc.BilateralSmoother(m).run(10)
    >>> bool(abs(s.to_trimesh().volume / m.volume - 1) < 1e-12)
    True
    """

    method = "bilateral"
    options = ("relax", "sigma", "fixed", "guard", "backend", "weld", "non_manifold",
               "monotone")

    def __init__(self, geometry, *, relax=1.0, sigma="auto", fixed=None, guard=True,
                 backend="auto", weld=True, non_manifold="raise", monotone=True):
        self.sigma = sigma if isinstance(sigma, str) and sigma == "auto" else check_positive(
            sigma, "sigma")
        if self.sigma != "auto" and self.sigma < SIGMA_MIN:
            raise ValueError(
                f"`sigma` must be at least {SIGMA_MIN:g} (the range of the normal weights, "
                f"about an angle in radians; default 0.25), got {sigma!r}: below it the "
                "weights of every neighbour underflow to zero")
        super().__init__(geometry, relax=relax, fixed=fixed, guard=guard, backend=backend,
                         weld=weld, non_manifold=non_manifold, monotone=monotone)

    def _plan(self):
        t, k = self._t, self.kernels
        self._edges = self._edge_plan()
        # the faces sharing a vertex with each face (itself included), as a CSR
        self._nb = k.face_neighbours(t.faces, t.vf_offsets, t.vf_faces)
        self._sigma_s = float(k.neighbour_spacing(self.geometry.positions, t.faces, *self._nb))
        if self.sigma == "auto":
            self.sigma = auto_sigma(self.geometry.positions, t.faces, t.edges)


    def targets(self, positions=None):
        """
        The filter's target positions for the current (or given) positions: the
        bilateral normal filter, then the vertex update.
        """
        P = self.geometry.positions if positions is None else positions
        t = self._t
        return self.kernels.bilateral_targets(
            np.ascontiguousarray(P, dtype=np.float64), t.faces, t.vf_offsets, t.vf_faces,
            *self._nb, self.sigma, self._sigma_s, NORMAL_ITERATIONS, VERTEX_ITERATIONS)

    def _sweep(self):
        return self._run_edge(self._edges, self.kernels.sweep_target_edge,
                              targets=self.targets())


def following_doc(cls):
    """Fill ``{following}`` in a target-following smoother's docstring."""
    cls.__doc__ = cls.__doc__.replace("{following}", FOLLOWING_PARAMETERS.strip())
    return cls


following_doc(BilateralSmoother)


def auto_sigma(positions, faces, edges):
    """The range of ``sigma="auto"`` for a mesh (see :class:`BilateralSmoother`)."""
    ratio, after = coarseness(positions, faces, edges)
    lo, hi = COARSE_RATIO
    w = float(np.clip((ratio - lo) / (hi - lo), 0.0, 1.0)) if after >= COARSE_TURN else 0.0
    return SIGMA_FINE + w * (SIGMA_COARSE - SIGMA_FINE)
