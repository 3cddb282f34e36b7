"""
What every smoother shares: the geometry it works on, the sweep loop, the history.

A smoother precomputes once in its constructor (tables, schedule), ``sweep()`` does
one sweep, ``run(sweeps, tol)`` loops and records one history entry per sweep, and
``to_trimesh()`` / ``to_path2d()`` write a new object. The input is never modified.
"""

import time

import numpy as np
import trimesh

from .. import checks
from ..adapters import MeshAdapter, PathAdapter
from ..kernels import backend_name, get_backend
from ..tables import CurveTable

__all__ = ["Smoother", "SurfaceGeometry", "CurveGeometry", "make_geometry"]


def _is_path2d(obj):
    try:
        from trimesh.path import Path2D
    except Exception:  # pragma: no cover - trimesh.path needs networkx/shapely
        return False
    return isinstance(obj, Path2D)


class SurfaceGeometry:
    """
    A triangle surface ready for smoothing.

    Attributes
    ----------
    adapter : MeshAdapter
    table : SurfaceTable
    positions : (n, 3) float64
      Working copy of the welded vertex positions, updated by the smoothers.
    movable : (n,) bool
      Not on a boundary, not pinned by ``fixed``, not a crease corner, not isolated.
    crease_n0, crease_n1 : (n,) int64
      Crease neighbours of vertices on exactly two crease edges, else -1.
    free : (n,) bool
      Movable and not on a crease: these vertices take part in edge operations.
    """

    kind = "surface"
    quantity_name = "volume"

    def __init__(self, mesh, fixed=None, feature_angle=None, weld=True, non_manifold="raise"):
        adapter = (mesh if isinstance(mesh, MeshAdapter)
                   else MeshAdapter(mesh, weld=weld, non_manifold=non_manifold))
        table = adapter.table
        self.adapter = adapter
        self.table = table
        self.positions = adapter.vertices.copy()
        n = table.n_vertices
        movable = (~table.boundary_vertices & ~table.isolated_vertices
                   & ~table.nonmanifold_vertices)
        if fixed is not None:
            movable[adapter.map_vertex_indices(fixed)] = False
        self.feature_angle = checks.check_feature_angle(feature_angle)
        self.crease_n0 = np.full(n, -1, dtype=np.int64)
        self.crease_n1 = np.full(n, -1, dtype=np.int64)
        self.crease_edges = np.zeros(table.n_edges, dtype=bool)
        if self.feature_angle is not None:
            crease = table.crease_edges(self.positions, self.feature_angle)
            count = table.crease_vertices(crease)
            # crease ends and corners stay fixed
            movable &= (count == 0) | (count == 2)
            v, nb = table.crease_neighbors(crease)
            self.crease_n0[v] = nb[:, 0]
            self.crease_n1[v] = nb[:, 1]
            self.crease_edges = crease
        self.movable = movable
        self.free = movable & (self.crease_n0 < 0)
        self.origin = self.positions.mean(axis=0)
        k = get_backend("auto")
        self.mean_edge_length = float(k.mean_edge_length(self.positions, table.edges))
        if table.is_closed:
            vol = self.quantity(k)
            if vol < 0:
                raise ValueError(
                    f"the closed mesh encloses a negative volume ({vol:.6g}): its faces "
                    "point inwards; call `mesh.invert()` (or `mesh.fix_normals()`) first"
                )

    @property
    def n_points(self):
        return self.table.n_vertices

    def roughness(self):
        """Mean dihedral angle (degrees) of the current positions."""
        return float(np.nanmean(self.table.dihedral_angles(self.positions)))

    def quantity(self, kernels=None, positions=None):
        """Signed (cone) volume about the initial centroid."""
        P = self.positions if positions is None else positions
        if kernels is None:
            return checks.signed_volume(P, self.table.faces, self.origin)
        o = self.origin
        return float(kernels.signed_volume(P, self.table.faces, o[0], o[1], o[2]))

    def neighbors_csr(self):
        return self.table.vv_offsets, self.table.vv_indices

    def output(self):
        return self.adapter.to_trimesh(self.positions)


