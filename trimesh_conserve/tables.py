"""
Neighbourhood tables: plain read-only arrays built once per mesh or curve set.

Every smoother reads its topology from one of these tables. They are built with
vectorised numpy (sorting, ``np.unique``, CSR offsets); nothing here loops over
elements in Python.

Index conventions (surfaces)
----------------------------
* Half-edge ``h = 3 * f + k`` runs from ``faces[f, k]`` to ``faces[f, (k + 1) % 3]``.
  ``twin[h]`` is the half-edge running the other way in the neighbouring face,
  ``-1`` on a boundary.
* ``edges[e]`` is a unique undirected edge with ``edges[e, 0] < edges[e, 1]``;
  ``halfedge_edge[h]`` is the edge that half-edge ``h`` lies on.
* ``edge_wings[e, 0]`` is the vertex opposite edge ``e`` in the face that holds the
  half-edge ``edges[e, 0] -> edges[e, 1]``; ``edge_wings[e, 1]`` the vertex opposite in
  the face holding ``edges[e, 1] -> edges[e, 0]``; ``-1`` where that face does not
  exist (boundary). ``edge_faces`` uses the same convention for the faces.
* Vertex -> faces in CSR form: the faces around vertex ``i`` are
  ``vf_faces[vf_offsets[i]:vf_offsets[i + 1]]``; for each such slot ``vf_next`` and
  ``vf_prev`` are the two other corners in winding order, so that
  ``(i, vf_next[s], vf_prev[s])`` is a cyclic rotation of the face.
* Vertex -> neighbours in CSR form: ``vv_indices[vv_offsets[i]:vv_offsets[i + 1]]``,
  sorted ascending.

Index conventions (curves)
--------------------------
``points`` holds every curve's points in one array (the ragged layout of
``shapely.to_ragged_array``): curve ``c`` is ``points[offsets[c]:offsets[c + 1]]``.
A closed curve does not repeat its first point; ``closed[c]`` tells which.
"""

import numpy as np

from .arrays import csr_from_pairs
from .kernels import have_numba, layer, tables_numpy
from .options import check_backend, check_non_manifold

__all__ = ["SurfaceTable", "CurveTable"]


def _readonly(*arrays):
    for a in arrays:
        a.flags.writeable = False


