"""
The set-up of what a smoother works on, apart from the sweep loop.

A *geometry* holds the working copy of the positions, the tables, and the masks
that say which points may move: boundaries, ``fixed`` points, creases (with
``feature_angle``), pinned non-manifold edges. It validates the input once, here.

Input kinds have one name everywhere (registry keys, reports, messages;
:data:`trimesh_conserve.registry.KINDS`):

* ``"surface"``: a ``trimesh.Trimesh`` (:class:`SurfaceGeometry`);
* ``"curve"``: a ``trimesh.path.Path2D`` or a :class:`~trimesh_conserve.CurveTable`
  (:class:`CurveGeometry`);
* ``"regions"``: a ``trimesh.Trimesh`` with ``regions``
  (:class:`~trimesh_conserve.regions.RegionGeometry`, built by the region smoothers).
"""

import numpy as np
import scipy.sparse as sp
import trimesh
from scipy.sparse.csgraph import connected_components
from trimesh.path import Path2D

from . import checks
from .adapters import MeshAdapter, PathAdapter
from .kernels import get_backend
from .options import check_feature_angle, check_indices
from .registry import KINDS, wrong_kind
from .tables import CurveTable

__all__ = ["SurfaceGeometry", "CurveGeometry", "make_geometry", "input_kind",
           "not_a_geometry", "KINDS"]


def not_a_geometry(obj):
    """The ValueError for an object that is neither a Trimesh nor a Path2D."""
    return ValueError(
        f"cannot smooth a {type(obj).__name__}: pass a trimesh.Trimesh or a "
        "trimesh.path.Path2D (a trimesh.Scene: `tc.smooth(scene)` smooths each of its "
        "meshes, or `scene.to_mesh()` merges them; a planar Path3D: `path.to_2D()[0]`; "
        "a polygon in space: `smooth_polygon_3d`)")


def input_kind(obj):
    """``"surface"``, ``"curve"`` or ``"regions"`` for what a user passes."""
    if getattr(obj, "kind", None) == "regions" and hasattr(obj, "regions"):
        return "regions"
    if isinstance(obj, (trimesh.Trimesh, MeshAdapter, SurfaceGeometry)):
        return "surface"
    if isinstance(obj, Path2D) or isinstance(obj, (CurveTable, CurveGeometry)) or (
            getattr(obj, "kind", None) == "curve" and hasattr(obj, "to_path2d")):
        return "curve"  # the last: an adapter of a region map (regions.plane)
    raise not_a_geometry(obj)


class SurfaceGeometry:
    """
    A triangle surface ready for smoothing.

    Attributes
    ----------
    adapter : MeshAdapter
    table : SurfaceTable
    origin : (3,) float64
      The local origin: the centroid of the input's welded vertices.
    positions : (n, 3) float64
      Working copy of the welded vertex positions relative to ``origin``, updated
      by the smoothers (:meth:`absolute` gives world coordinates).
    movable : (n,) bool
      May move at all: not on a boundary, not pinned by ``fixed``, not a crease
      corner or end, not isolated, not on a pinned non-manifold edge.
    crease_n0, crease_n1 : (n,) int64
      Crease neighbours of vertices on exactly two crease edges, else -1.
    unconstrained : (n,) bool
      Movable and off the creases, so free to move in any direction: only these
      take part in edge operations (a movable crease vertex moves along its crease
      only, by node operations).
    """

    kind = "surface"
    quantity_name = "volume"

    def __init__(self, mesh, fixed=None, feature_angle=None, weld=True, non_manifold="raise"):
        adapter = (mesh if isinstance(mesh, MeshAdapter)
                   else MeshAdapter(mesh, weld=weld, non_manifold=non_manifold))
        table = adapter.table
        self.adapter = adapter
        self.table = table
        # work relative to a local origin (the centroid): far from the world origin
        # (UTM, 1e6 and more) absolute coordinates would round every move
        self.origin = adapter.vertices.mean(axis=0)
        self._source = adapter.vertices
        self._initial = adapter.vertices - self.origin
        self.positions = self._initial.copy()
        n = table.n_vertices
        movable = (~table.boundary_vertices & ~table.isolated_vertices
                   & ~table.nonmanifold_vertices)
        if fixed is not None:
            movable[adapter.map_vertex_indices(fixed)] = False
        self.feature_angle = check_feature_angle(feature_angle)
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
        self.unconstrained = movable & (self.crease_n0 < 0)
        k = get_backend("auto")
        self.mean_edge_length = float(k.mean_edge_length(self.positions, table.edges))
        if table.is_closed:
            vol = self.quantity(k)
            if vol < 0:
                raise self._inside_out(vol)

    def _inside_out(self, vol):
        """The ValueError for a closed mesh with a negative volume, naming the bodies."""
        t = self.table
        n = t.n_vertices
        graph = sp.csr_matrix((np.ones(len(t.vv_indices)), t.vv_indices, t.vv_offsets),
                              shape=(n, n))
        count, label = connected_components(graph, directed=False)
        P, f = self.positions, t.faces
        cone = np.einsum("ij,ij->i", P[f[:, 0]], np.cross(P[f[:, 1]], P[f[:, 2]])) / 6.0
        body = label[f[:, 0]]
        volumes = np.bincount(body, weights=cone, minlength=count)
        faces = np.bincount(body, minlength=count)
        bad = np.flatnonzero(volumes < 0)
        if count == 1 or len(bad) == count:
            return ValueError(
                f"the closed mesh encloses a negative volume ({vol:.6g}): its faces "
                "point inwards; call `mesh.invert()` first")
        k = int(bad[np.argmax(np.abs(volumes[bad]))])
        first = int(np.flatnonzero(body == k)[0])
        return ValueError(
            f"the closed mesh encloses a negative volume ({vol:.6g}): {len(bad)} of its "
            f"{count} bodies point inwards, the largest the body holding face {first} "
            f"({faces[k]} faces, volume {volumes[k]:.6g}); `mesh.invert()` would flip the "
            "good bodies too. Flip only that body: `bodies = mesh.split(only_watertight="
            f"False)`, invert the one with volume {volumes[k]:.6g} (`b.invert()`), then "
            "`trimesh.util.concatenate(bodies)` (or `trimesh.repair.fix_normals(mesh, "
            "multibody=True)`, which turns every body outwards, cavities too)")

    @property
    def n_points(self):
        return self.table.n_vertices

    def roughness(self, kernels=None):
        """Mean dihedral angle (degrees) of the current positions."""
        if kernels is None:
            return float(np.nanmean(self.table.dihedral_angles(self.positions)))
        t = self.table
        if not hasattr(self, "_inner_faces"):
            inner = ~t.boundary_edges & ~t.nonmanifold_edges
            self._inner_faces = (np.ascontiguousarray(t.edge_faces[inner, 0]),
                                 np.ascontiguousarray(t.edge_faces[inner, 1]))
        f0, f1 = self._inner_faces
        return float(kernels.mean_dihedral(self.positions, t.faces, f0, f1))

    def quantity(self, kernels=None, positions=None):
        """Signed (cone) volume about the initial centroid, the local origin."""
        P = self.positions if positions is None else positions
        if kernels is None:
            return checks.signed_volume(P, self.table.faces, np.zeros(3))
        return float(kernels.signed_volume(P, self.table.faces, 0.0, 0.0, 0.0))

    def absolute(self):
        """Current positions in world coordinates: the input plus the displacement."""
        return self._source + (self.positions - self._initial)

    def neighbors_csr(self):
        return self.table.vv_offsets, self.table.vv_indices

    def output(self):
        return self.adapter.to_trimesh_displaced(self.positions - self._initial)