class CurveGeometry:
    """
    Polylines ready for smoothing: from a Path2D, or a CurveTable directly.

    Attributes
    ----------
    curves : CurveTable
    positions : (p, d) float64
    movable : (p,) bool
      Not an end point of an open curve, not shared between curves, not ``fixed``.
    """

    kind = "curve"
    quantity_name = "area"

    def __init__(self, source, fixed=None):
        if isinstance(source, CurveTable):
            self.adapter = None
            curves = source
            movable = ~curves.endpoints
            if fixed is not None:
                movable[checks.check_indices(fixed, curves.n_points)] = False
        else:
            self.adapter = PathAdapter(source)
            curves = self.adapter.curves
            movable = ~curves.endpoints & ~self.adapter.shared
            if fixed is not None:
                movable[self.adapter.map_vertex_indices(fixed)] = False
        self.curves = curves
        self.positions = curves.points.copy()
        self.movable = movable
        self.free = movable
        seg = self.positions[curves.next[curves.next >= 0]] - self.positions[curves.next >= 0]
        self.mean_edge_length = float(np.linalg.norm(seg, axis=1).mean()) if len(seg) else 0.0

    @property
    def n_points(self):
        return self.curves.n_points

    def roughness(self):
        """Mean turning angle (degrees) of the current positions."""
        c, P = self.curves, self.positions
        angles = [checks.turning_angles(P[a:b], closed=bool(k))
                  for a, b, k in zip(c.offsets[:-1], c.offsets[1:], c.closed)]
        a = np.concatenate(angles) if angles else np.zeros(0)
        return float(np.degrees(a.mean())) if len(a) else 0.0

    def quantity(self, kernels=None, positions=None):
        """Per-curve signed areas (2-D curves only)."""
        P = self.positions if positions is None else positions
        if kernels is None or P.shape[1] != 2:
            return self.curves.signed_areas(P)
        return kernels.curve_signed_areas(P, self.curves.offsets)

    def neighbors_csr(self):
        return self.curves.neighbors_csr()

    def output(self):
        if self.adapter is None:
            return self.positions.copy()
        return self.adapter.to_path2d(self.positions)


def make_geometry(obj, kinds, method, fixed=None, feature_angle=None, weld=True,
                  non_manifold="raise"):
    """Wrap a Trimesh, Path2D or CurveTable, checking the method applies to it."""
    if isinstance(obj, (SurfaceGeometry, CurveGeometry)):
        geo = obj
    elif isinstance(obj, (trimesh.Trimesh, MeshAdapter)):
        if "surface" not in kinds:
            raise ValueError(
                f"method {method!r} smooths curves (Path2D), not meshes: use 'volume-node', "
                "'volume-edge', 'tsur' or a baseline method on a Trimesh")
        geo = SurfaceGeometry(obj, fixed=fixed, feature_angle=feature_angle, weld=weld,
                              non_manifold=non_manifold)
    elif _is_path2d(obj) or isinstance(obj, CurveTable):
        if "curve" not in kinds:
            raise ValueError(
                f"method {method!r} smooths meshes (Trimesh), not curves: use 'area-node', "
                "'area-edge', 'tsur' or a baseline method on a Path2D")
        if feature_angle is not None:
            raise ValueError("`feature_angle` applies to meshes only; pin curve points with `fixed`")
        geo = CurveGeometry(obj, fixed=fixed)
    else:
        raise checks.not_a_geometry(obj)
    if geo.kind not in kinds:
        raise ValueError(f"method {method!r} does not apply to a {geo.kind}")
    return geo


