"""
Area-conserving smoothing of closed and open curves (thesis chapter 3 and 5.2).

* ``area-node`` (thesis Alg 2): each point moves parallel to the chord of its two
  neighbours, to the middle of it: the triangle (and so the enclosed area) keeps
  its signed area.
* ``area-edge`` (thesis Alg 3): two consecutive points move onto a trapezoid over the
  chord X0X3, at 1/3 and 2/3 along it and a common height that keeps the signed area
  of X0 X1 X2 X3. TSUR in 2-D (thesis Alg 6) is the same operation
  (l = |X3 - X0| / 3, h = A / (2 l)), so ``tsur`` on curves runs this class.

Every loop keeps its own signed area to round-off; an open curve keeps its end
points (thesis Remark 3.1) and the area between itself and its chord. A window that
would move an end point, a shared vertex or a ``fixed`` point is skipped.

References
----------
.. [1] A. Kuprat, A. Khamayseh, D. George, L. Larkey, "Volume conserving smoothing
   for piecewise linear curves, surfaces, and triple lines", J. Comput. Phys. 172
   (2001) 99-118.
.. [2] The thesis on non-parametric area-, volume- and mass-conserving smoothing
   that this package follows (built on [1]_): Alg 2 and 3 and section 3.3 in
   chapter 3, Alg 6 in chapter 5.
"""

import numpy as np

from .. import schedule
from ..options import check_bool, check_relax, check_sweeps
from ..planar import from_plane, plane_basis, to_plane
from ..regions.pairs import JunctionPairs
from ..registry import serves
from ..tables import CurveTable
from .base import Smoother

__all__ = ["AreaNodeSmoother", "AreaEdgeSmoother", "smooth_polygon_3d"]


class _AreaSmoother(Smoother):
    kinds = ("curve",)
    conserves = "area"
    options = ("fixed", "relax", "guard", "backend", "fix_junctions")

    def __init__(self, geometry, *, fixed=None, relax=1.0, guard=True, backend="auto",
                 fix_junctions=False):
        self._setup(geometry, fixed=fixed, feature_angle=None, backend=backend)
        self.relax = check_relax(relax)
        self.guard = check_bool(guard, "guard")
        c = self.geometry.curves
        if c.dimension != 2:
            raise ValueError(
                "area-conserving smoothing works on 2-D curves: for a planar polygon in "
                "space use `smooth_polygon_3d`")
        self._prev = np.ascontiguousarray(c.prev)
        self._next = np.ascontiguousarray(c.next)
        self.schedule = self._schedule()
        self._cols, self._whole = c.guard_window(self._run)
        self._moved = np.zeros(len(self.schedule.order))
        self._rejected = np.zeros(len(self.schedule.order), dtype=np.int8)
        # a region map (regions.plane): its triple junctions move in exact pairs
        adapter = getattr(self.geometry, "adapter", None)
        region_map = getattr(adapter, "regions", None) is not None
        if check_bool(fix_junctions, "fix_junctions") and not region_map:
            raise ValueError("`fix_junctions` applies to region maps: give `regions` (the "
                             "(left, right) labels of every entity, from "
                             "`interfaces_from_labels(image)`)")
        self._region_map = (JunctionPairs(adapter, self.kernels, self.relax) if region_map
                            else None)
        self._pairs = self._region_map if region_map and not fix_junctions else None
        self._start()

    def sweep(self):
        """One sweep; on a region map its entry holds ``region_drift``, the worst
        relative change of a region's area since the input (also as ``drift``;
        ``area`` is the regions' total) and ``skipped``, the junctions held since
        their pairs made chains meet."""
        entry = super().sweep()
        if self._region_map is not None:
            if not hasattr(self, "_areas0"):
                self._areas0 = self._region_map.region_areas(self.geometry._initial)[1]
            areas = self._region_map.region_areas(self.geometry.positions)[1]
            scale = np.maximum(np.abs(self._areas0), 1e-300)
            entry["region_drift"] = float(np.max(np.abs(areas - self._areas0) / scale)
                                          ) if len(areas) else 0.0
            # the areas of a map are its regions': their sum and their worst drift
            # (what the chains enclose about the origin means nothing here)
            entry["area"] = float(areas.sum())
            entry["drift"] = entry["region_drift"]
            entry["skipped"] = (int((~self._pairs.active).sum()) if self._pairs is not None
                                else 0)  # junctions held where chains met
        return entry

    def _chains(self):
        s = self.schedule
        self._kernel()(self.geometry.positions, s.order, s.offsets, self._prev, self._next,
                       self._cols, self._whole, self.relax, self.guard, self._moved, self._rejected)
        return (self._moved.max() if len(self._moved) else 0.0), int(self._rejected.sum())

    def _sweep(self):
        if self._region_map is None:
            return self._chains()
        # a region map: chains, then junction pairs; a sweep that makes two chains
        # meet is undone exactly and done again with the junctions there held, and
        # if the chains alone still meet, undone and the run ends there
        P = self.geometry.positions
        saved = P.copy()
        for attempt in range(2):
            moved, rejected = self._chains()
            if self._pairs is not None:
                m, r = self._pairs.sweep(P, self.geometry.movable)
                moved, rejected = max(moved, m), rejected + r
            # in world coordinates, as written: two points apart by a rounding step
            # in the working frame may land on one another there
            bad = self._region_map.crossing_points(self.geometry.absolute())
            if not len(bad):
                return moved, rejected
            P[...] = saved
            if attempt == 0 and self._pairs is not None:
                self._pairs.hold(bad)
                continue
            break
        self.converged = True
        return 0.0, rejected


