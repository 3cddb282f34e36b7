"""
Low-pass denoising that keeps the volume exactly (``method="lowpass"``): the
windowed-sinc filter of Taubin, Zhang and Golub (what VTK's
``vtkWindowedSincPolyDataFilter`` and pyvista's ``smooth_taubin`` apply), its
degree and pass band chosen by generalized cross-validation, followed exactly.

1. **Targets**, once, from the input (:mod:`trimesh_conserve.lowpass`): the filter
   ``sum_i c_i T_i(S) x`` over the umbrella operator, whose gain is about 1 up to
   the pass band and falls to 0 above it, so the shape is kept and the noise
   removed without the shrinkage of a Laplacian. With ``degree="auto"`` and
   ``pass_band="auto"`` (the defaults) the pair is the one of least generalized
   cross-validation score among ``DEGREES`` x ``PASS_BANDS``: it estimates the
   error of each candidate from the input alone, with no noise level to guess.
2. **Exact following**: on every edge in turn (independent edges in parallel), both
   ends move by ``relax`` times the way to their targets plus the common shift
   along the pair's area vector that keeps the volume (the volume-edge operation in
   exact form, as ``bilateral`` does). Every body keeps its volume to round-off.

The filter treats every vertex alike, so creases are rounded: for CAD parts and
scans with sharp edges ``bilateral`` keeps them. On smooth surfaces (organic scans,
simulation output, spheres and tori) this method is the closer to the truth.

References
----------
.. [1] G. Taubin, T. Zhang, G. Golub, "Optimal surface smoothing as filter design",
   ECCV 1996.
.. [2] P. Craven, G. Wahba, "Smoothing noisy data with spline functions",
   Numer. Math. 31 (1979) 377-403.
.. [3] A. Kuprat, A. Khamayseh, D. George, L. Larkey, "Volume conserving smoothing
   for piecewise linear curves, surfaces, and triple lines", J. Comput. Phys. 172
   (2001) 99-118.
"""

import numbers

import numpy as np

from .. import lowpass, noise
from ..registry import serves
from .bilateral import following_doc
from .volume import _VolumeSmoother

__all__ = ["LowpassSmoother", "AUTO_SETTLE", "AWAY", "MAX_DEGREE"]

#: ``sweeps="auto"`` stops when a sweep moved the vertices (root mean square) by less
#: than this share of their initial distance to the targets: the following has
#: settled (on a noisy torus the distance to the truth is then within 2 % of where
#: 50 sweeps bring it)
AUTO_SETTLE = 5e-4
#: a sweep that leaves the vertices this share farther from their targets than before
#: is undone and ends the run: the targets cannot be reached (near creases the
#: distance can grow a little while the surface still improves)
AWAY = 0.05
#: the largest filter degree accepted (sparse products per filter)
MAX_DEGREE = 2000


def _check_degree(degree):
    if isinstance(degree, str) and degree == "auto":
        return degree
    if isinstance(degree, bool) or not isinstance(degree, numbers.Integral) or not (
            2 <= degree <= MAX_DEGREE):
        raise ValueError(f"`degree` must be a whole number in [2, {MAX_DEGREE}] or \"auto\" "
                         f"(the filter's number of sparse products; VTK calls it iterations, "
                         f"default 20), got {degree!r}")
    return int(degree)


def _check_pass_band(pass_band):
    if isinstance(pass_band, str) and pass_band == "auto":
        return pass_band
    ok = isinstance(pass_band, numbers.Real) and not isinstance(pass_band, bool)
    lo, hi = lowpass.MIN_PASS_BAND, lowpass.MAX_PASS_BAND
    if not ok or not (lo <= float(pass_band) <= hi):
        raise ValueError(f"`pass_band` must be a number in [{lo:g}, {hi:g}] or \"auto\" (the "
                         f"frequency "
                         f"up to which the filter keeps the shape; VTK's default is 0.1, "
                         f"smaller smooths more), got {pass_band!r}")
    return float(pass_band)