class SurfaceTable:
    """
    Half-edge and neighbourhood arrays of a triangle surface.

    Parameters
    ----------
    faces : (m, 3) int
      Consistently wound triangles.
    n_vertices : int
      Number of vertices the faces index into.
    non_manifold : {"raise", "pin"}
      What to do with edges shared by more than two faces: raise, or record them
      (smoothers then hold their end points fixed).
    backend : {"auto", "numba", "numpy"}
      Build with one compiled pass (numba, when installed) or with vectorised
      sorting (numpy); both give the same arrays.

    Index arrays are int32 (int64 when a mesh has 2**31 or more half-edges), so that
    a million-vertex mesh's tables take about 200 MB.

    Attributes
    ----------
    faces : (m, 3) int
    twin : (3m,) int
      Opposite half-edge, -1 on a boundary.
    halfedge_edge : (3m,) int
      Unique edge of each half-edge.
    edges : (e, 2) int
      Unique edges, ``edges[:, 0] < edges[:, 1]``.
    edge_wings : (e, 2) int
      Opposite ("wing") vertices, see the module docstring; -1 on a boundary.
    edge_faces : (e, 2) int
      Faces on either side in the same convention; -1 on a boundary.
    boundary_edges : (e,) bool
    boundary_vertices : (n,) bool
    nonmanifold_edges, nonmanifold_vertices : bool
      Edges with more than two faces (only with ``non_manifold="pin"``; their
      twins, wings and faces are -1) and their end points.
    vf_offsets : (n + 1,) int
    vf_faces, vf_next, vf_prev : (3m,) int
    vv_offsets : (n + 1,) int
    vv_indices : (2e,) int
    degree : (n,) int
      Number of neighbours of every vertex.

    Raises
    ------
    ValueError
      For out-of-range indices, degenerate faces (a repeated index), edges shared by
      more than two faces, or inconsistent winding.
    """

    def __init__(self, faces, n_vertices, non_manifold="raise", backend="auto"):
        non_manifold = check_non_manifold(non_manifold)
        faces = np.asarray(faces)
        n = int(n_vertices)
        it = np.int32 if max(3 * len(faces), n) < 2 ** 31 - 1 else np.int64
        self.index_dtype = np.dtype(it)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"`faces` must have shape (m, 3), got {faces.shape}")
        if len(faces) == 0:
            raise ValueError("the mesh has no faces: there is nothing to smooth")
        if faces.min() < 0 or faces.max() >= n:
            raise ValueError(
                f"face indices must lie in [0, {n}), got [{faces.min()}, {faces.max()}]: "
                "remove faces that reference missing vertices "
                "(`mesh.update_faces(mesh.unique_faces())` or rebuild the mesh)"
            )
        repeated = (
            (faces[:, 0] == faces[:, 1])
            | (faces[:, 1] == faces[:, 2])
            | (faces[:, 2] == faces[:, 0])
        )
        if repeated.any():
            raise ValueError(
                f"{int(repeated.sum())} faces repeat a vertex (e.g. face "
                f"{int(np.flatnonzero(repeated)[0])}): remove them with "
                "`mesh.update_faces(mesh.nondegenerate_faces())`"
            )
        faces = np.ascontiguousarray(faces, dtype=it)
        self.faces = faces
        self.n_vertices = n
        # an edge run twice in the same direction: the faces around it are not wound
        # consistently, and a vertex's ring vectors no longer add up to the gradient of
        # the enclosed volume, so no move there could keep it exactly
        a = faces.astype(np.int64)
        directed = np.concatenate((a[:, 0] * n + a[:, 1], a[:, 1] * n + a[:, 2],
                                   a[:, 2] * n + a[:, 0]))
        uniq, counts_d = np.unique(directed, return_counts=True)
        twice = uniq[counts_d > 1]
        # raised below by the construction (with non_manifold="raise"); held fixed with
        # "pin", whatever the construction counts for such an edge
        self._misoriented = np.column_stack((twice // n, twice % n))
        backend = check_backend(backend)
        pin = non_manifold == "pin"
        built = None
        if backend == "numba" or (backend == "auto" and have_numba()):
            built = layer("tables", "numba").build_surface_tables(faces, n, pin)
            if built[0] != 0:
                built = None  # the numpy construction names the problem
        if built is None:
            built = tables_numpy.build_surface_tables(faces, n, pin)
        self._finish(n, *built[1:])

    def _finish(self, n, vf_offsets, vf_faces, vf_next, vf_prev, vv_offsets, vv_indices,
                edges, halfedge_edge, twin, edge_wings, edge_faces, counts):
        nonmanifold_edges = counts > 2
        boundary_edges = counts == 1
        boundary_vertices = np.zeros(n, dtype=bool)
        boundary_vertices[edges[boundary_edges].ravel()] = True
        nonmanifold_vertices = np.zeros(n, dtype=bool)
        nonmanifold_vertices[edges[nonmanifold_edges].ravel()] = True
        # edges run twice in one direction count as non-manifold: their vertices are held
        bad = getattr(self, "_misoriented", np.zeros((0, 2), dtype=np.int64))
        if len(bad):
            key = np.sort(bad, axis=1)
            pos = np.searchsorted(edges[:, 0].astype(np.int64) * n + edges[:, 1],
                                  key[:, 0] * n + key[:, 1])
            nonmanifold_edges = nonmanifold_edges.copy()
            nonmanifold_edges[np.clip(pos, 0, len(edges) - 1)] = True
            nonmanifold_vertices[bad.ravel()] = True
        self.twin = twin
        self.halfedge_edge = halfedge_edge
        self.edges = edges
        self.edge_wings = edge_wings
        self.edge_faces = edge_faces
        self.boundary_edges = boundary_edges
        self.boundary_vertices = boundary_vertices
        self.nonmanifold_edges = nonmanifold_edges
        self.nonmanifold_vertices = nonmanifold_vertices
        self.vf_offsets = vf_offsets
        self.vf_faces = vf_faces
        self.vf_next = vf_next
        self.vf_prev = vf_prev
        self.vv_offsets = vv_offsets
        self.vv_indices = vv_indices
        self.degree = np.diff(vv_offsets)
        self.isolated_vertices = self.degree == 0
        _readonly(
            self.faces, twin, halfedge_edge, edges, edge_wings, edge_faces,
            boundary_edges, boundary_vertices, nonmanifold_edges, nonmanifold_vertices,
            vf_offsets, vf_faces, vf_next, vf_prev, vv_offsets, vv_indices, self.degree,
            self.isolated_vertices,
        )

    @property
    def n_faces(self):
        return len(self.faces)

    @property
    def n_edges(self):
        return len(self.edges)

    @property
    def is_closed(self):
        """True when every edge has exactly two faces."""
        return not bool(self.boundary_edges.any() or self.nonmanifold_edges.any())

    def dihedral_angles(self, vertices):
        """
        Angle in degrees between the normals of the two faces of every edge.

        0 for a flat edge, 180 for a fold; NaN on boundary edges.

        Parameters
        ----------
        vertices : (n, 3) float

        Returns
        -------
        angles : (e,) float64
        """
        v = np.asarray(vertices, dtype=np.float64)
        tri = v[self.faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(normals, axis=1)
        normals /= np.where(norm > 0, norm, 1.0)[:, None]
        angles = np.full(self.n_edges, np.nan)
        inner = ~self.boundary_edges & ~self.nonmanifold_edges
        f0 = self.edge_faces[inner, 0]
        f1 = self.edge_faces[inner, 1]
        cos = np.einsum("ij,ij->i", normals[f0], normals[f1])
        angles[inner] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return angles

    def crease_edges(self, vertices, feature_angle):
        """
        Edges whose dihedral angle exceeds ``feature_angle`` degrees.

        Returns
        -------
        crease : (e,) bool
        """
        angles = self.dihedral_angles(vertices)
        with np.errstate(invalid="ignore"):
            return np.nan_to_num(angles, nan=0.0) > float(feature_angle)

    def crease_vertices(self, crease):
        """
        Classify vertices by the number of crease edges they touch.

        Parameters
        ----------
        crease : (e,) bool
          Crease flags, e.g. from :meth:`crease_edges`.

        Returns
        -------
        count : (n,) int64
          Crease edges at each vertex: 0 free, 2 on a crease line (moves along it),
          1 or more than 2 a corner or crease end (fixed).
        """
        ends = self.edges[np.asarray(crease, dtype=bool)].ravel()
        return np.bincount(ends, minlength=self.n_vertices).astype(np.int64)

    def crease_neighbors(self, crease):
        """
        The two crease neighbours of every vertex on exactly two crease edges.

        Returns
        -------
        vertices : (k,) int64
          Vertices with exactly two crease edges.
        neighbors : (k, 2) int64
          Their neighbours along the crease.
        """
        crease = np.asarray(crease, dtype=bool)
        count = self.crease_vertices(crease)
        ce = self.edges[crease]
        a = np.concatenate((ce[:, 0], ce[:, 1]))
        b = np.concatenate((ce[:, 1], ce[:, 0]))
        keep = count[a] == 2
        a, b = a[keep], b[keep]
        order = np.argsort(a * self.n_vertices + b, kind="stable")
        a, b = a[order], b[order]
        return a[0::2].astype(np.int64), np.column_stack((b[0::2], b[1::2])).astype(np.int64)


#: how many segments away the curve guard looks for crossings
GUARD_REACH = 5


class CurveTable:
    """
    Many polylines in one ragged array.

    Parameters
    ----------
    points : (p, 2) or (p, 3) float
      Every curve's points, one after the other.
    offsets : (c + 1,) int
      Curve ``c`` is ``points[offsets[c]:offsets[c + 1]]``.
    closed : (c,) bool
      True for a closed loop (its first point is not repeated at the end).

    Attributes
    ----------
    points : (p, d) float64
    offsets : (c + 1,) int64
    closed : (c,) bool
    curve_of_point : (p,) int64
    prev, next : (p,) int64
      Global index of the previous / next point along the curve; -1 past the end of
      an open curve.
    endpoints : (p,) bool
      First and last points of open curves.
    """

    def __init__(self, points, offsets, closed):
        points = np.array(points, dtype=np.float64)
        offsets = np.asarray(offsets, dtype=np.int64)
        closed = np.asarray(closed, dtype=bool)
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise ValueError(f"`points` must have shape (p, 2) or (p, 3), got {points.shape}")
        if offsets.ndim != 1 or len(offsets) != len(closed) + 1:
            raise ValueError("`offsets` must have one more entry than `closed`")
        if offsets[0] != 0 or offsets[-1] != len(points) or np.any(np.diff(offsets) < 0):
            raise ValueError("`offsets` must rise from 0 to the number of points")
        if not np.isfinite(points).all():
            raise ValueError(
                "curve coordinates contain NaN or inf: remove or repair those points"
            )
        sizes = np.diff(offsets)
        short = (closed & (sizes < 3)) | (~closed & (sizes < 2))
        if short.any():
            raise ValueError(
                f"curve {int(np.argmax(short))} has too few points "
                "(a closed loop needs 3, an open polyline 2): drop it first"
            )
        p = len(points)
        curve = np.repeat(np.arange(len(sizes)), sizes)
        local = np.arange(p) - offsets[curve]
        size = sizes[curve]
        start = offsets[curve]
        is_closed = closed[curve]
        prev = np.where(local > 0, np.arange(p) - 1, np.where(is_closed, start + size - 1, -1))
        nxt = np.where(local < size - 1, np.arange(p) + 1, np.where(is_closed, start, -1))
        endpoints = ~is_closed & ((local == 0) | (local == size - 1))

        self.points = points
        self.offsets = offsets
        self.closed = closed
        self.sizes = sizes
        self.curve_of_point = curve
        self.local_index = local
        self.prev = prev
        self.next = nxt
        self.endpoints = endpoints
        _readonly(points, offsets, closed, sizes, curve, local, prev, nxt, endpoints)

    @property
    def n_curves(self):
        return len(self.closed)

    @property
    def n_points(self):
        return len(self.points)

    @property
    def dimension(self):
        return self.points.shape[1]

    def neighbors_csr(self):
        """
        Point -> neighbour CSR (``offsets``, ``indices``) along the curves.

        End points of open curves have one neighbour; points of closed loops two.
        """
        p = self.n_points
        src = np.concatenate((np.arange(p), np.arange(p)))
        dst = np.concatenate((self.prev, self.next))
        keep = dst >= 0
        return csr_from_pairs(src[keep], dst[keep], p)

    def signed_areas(self, points=None):
        """
        Shoelace signed area of every curve (counter-clockwise positive).

        For an open curve it is the area between the curve and its chord from the
        last point back to the first.

        Parameters
        ----------
        points : (p, 2) float, optional
          Positions to use instead of ``self.points``.

        Returns
        -------
        areas : (c,) float64
        """
        x = self.points if points is None else np.asarray(points, dtype=np.float64)
        if x.shape[1] != 2:
            raise ValueError("signed areas are defined for 2-D curves")
        # wrap every curve back to its first point (the chord for open curves)
        nxt = np.where(self.next >= 0, self.next, self.offsets[self.curve_of_point])
        # relative to the curve's first point, for round-off
        origin = x[self.offsets[:-1]][self.curve_of_point]
        a = x - origin
        b = x[nxt] - origin
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        return 0.5 * np.bincount(self.curve_of_point, weights=cross, minlength=self.n_curves)

    def guard_window(self, run, reach=GUARD_REACH):
        """
        The points near every window that the curve guard reads.

        A window moves ``run`` consecutive points (1: node, 2: edge) starting at
        point ``k``. Its neighbourhood is ``reach + 1`` points on either side along
        the curve, so every moved segment is tested against the segments up to
        ``reach`` steps away; a loop too short for that is taken whole, closed by a
        segment from its last column back to its first.

        Parameters
        ----------
        run : {1, 2}
        reach : int

        Returns
        -------
        cols : (p, 2 * (reach + 1) + run) int32
          Point indices along the curve, by first moved point: the moved points at
          columns ``reach + 1 .. reach + run``; -1 past an open end (or padding).
        whole : (p,) int8
          1 where the row is a whole short loop: then its last valid column joins
          its first valid one.
        """
        side = reach + 1
        width = 2 * side + run
        n = self.n_points
        k = np.arange(n)
        prev = np.append(self.prev, -1)   # index -1 stays -1
        nxt = np.append(self.next, -1)
        last = k if run == 1 else nxt[k]
        back, fwd = [prev[k]], [nxt[last]]
        for _ in range(side - 1):
            back.append(prev[back[-1]])
            fwd.append(nxt[fwd[-1]])
        run_cols = [k] if run == 1 else [k, last]
        cols = np.column_stack(back[::-1] + run_cols + fwd)
        size = self.sizes[self.curve_of_point]
        whole = self.closed[self.curve_of_point] & (size < width)
        if whole.any():
            # the whole loop: (size - run) // 2 points before the window, the rest after
            j = np.arange(width)[None, :]
            nb = ((size[whole] - run) // 2)[:, None]
            nf = (size[whole] - run)[:, None] - nb
            keep = (j >= side - nb) & (j < side + run + nf)
            cols[whole] = np.where(keep, cols[whole], -1)
        return np.ascontiguousarray(cols, dtype=np.int32), whole.astype(np.int8)