@serves("area-node")
class AreaNodeSmoother(_AreaSmoother):
    """
    Single-node area-conserving smoothing of curves (thesis Alg 2).

    Point X1 with neighbours X0, X2 moves parallel to the chord X0X2 to the foot of
    the chord's perpendicular bisector: ``X1 <- (X0 + X2) / 2 + (2A / |c|^2) c_perp``
    with ``c = X2 - X0``, ``c_perp = (-c_y, c_x)`` and ``2A = c_perp . (X1 - X0)``,
    so the signed area of the triangle X0 X1 X2, and of the loop, is unchanged.

    Parameters
    ----------
    geometry : trimesh.path.Path2D or CurveTable
    fixed : (k,) int or (n,) bool, optional
      Path vertices (indices into ``path.vertices``) that must not move.
    relax : float in (0, 1]
      Fraction of the move toward the target; any fraction conserves.
    guard : bool
      Skip a move that would make a moved segment cross a segment up to
      ``GUARD_REACH`` (3) steps away along the curve (or any of a shorter loop).
    backend : {"auto", "numba", "numpy"}

    Notes
    -----
    Moves are tangential only: a regular star is left unchanged (thesis Remark 3.2);
    use :class:`AreaEdgeSmoother` for that.
    """

    method = "area-node"
    _run = 1  # points moved by one operation

    def _schedule(self):
        c = self.geometry.curves
        active = self.geometry.movable & (c.prev >= 0) & (c.next >= 0)
        return schedule.curve_node_schedule(c, active)

    def _kernel(self):
        return self.kernels.sweep_area_node


# TSUR 2-D is the curve edge relaxation (thesis Alg 6 = Alg 3): one class
@serves("tsur", "curve")
@serves("area-edge")
class AreaEdgeSmoother(_AreaSmoother):
    """
    Edge-relaxation area-conserving smoothing of curves (thesis Alg 3 =
    TSUR 2-D, Alg 6).

    In the window X0 X1 X2 X3, X1 and X2 move to 1/3 and 2/3 along the chord X0X3 at
    the common height ``h = 3A / (2 |X3 - X0|)`` above it, with A the signed area of
    the quadrilateral X0 X1 X2 X3, which the trapezoid keeps. With ``relax`` < 1
    both points go that fraction of the way and then shift together along the chord
    normal by the amount that restores the area exactly (the area is linear in it).
    Parameters as :class:`AreaNodeSmoother`.
    """

    method = "area-edge"
    _run = 2

    def _schedule(self):
        c = self.geometry.curves
        mov = self.geometry.movable
        k2 = c.next
        ok = mov & (k2 >= 0)
        ok[ok] &= mov[k2[ok]]
        # the window needs a fixed point before and after: X0 = prev(k), X3 = next(k2)
        ok &= c.prev >= 0
        ok[ok] &= c.next[k2[ok]] >= 0
        # four distinct points
        ok &= ~(c.closed[c.curve_of_point] & (c.sizes[c.curve_of_point] < 4))
        return schedule.curve_edge_schedule(c, ok)

    def _kernel(self):
        return self.kernels.sweep_area_edge


def smooth_polygon_3d(points, method="area-edge", sweeps=10, fixed=None, relax=1.0,
                      guard=True, backend="auto", closed=True, rtol=1e-9):
    """
    Area-conserving smoothing of a planar polygon in 3-D (thesis section 3.3).

    The polygon is mapped to 2-D coordinates in its plane (basis n, u, v), smoothed
    there, and mapped back; the result stays in the plane and keeps its signed area.

    Parameters
    ----------
    points : (p, 3) float
      The polygon's points in order (closed: the first point is not repeated).
    method : {"area-node", "area-edge", "tsur"}
    sweeps : int
    fixed : (k,) int, optional
      Indices of points that must not move.
    closed : bool
      False for an open polyline (its end points stay).
    rtol : float
      Largest distance from the plane allowed, relative to the polygon's size.

    Returns
    -------
    points : (p, 3) float64

    Examples
    --------
    >>> import numpy as np, trimesh_conserve as tc
    >>> tri = np.array([[1., 1, 1], [3, 3, 2], [2, 3, -1]])
    >>> out = tc.smooth_polygon_3d(tri, "area-node", sweeps=1, fixed=[0, 2])
    >>> np.round(out[1], 3)   # thesis Example 3.1, orientation kept
    array([3.056, 3.111, 1.889])
    """
    x = np.array(points, dtype=np.float64)
    if x.ndim == 2 and x.shape[1] == 2:
        raise ValueError("`points` are 2-D: smooth them with a Path2D or CurveTable instead")
    if x.ndim == 2 and closed and len(x) > 3 and np.array_equal(x[0], x[-1]):
        x = x[:-1]  # tolerate a repeated first point
    classes = {"area-node": AreaNodeSmoother, "area-edge": AreaEdgeSmoother,
               "tsur": AreaEdgeSmoother}
    if method not in classes:
        raise ValueError(
            f"`method` for a polygon must be one of {sorted(classes)}, got {method!r}")
    sweeps = check_sweeps(sweeps)
    origin, basis = plane_basis(x, rtol=rtol)
    uv = to_plane(x, origin, basis)
    curves = CurveTable(uv, [0, len(uv)], [bool(closed)])
    s = classes[method](curves, fixed=fixed, relax=relax, guard=guard, backend=backend)
    s.run(sweeps)
    # write back the in-plane displacement: unmoved points stay bit for bit
    return x + from_plane(s.positions - uv, np.zeros(3), basis)