class Smoother:
    """
    Base class: the sweep loop and the history.

    Subclasses set ``method``, ``kinds`` and implement ``_sweep()``, which moves
    ``self.geometry.positions`` in place and returns ``(max_move, rejected)``.

    Attributes
    ----------
    history : list of dict
      One entry per sweep: ``sweep``, ``volume`` or ``area`` (for curves the sum of the
      curves' signed areas), ``drift`` (relative change of the conserved quantity
      since the start; for curves the largest over the curves), ``max_move``,
      ``rejected`` (moves the guard refused) and ``seconds``.
    """

    method = None
    kinds = ("surface", "curve")

    def __init__(self, geometry, *, fixed=None, feature_angle=None, relax=1.0,
                 guard=True, backend="auto", weld=True, non_manifold="raise"):
        self.geometry = make_geometry(
            geometry, self.kinds, self.method, fixed=fixed,
            feature_angle=feature_angle, weld=weld, non_manifold=non_manifold)
        self.relax = checks.check_relax(relax)
        self.guard = bool(guard)
        checks.check_backend(backend)
        self.kernels = get_backend(backend)
        self.backend = backend_name(self.kernels)
        self.history = []
        self._q0 = self._quantity()

    # -- the conserved quantity
    def _quantity(self):
        return self.geometry.quantity(self.kernels)

    def _drift(self, q):
        q0 = self._q0
        if np.ndim(q0) == 0:
            return float(abs(q - q0) / abs(q0)) if q0 != 0 else float(abs(q - q0))
        q0 = np.asarray(q0)
        scale = np.where(q0 != 0, np.abs(q0), 1.0)
        return float(np.max(np.abs(np.asarray(q) - q0) / scale)) if len(q0) else 0.0

    @property
    def positions(self):
        """Current positions (welded vertices or curve points), a copy."""
        return self.geometry.positions.copy()

    def sweep(self):
        """
        One sweep: every operation once.

        Returns
        -------
        entry : dict
          The history entry of this sweep.
        """
        t0 = time.perf_counter()
        max_move, rejected = self._sweep()
        seconds = time.perf_counter() - t0
        q = self._quantity()
        entry = {
            "sweep": len(self.history) + 1,
            self.geometry.quantity_name: float(np.sum(q)),
            "drift": self._drift(q),
            "max_move": float(max_move),
            "rejected": int(rejected),
            "seconds": seconds,
        }
        self.history.append(entry)
        return entry

    def run(self, sweeps=10, tol=None, progress=False, callback=None):
        """
        Sweep ``sweeps`` times, or until the largest move of a sweep falls below
        ``tol`` times the initial mean edge length, whichever comes first.

        Parameters
        ----------
        callback : callable, optional
          Called as ``callback(entry, smoother)`` after every sweep; it may add keys to
          the history entry.

        Returns
        -------
        self
        """
        sweeps = checks.check_sweeps(sweeps)
        tol = checks.check_tol(tol)
        limit = None if tol is None else tol * self.geometry.mean_edge_length
        bar = None
        if progress and sweeps > 1:
            from tqdm.auto import tqdm

            bar = tqdm(total=sweeps, desc=self.method, unit="sweep", leave=False)
        try:
            for _ in range(sweeps):
                entry = self.sweep()
                if callback is not None:
                    callback(entry, self)
                if bar is not None:
                    bar.update(1)
                if limit is not None and entry["max_move"] < limit:
                    break
        finally:
            if bar is not None:
                bar.close()
        return self

    def _sweep(self):  # pragma: no cover - abstract
        raise NotImplementedError

    # -- outputs
    def to_trimesh(self):
        """A new Trimesh with the smoothed positions."""
        if self.geometry.kind != "surface":
            raise ValueError("this smoother works on curves: use `to_path2d()`")
        return self.geometry.output()

    def to_path2d(self):
        """A new Path2D with the smoothed curves."""
        if self.geometry.kind != "curve":
            raise ValueError("this smoother works on a mesh: use `to_trimesh()`")
        if self.geometry.adapter is None:
            raise ValueError("this smoother was built from a CurveTable: use `.positions`")
        return self.geometry.output()

    def result(self):
        """The smoothed object: Trimesh, Path2D, or positions for a CurveTable."""
        return self.geometry.output()

    def __repr__(self):
        g = self.geometry
        return (f"{type(self).__name__}({g.kind}, {g.n_points} points, "
                f"backend={self.backend!r}, sweeps done={len(self.history)})")
