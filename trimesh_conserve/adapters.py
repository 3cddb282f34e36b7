"""
Adapters between trimesh objects and the neighbourhood tables.

* :class:`MeshAdapter`: ``Trimesh -> SurfaceTable -> Trimesh``. Vertices duplicated at
  UV seams (or normal splits) are welded by position for topology; results are written
  back as a displacement of every original vertex, so duplicates move together and a
  mesh in which nothing moved comes back bit-identical. Face and vertex order are kept.
* :class:`PathAdapter`: ``Path2D -> CurveTable -> Path2D``. Closed loops come from
  ``Path2D.paths`` (holes and islands, either orientation), open curves from the
  dangling entities. ``Line`` entities map point for point to ``Path2D.vertices``
  through ``entity.points``; ``Arc``, ``Bezier`` and ``BSpline`` entities are
  discretised with ``entity.discrete`` and come back as ``Line`` entities through the
  discretised points, so the conserved area is that of the discretised polygon.
  Open entities that meet end to end (a DXF polyline drawn as separate LINEs) are
  joined into one open curve; vertices used by more than one curve (loops that touch,
  branch points) stay fixed.

Planar polygons in 3-D and their plane are in :mod:`trimesh_conserve.planar`.

The input object is never modified.
"""

import numpy as np
import trimesh
from trimesh import grouping
from trimesh.path import Path2D
from trimesh.path.entities import Line

from .options import check_finite, check_indices
from .tables import CurveTable, SurfaceTable

__all__ = ["MeshAdapter", "PathAdapter", "morton_order", "poor_locality", "weld_digits",
           "weld_groups", "WELD_RTOL"]


def poor_locality(faces, window=1024, threshold=0.1):
    """
    True when fewer than ``threshold`` of the faces have all their vertex indices
    within ``window`` of each other: a numbering that scatters neighbours over memory
    (a shuffled export, say), which slows the kernels down two- to threefold.
    """
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        return False
    gap = np.maximum(np.abs(f[:, 0] - f[:, 1]), np.abs(f[:, 1] - f[:, 2]))
    return bool(np.mean(gap < window) < threshold)