class CurveGeometry:
    """
    Polylines ready for smoothing: from a Path2D, or a CurveTable directly.

    Attributes
    ----------
    curves : CurveTable
    origin : (d,) float64
      The local origin: the centroid of the points.
    positions : (p, d) float64
      Relative to ``origin`` (:meth:`absolute` gives world coordinates).
    movable : (p,) bool
      Not an end point of an open curve, not shared between curves, not ``fixed``.
    unconstrained : (p,) bool
      The same as ``movable`` (curves have no creases).
    """

    kind = "curve"
    quantity_name = "area"

    def __init__(self, source, fixed=None):
        if isinstance(source, CurveTable):
            self.adapter = None
            curves = source
            movable = ~curves.endpoints
            if fixed is not None:
                movable[check_indices(fixed, curves.n_points)] = False
        else:
            # a Path2D, or an adapter of one (a region map's, one curve per chain)
            self.adapter = source if hasattr(source, "to_path2d") else PathAdapter(source)
            curves = self.adapter.curves
            movable = ~curves.endpoints & ~self.adapter.shared
            if fixed is not None:
                movable[self.adapter.map_vertex_indices(fixed)] = False
        self.curves = curves
        self.origin = curves.points.mean(axis=0)
        self._source = curves.points
        self._initial = curves.points - self.origin
        self.positions = self._initial.copy()
        self.movable = movable
        self.unconstrained = movable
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

    def absolute(self):
        """Current positions in world coordinates: the input plus the displacement."""
        return self._source + (self.positions - self._initial)

    def output(self):
        if self.adapter is None:
            return self.absolute()
        return self.adapter.to_path2d(self.absolute())


def make_geometry(obj, smoother, fixed=None, feature_angle=None, weld=True,
                  non_manifold="raise"):
    """
    Wrap a Trimesh, Path2D or CurveTable for the smoother class ``smoother``.

    Raises
    ------
    ValueError
      When ``smoother`` does not work on this kind of input (the message of
      :func:`trimesh_conserve.registry.wrong_kind`), or for an option that does not
      apply to it.
    """
    kind = input_kind(obj)
    if kind not in smoother.kinds:
        raise wrong_kind(smoother, kind)
    if isinstance(obj, (SurfaceGeometry, CurveGeometry)) or kind == "regions":
        return obj
    if kind == "surface":
        return SurfaceGeometry(obj, fixed=fixed, feature_angle=feature_angle, weld=weld,
                               non_manifold=non_manifold)
    if feature_angle is not None:
        raise ValueError("`feature_angle` applies to meshes only; pin curve points with `fixed`")
    return CurveGeometry(obj, fixed=fixed)