@following_doc
@serves("lowpass")
class LowpassSmoother(_VolumeSmoother):
    """
    Windowed-sinc low-pass filtering followed exactly: denoising of smooth surfaces
    that keeps the volume to round-off (Taubin et al. 1996, its parameters chosen by
    generalized cross-validation, made exact with the pair moves of Kuprat et al.
    2001).

    The targets are computed once from the input; every sweep then moves the pairs
    of every edge toward them with the exact volume correction, and a few sweeps
    bring the mesh onto them (``sweeps="auto"`` stops there).

    Parameters
    ----------
    geometry : trimesh.Trimesh
      Consistently wound; closed (positive volume) or open (boundary fixed).
    relax : float in (0, 1]
      Fraction of the way to the target taken by each edge operation.
    degree : int or "auto"
      Degree of the filter (its sparse products); with ``"auto"`` chosen with the
      pass band. The value taken is ``smoother.degree``.
    pass_band : float in [1e-4, 1] or "auto"
      Frequency of the umbrella operator up to which the shape is kept (VTK's
      ``PassBand``); with ``"auto"`` chosen. The value taken is ``smoother.pass_band``.
    {following}
    monotone : bool
      Undo a sweep that raises the mean dihedral angle and stop there (off: following
      a smooth target can raise it for a sweep on the way).

    Examples
    --------
    >>> import numpy as np, trimesh, trimesh_conserve as tc
    >>> m = trimesh.creation.icosphere(4)
    >>> rng = np.random.default_rng(0)
    >>> m.vertices += m.vertex_normals * rng.normal(0, 0.01, (len(m.vertices), 1))
    >>> s = tc.LowpassSmoother(m).run("auto")
    >>> bool(abs(s.to_trimesh().volume / m.volume - 1) < 1e-12)
    True
    """

    method = "lowpass"
    options = ("relax", "degree", "pass_band", "fixed", "guard", "backend", "weld",
               "non_manifold", "monotone")

    def __init__(self, geometry, *, relax=1.0, degree="auto", pass_band="auto", fixed=None,
                 guard=True, backend="auto", weld=True, non_manifold="raise", monotone=False):
        self.degree = _check_degree(degree)
        self.pass_band = _check_pass_band(pass_band)
        super().__init__(geometry, relax=relax, fixed=fixed, guard=guard, backend=backend,
                         weld=weld, non_manifold=non_manifold, monotone=monotone)

    def _plan(self):
        t, g = self._t, self.geometry
        self._edges = self._edge_plan()
        P = np.ascontiguousarray(g.positions, dtype=np.float64)
        movable = np.asarray(g.movable, dtype=bool)
        S = lowpass.smoothing_operator(t.edges, movable, len(P))
        self.scores = None
        if self.degree == "auto" or self.pass_band == "auto":
            degrees = lowpass.DEGREES if self.degree == "auto" else (self.degree,)
            bands = lowpass.PASS_BANDS if self.pass_band == "auto" else (self.pass_band,)
            if movable.any():
                self.degree, self.pass_band, self.scores = lowpass.choose_filter(
                    P, noise.vertex_normals(P, t.faces), S, movable, degrees, bands)
            else:  # nothing moves: any filter
                self.degree, self.pass_band = degrees[0], bands[0]
        c = lowpass.sinc_coefficients(self.degree, self.pass_band)
        self._targets = np.ascontiguousarray(lowpass.sinc_filter(P, S, c, movable))
        self._gap0 = _rms(P[movable] - self._targets[movable])
        self._before = P.copy()

    def targets(self, positions=None):
        """The filter's target positions (computed once, from the input)."""
        return self._targets

    def _sweep(self):
        """
        The pair moves toward the targets. A sweep that leaves the vertices farther
        from their targets (root mean square) by more than ``AWAY`` is undone,
        exactly, and ends the run (``converged``): the following only approaches a
        target it can reach; on a mesh whose shape lies above the pass band (a box
        under a filter of degree 20) the targets collapse it, and following them
        would not end.
        """
        g = self.geometry
        mov = g.movable
        before = _rms(g.positions[mov] - self._targets[mov])
        saved = g.positions.copy()
        max_move, rejected = self._run_edge(self._edges, self.kernels.sweep_target_edge,
                                            targets=self._targets)
        if _rms(g.positions[mov] - self._targets[mov]) > before * (1.0 + AWAY):
            g.positions[...] = saved
            self.converged = True
            return 0.0, rejected
        return max_move, rejected

    def _auto_done(self, entry, target):
        """``sweeps="auto"``: the following has settled on the targets (``AUTO_SETTLE``)."""
        P, mov = self.geometry.positions, self.geometry.movable
        step = _rms(P[mov] - self._before[mov])
        self._before = P.copy()
        return step <= AUTO_SETTLE * self._gap0


def _rms(d):
    return float(np.sqrt(np.einsum("ij,ij->", d, d) / max(len(d), 1)))