def morton_order(points, bits=10):
    """
    Order of points along a Morton (Z-order) curve over their bounding box.

    Parameters
    ----------
    points : (n, 3) float
    bits : int
      Cells per axis are 2**bits.

    Returns
    -------
    order : (n,) int64
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = p.min(axis=0)
    span = np.maximum(p.max(axis=0) - lo, 1e-300)
    q = np.minimum(((p - lo) / span * (1 << bits)).astype(np.int64), (1 << bits) - 1)
    code = np.zeros(len(p), dtype=np.int64)
    for b in range(bits):  # interleave the bits of the three cell indices
        for axis in range(3):
            code |= ((q[:, axis] >> b) & 1) << (3 * b + axis)
    return np.argsort(code, kind="stable")


#: welding tolerance relative to the mesh's size (its largest bounding-box side)
WELD_RTOL = 1e-8


def weld_digits(points):
    """
    Decimals to which ``points`` are rounded when welding, relative to their size:
    ``WELD_RTOL`` times the largest bounding-box side (trimesh's absolute
    ``tol.merge`` = 1e-8 would merge everything on a mesh 1e-9 across).
    """
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    if not extent > 0.0:
        extent = 1.0
    return int(trimesh.util.decimal_to_digits(WELD_RTOL * extent))


def weld_groups(points, digits=None):
    """
    ``(first, inverse)`` of points that coincide to ``digits`` decimals
    (:func:`weld_digits` by default), rounded relative to their centroid: far from
    the origin (1e11 and more) absolute coordinates times 10**digits overflow int64,
    and every point would fall into one group.
    """
    points = np.asarray(points, dtype=np.float64)
    if digits is None:
        digits = weld_digits(points)
    centred = points - points.mean(axis=0) if len(points) else points
    return grouping.unique_rows(centred, digits=digits)


class MeshAdapter:
    """
    Weld a Trimesh for topology and write results back.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    weld : bool
      Merge vertices at the same position for topology: to ``digits`` decimals,
      by default :func:`weld_digits` (1e-8 of the mesh's size).
    reorder : bool or "auto"
      Number the working (welded) vertices in Morton order of their positions, for
      memory locality in the kernels; ``"auto"`` does it when the input's numbering
      is scattered (see :func:`poor_locality`). Results are written back in the
      input's order.
    non_manifold : {"raise", "pin"}
      Edges shared by more than two faces raise, or have their end points held.

    Attributes
    ----------
    mesh : trimesh.Trimesh
      The input, not modified.
    table : SurfaceTable
      Topology of the welded mesh.
    vertices : (n, 3) float64
      Welded vertex positions (the first of every group of duplicates), in the
      working order (see ``reorder``).
    welded_of_original : (N,) int64
      Maps original to welded: the welded (working) vertex of every vertex of
      ``mesh.vertices``.
    original_of_welded : (n,) int64
      Maps welded to original: one vertex of ``mesh.vertices`` for every welded
      vertex (the first of its duplicates).
    """

    def __init__(self, mesh, weld=True, digits=None, non_manifold="raise", reorder="auto"):
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(
                f"expected a trimesh.Trimesh, got {type(mesh).__name__}: load meshes with "
                "`trimesh.load(path, force='mesh')`"
            )
        original = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if len(faces) == 0:
            raise ValueError("the mesh has no faces: there is nothing to smooth")
        if original.ndim != 2 or original.shape[1] != 3:
            raise ValueError(f"mesh vertices must have shape (n, 3), got {original.shape}")
        check_finite(original, "mesh vertices")
        if faces.min() < 0 or faces.max() >= len(original):
            raise ValueError(
                f"face indices must lie in [0, {len(original)}), got "
                f"[{faces.min()}, {faces.max()}]: the faces reference missing vertices"
            )
        if weld:
            unique, inverse = weld_groups(original, digits)
            if len(unique) == len(original):  # nothing to weld
                inverse = np.arange(len(original), dtype=np.int64)
                first = inverse
            else:
                inverse = np.asarray(inverse, dtype=np.int64)
                # renumber so welded vertices keep the order of their first occurrence
                order = np.argsort(unique)
                rank = np.zeros(len(unique), dtype=np.int64)
                rank[order] = np.arange(len(unique))
                inverse = rank[inverse]
                first = np.sort(unique)
        else:
            inverse = np.arange(len(original), dtype=np.int64)
            first = inverse
        if reorder == "auto":
            reorder = poor_locality(inverse[faces])
        if reorder:
            # number the working vertices along a space-filling (Morton) curve, so that
            # the kernels read neighbouring vertices from neighbouring memory
            perm = morton_order(original[first])
            rank = np.zeros(len(perm), dtype=np.int64)
            rank[perm] = np.arange(len(perm))
            inverse = rank[inverse]
            first = first[perm]
        self.mesh = mesh
        self.original = original
        self.welded_of_original = inverse
        self.original_of_welded = first
        self.vertices = original[first].copy()
        try:
            self.table = SurfaceTable(inverse[faces], len(first), non_manifold=non_manifold)
        except ValueError as exc:
            if weld and len(first) != len(original) and "repeat a vertex" in str(exc):
                collapsed = np.count_nonzero(
                    (inverse[faces] == np.roll(inverse[faces], 1, axis=1)).any(axis=1))
                if collapsed > len(faces) // 2:
                    raise ValueError(
                        f"welding at 1e-8 of the mesh's size merged the corners of "
                        f"{collapsed} of {len(faces)} faces: the faces are far smaller "
                        "than the mesh (or the coordinates are noise); pass weld=False "
                        "(--no-weld) to keep every vertex apart") from exc
                raise ValueError(
                    f"after welding coincident vertices (as trimesh's merge_vertices "
                    f"does), {exc}; or pass weld=False to keep the pieces apart") from exc
            raise
        self.welded = len(first) != len(original)

    def map_vertex_indices(self, indices, what="fixed"):
        """Welded indices of original vertex indices, with a range check."""
        idx = check_indices(indices, len(self.original), what)
        return np.unique(self.welded_of_original[idx])

    def displaced(self, positions):
        """Original vertices moved by the welded displacement."""
        positions = np.asarray(positions, dtype=np.float64)
        return self.original + (positions - self.vertices)[self.welded_of_original]

    def to_trimesh_displaced(self, displacement):
        """A new Trimesh: the input with every welded vertex moved by ``displacement``."""
        out = self.mesh.copy()
        out.vertices = self.original + np.asarray(displacement)[self.welded_of_original]
        return out

    def to_trimesh(self, positions):
        """
        A new Trimesh with the welded ``positions`` written back.

        Faces, vertex order, visuals and metadata are those of the input.
        """
        out = self.mesh.copy()
        out.vertices = self.displaced(positions)
        return out


# ---------------------------------------------------------------- paths

_LINE = "Line"


def _entity_chain(entity, vertices, scale):
    """Point indices (or -1 for new points) and coordinates of one entity."""
    idx = np.asarray(entity.points, dtype=np.int64)
    # Path2D.paths orients entities with a flag that `discrete` honours
    if getattr(entity, "_direction", 1) < 0:
        idx = idx[::-1]
    if type(entity).__name__ == _LINE:
        return idx, vertices[idx]
    pts = np.asarray(entity.discrete(vertices, scale=scale), dtype=np.float64)
    out = np.full(len(pts), -1, dtype=np.int64)
    # the end points of a curve entity are its first and last control points
    out[0], out[-1] = idx[0], idx[-1]
    pts = pts.copy()
    pts[0], pts[-1] = vertices[idx[0]], vertices[idx[-1]]
    return out, pts


def _open_chains(entities, dangling):
    """
    Open entities joined end to end into polylines: a chain runs through vertices
    where exactly two open entities meet and stops at free ends and at branch points.

    Returns
    -------
    chains : list of list of (entity index, reversed)
    """
    if not dangling:
        return []
    ends = np.array([[e.points[0], e.points[-1]] for e in (entities[k] for k in dangling)])
    degree = np.bincount(ends.ravel())
    at = {}
    for k, (a, b) in enumerate(ends):
        at.setdefault(int(a), []).append(k)
        at.setdefault(int(b), []).append(k)
    used = np.zeros(len(dangling), dtype=bool)
    chains = []

    def walk(k, v):
        chain = []
        while True:
            used[k] = True
            a, b = ends[k]
            flip = a != v
            chain.append((dangling[k], bool(flip)))
            v = int(a if flip else b)
            if degree[v] != 2:
                return chain
            nxt = [m for m in at[v] if not used[m]]
            if not nxt:
                return chain
            k = nxt[0]

    # start at free ends and branch points, then whatever is left (cycles)
    starts = [v for v in at if degree[v] != 2] + list(at)
    for v in starts:
        for k in at[v]:
            if not used[k]:
                chains.append(walk(k, v))
    return chains


class PathAdapter:
    """
    Turn a Path2D into a CurveTable and write results back.

    Parameters
    ----------
    path : trimesh.path.Path2D

    Attributes
    ----------
    curves : CurveTable
    vertex_index : (p,) int64
      Index into ``path.vertices`` of every curve point, -1 for points that
      discretise an Arc/Bezier/BSpline.
    shared : (p,) bool
      Points whose vertex is used by more than one curve point; they stay fixed.
    """

    def __init__(self, path):
        if not isinstance(path, Path2D):
            raise ValueError(
                f"expected a trimesh.path.Path2D, got {type(path).__name__}: load 2-D "
                "drawings with `trimesh.load(path)` (DXF, SVG) or build one with "
                "`trimesh.load_path(...)`"
            )
        vertices = np.asarray(path.vertices, dtype=np.float64)
        if len(path.entities) == 0 or len(vertices) == 0:
            raise ValueError("the path has no entities: there is nothing to smooth")
        check_finite(vertices, "path vertices")
        # Path2D.paths reverses entities in place: work on a copy
        work = path.copy()
        scale = work.scale
        geometric = [
            i for i, e in enumerate(work.entities)
            if type(e).__name__ in (_LINE, "Arc", "Bezier", "BSpline")
        ]
        idx_chunks, pt_chunks, closed = [], [], []
        entity_of_chunk = []  # list of (entity index, slice into the chunk) per entity
        in_loops = set()
        for loop in work.paths:
            ids, pts, spans = [], [], []
            for e in loop:
                i, p = _entity_chain(work.entities[e], vertices, scale)
                spans.append((e, len(np.concatenate(ids)) if ids else 0, len(i)))
                ids.append(i[:-1])
                pts.append(p[:-1])
                in_loops.add(int(e))
            i = np.concatenate(ids)
            p = np.concatenate(pts)
            # a single closed entity repeats its first point: already dropped above
            idx_chunks.append(i)
            pt_chunks.append(p)
            closed.append(True)
            entity_of_chunk.append(spans)
        dangling = [e for e in geometric if e not in in_loops]
        for chain in _open_chains(work.entities, dangling):
            ids, pts, spans, start = [], [], [], 0
            for k, (e, flip) in enumerate(chain):
                i, p = _entity_chain(work.entities[e], vertices, scale)
                if flip:
                    i, p = i[::-1], p[::-1]
                # entity e covers chain points start .. start + len(i) - 1; consecutive
                # entities share their joint, which is kept once
                spans.append((e, start, len(i)))
                ids.append(i if k == 0 else i[1:])
                pts.append(p if k == 0 else p[1:])
                start += len(i) - 1
            i = np.concatenate(ids)
            p = np.concatenate(pts)
            if len(i) > 2 and i[0] == i[-1] and i[0] >= 0:
                # a closed entity (or chain) that closed_paths did not list
                idx_chunks.append(i[:-1])
                pt_chunks.append(p[:-1])
                closed.append(True)
            else:
                idx_chunks.append(i)
                pt_chunks.append(p)
                closed.append(False)
            entity_of_chunk.append(spans)
        if not idx_chunks:
            raise ValueError("the path has no Line, Arc, Bezier or BSpline entities to smooth")
        sizes = np.array([len(c) for c in idx_chunks], dtype=np.int64)
        offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        vertex_index = np.concatenate(idx_chunks)
        points = np.concatenate(pt_chunks)
        use = np.bincount(vertex_index[vertex_index >= 0], minlength=len(vertices))
        shared = np.zeros(len(vertex_index), dtype=bool)
        shared[vertex_index >= 0] = use[vertex_index[vertex_index >= 0]] > 1

        self.path = path
        self._work = work
        self._spans = entity_of_chunk
        self.vertices = vertices
        self.vertex_index = vertex_index
        self.shared = shared
        self.curves = CurveTable(points, offsets, np.array(closed, dtype=bool))
        self.discretised = bool((vertex_index < 0).any())

    def map_vertex_indices(self, indices, what="fixed"):
        """Curve points that correspond to the given ``path.vertices`` indices."""
        idx = check_indices(indices, len(self.vertices), what)
        mask = np.zeros(len(self.vertices), dtype=bool)
        mask[idx] = True
        vi = self.vertex_index
        return np.flatnonzero((vi >= 0) & mask[np.maximum(vi, 0)])

    def to_path2d(self, points):
        """
        A new Path2D with the curve ``points`` written back.

        Line entities keep their vertex indices; discretised entities become Line
        entities through new vertices appended after the original ones. Other entities
        (e.g. Text) are kept as they are.
        """
        points = np.asarray(points, dtype=np.float64)
        out = self._work.copy()
        vi = self.vertex_index
        new_vertices = self.vertices.copy()
        known = vi >= 0
        new_vertices[vi[known]] = points[known]
        extra = np.flatnonzero(~known)
        if len(extra) == 0:
            out.vertices = new_vertices
            return out
        # indices of every curve point in the output vertex array
        out_index = vi.copy()
        out_index[extra] = len(new_vertices) + np.arange(len(extra))
        new_vertices = np.vstack((new_vertices, points[extra]))
        entities = list(out.entities)
        offsets = self.curves.offsets
        for c, spans in enumerate(self._spans):
            start, stop = offsets[c], offsets[c + 1]
            chunk = out_index[start:stop]
            if self.curves.closed[c]:
                chunk = np.append(chunk, chunk[0])
            for e, lo, count in spans:
                if type(entities[e]).__name__ == _LINE:
                    continue
                entities[e] = Line(points=chunk[lo:lo + count].copy(),
                                   layer=getattr(entities[e], "layer", None))
        out.entities = entities
        out.vertices = new_vertices
        return out
