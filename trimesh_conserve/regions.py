"""
Smoothing multi-region interface meshes (see :mod:`trimesh_conserve.labels` for the
data model: ``regions[f] = (front, back)``, the normal pointing into ``front``).

For a vertex x and a region R, ``N_R(x) = sum over the faces f at x of
sigma(f, R) A_f`` with ``A_f`` the face's area vector (twice its area along its
normal) and sigma = +1 when R is the face's back, -1 when it is its front. Moving x
by d changes the volume of every region R by exactly ``d . N_R / 6``. A vertex's
class is the numerical rank of its constraints, the ``N_R`` of its regions (not
``outside``) and the normals of the grid's outer box planes it lies on:

* rank 1, an *interface* vertex (two regions, or one region on a box face): moves
  in the plane orthogonal to the constraints, toward the centroid of its
  neighbours;
* rank 2, a *line* vertex (a triple line, an interface meeting the box, a box edge):
  moves along the line, toward the midpoint of its two line neighbours (Kuprat et
  al. 2001, Alg 5);
* rank 3 (quadruple points, box corners) and line vertices without exactly two line
  neighbours stay fixed, and are counted.

Every move is orthogonal to every constraint at the current positions, so every
region keeps its volume to round-off and the outer box stays a box. A move whose
current constraints have gained rank since the set-up is skipped (counted), and the
guard refuses a move that would turn any incident face (of any label pair) past its
input orientation.
"""

import numpy as np

from .kernels._batch import gather
from .labels import check_regions, unique_rows
from .options import check_bool, check_indices, check_relax, check_weights
from .smoothers.base import Smoother
from .tables import csr_offsets

__all__ = ["RegionGeometry", "RegionNodeSmoother", "RegionEdgeSmoother", "RegionTsurSmoother",
           "RegionLaplacianSmoother",
           "RegionTaubinSmoother", "RANK_RTOL"]

#: relative tolerance on singular values for the rank of a vertex's constraints
RANK_RTOL = 1e-6
_TINY = 1e-13


def _csr(src, dst, n):
    order = np.argsort(src, kind="stable")
    return csr_offsets(src[order], n), dst[order]


def _area_vectors(P, faces):
    a = P[faces[:, 0]]
    return np.cross(P[faces[:, 1]] - a, P[faces[:, 2]] - a)


class RegionGeometry:
    """
    An interface mesh with regions, ready for smoothing.

    Attributes
    ----------
    positions : (n, 3) float64
      Working positions relative to ``origin`` (the vertex centroid).
    faces : (F, 3) int64
    regions : (F, 2) int64
    labels : (k,) int64
      The real regions (not ``outside``), in increasing order.
    rank : (n,) int8
      Numerical rank of every vertex's constraints at the input.
    movable : (n,) bool
      Rank 1 or 2 (with two line neighbours), not ``fixed``.
    line_nb : (n, 2) int64
      The two line neighbours of a line vertex, else -1.
    box_axes : (n, 3) bool
      The outer box planes (by axis) that a vertex lies on.
    """

    kind = "regions"
    quantity_name = "volume"

    def __init__(self, mesh, regions, outside=-1, fixed=None):
        import trimesh

        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"expected a trimesh.Trimesh with `regions`, got "
                             f"{type(mesh).__name__}")
        self.mesh = mesh
        self.outside = int(outside)
        r = check_regions(mesh, regions)
        P0 = np.asarray(mesh.vertices, dtype=np.float64)
        if not np.isfinite(P0).all():
            raise ValueError("mesh vertices contain NaN or inf: repair them first")
        faces = np.asarray(mesh.faces, dtype=np.int64)
        n = len(P0)
        self.faces, self.regions = faces, r
        self.origin = P0.mean(axis=0)
        self._source = P0
        self._initial = P0 - self.origin
        self.positions = self._initial.copy()
        self.labels = np.unique(r[r != self.outside])
        # label indices for the compiled sweeps: 0 .. L - 1, and L for `outside`
        self.ridx = np.ascontiguousarray(np.where(r == self.outside, len(self.labels),
                                                  np.searchsorted(self.labels, r)))
        # vertex -> face slots (every corner of every face)
        corner_v = faces.reshape(-1)
        corner_f = np.repeat(np.arange(len(faces)), 3)
        self.vf_offsets, self.vf_faces = _csr(corner_v, corner_f, n)
        # vertex adjacency from the unique edges
        e = np.sort(np.concatenate((faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]])),
                    axis=1)
        edges, edge_of = unique_rows(e, return_inverse=True)
        edge_of = edge_of.reshape(-1)
        self.edges = edges
        src = np.concatenate((edges[:, 0], edges[:, 1]))
        dst = np.concatenate((edges[:, 1], edges[:, 0]))
        self.vv_offsets, self.vv_indices = _csr(src, dst, n)
        self.degree = np.diff(self.vv_offsets)
        # (vertex, region) pairs, regions without `outside`
        slot_face = self.vf_faces
        slot_vertex = np.repeat(np.arange(n), np.diff(self.vf_offsets))
        pv = np.concatenate((slot_vertex, slot_vertex))
        pr = np.concatenate((r[slot_face, 1], r[slot_face, 0]))
        keep = pr != self.outside
        pairs = unique_rows(np.column_stack((pv[keep], pr[keep])))
        self.pair_vertex, self.pair_label = pairs[:, 0], pairs[:, 1]
        self.vr_offsets = csr_offsets(self.pair_vertex, n)
        key = pairs[:, 0] * (len(self.labels) + 1) + np.searchsorted(self.labels, pairs[:, 1])

        def pair_of(vertex, label):
            out = np.full(len(vertex), -1, dtype=np.int64)
            ok = label != self.outside
            k = vertex[ok] * (len(self.labels) + 1) + np.searchsorted(self.labels, label[ok])
            out[ok] = np.searchsorted(key, k)
            return out

        # every vertex-face slot adds +A_f to (v, back) and -A_f to (v, front)
        self.slot_back = pair_of(slot_vertex, r[slot_face, 1])
        self.slot_front = pair_of(slot_vertex, r[slot_face, 0])
        # outer box planes: the axes of the vertex's faces that border `outside`
        A0 = _area_vectors(self.positions, faces)
        on_box = (r == self.outside).any(axis=1)
        axis = np.argmax(np.abs(A0), axis=1)
        box = np.zeros((n, 3), dtype=bool)
        bf = np.flatnonzero(on_box)
        for c in range(3):
            box[faces[bf, c], axis[bf]] = True
        self.box_axes = box
        self.face_ref = A0 / np.maximum(np.linalg.norm(A0, axis=1), 1e-300)[:, None]
        # labels around every edge: line edges have three or more
        fe = edge_of.reshape(3, -1).T  # (F, 3): the edges 01, 12, 20 of every face
        edge_slot_e = fe.reshape(-1)
        edge_slot_f = np.repeat(np.arange(len(faces)), 3)
        lab_e = np.concatenate((edge_slot_e, edge_slot_e))
        lab_l = np.concatenate((r[edge_slot_f, 0], r[edge_slot_f, 1]))
        el = unique_rows(np.column_stack((lab_e, lab_l)))
        n_labels = np.bincount(el[:, 0], minlength=len(edges))
        shared_box = (box[edges[:, 0]] & box[edges[:, 1]]).sum(axis=1) >= 2
        line_edge = (n_labels >= 3) | shared_box
        self.line_edges = line_edge
        self.rank = self._ranks(self.positions)
        # line neighbours: the ends of a line vertex's line edges
        lv = np.concatenate((edges[line_edge, 0], edges[line_edge, 1]))
        lw = np.concatenate((edges[line_edge, 1], edges[line_edge, 0]))
        count = np.bincount(lv, minlength=n)
        line_nb = np.full((n, 2), -1, dtype=np.int64)
        two = count == 2
        order = np.argsort(lv, kind="stable")
        lv, lw = lv[order], lw[order]
        first = csr_offsets(lv, n)[:-1]
        sel = np.flatnonzero(two)
        line_nb[sel, 0] = lw[first[sel]]
        line_nb[sel, 1] = lw[first[sel] + 1]
        self.line_nb = line_nb
        movable = (self.rank == 1) | ((self.rank == 2) & two)
        # where a sheet (faces of one label pair) is non-manifold, a region touches
        # itself across an edge: the two sides are not one surface, so those vertices
        # stay (as single surfaces pin their non-manifold edges)
        lo = np.minimum(r[:, 0], r[:, 1])[edge_slot_f]
        hi = np.maximum(r[:, 0], r[:, 1])[edge_slot_f]
        _, grp, cnt = unique_rows(np.column_stack((edge_slot_e, lo, hi)),
                                  return_inverse=True, return_counts=True)
        contact = np.zeros(len(edges), dtype=bool)
        contact[edge_slot_e[cnt[grp.reshape(-1)] > 2]] = True
        self.contact_vertices = np.zeros(n, dtype=bool)
        self.contact_vertices[edges[contact].ravel()] = True
        movable &= ~self.contact_vertices
        if fixed is not None:
            movable[check_indices(fixed, n)] = False
        self.movable = movable
        # pair operations: both ends movable and of one class, along a line or not
        a, b = edges[:, 0], edges[:, 1]
        both = movable[a] & movable[b]
        self.interface_edges = both & (self.rank[a] == 1) & (self.rank[b] == 1) & ~line_edge
        mutual = ((line_nb[a] == b[:, None]).any(axis=1)
                  & (line_nb[b] == a[:, None]).any(axis=1))
        self.triple_edges = both & (self.rank[a] == 2) & (self.rank[b] == 2) & line_edge & mutual
        # TSUR undulation removal: interface edges inside the box between two regions
        two_regions = np.diff(self.vr_offsets) == 2
        self.tsur_edges = (self.interface_edges & ~box[a].any(axis=1) & ~box[b].any(axis=1)
                           & two_regions[a] & two_regions[b])
        first_face = self.vf_faces[self.vf_offsets[a]]
        self.tsur_label = np.ascontiguousarray(self.ridx[first_face].min(axis=1))
        self.quadruple_points = int(np.count_nonzero(
            np.diff(self.vr_offsets) + (box.any(axis=1)) >= 4))
        self.stuck = int(np.count_nonzero((self.rank == 2) & ~two))
        el = np.linalg.norm(self.positions[edges[:, 0]] - self.positions[edges[:, 1]], axis=1)
        self.mean_edge_length = float(el.mean()) if len(el) else 0.0

    # -- constraints
    def region_normals(self, P, vertices):
        """N_R of the given vertices at positions P: (pairs, 3) and their pair ids."""
        flat, seg, counts = gather(self.vf_offsets, vertices)
        A = _area_vectors(P, self.faces[self.vf_faces[flat]])
        b, f = self.slot_back[flat], self.slot_front[flat]
        ids = np.concatenate((b, f))
        vals = np.concatenate((A, -A))
        ok = ids >= 0
        uniq, local = np.unique(ids[ok], return_inverse=True)
        N = np.column_stack([np.bincount(local, weights=vals[ok, c], minlength=len(uniq))
                             for c in range(3)])
        return uniq, N

    def constraints(self, P, vertices):
        """(B, K, 3) unit constraint rows of every vertex (zero rows as padding)."""
        uniq, N = self.region_normals(P, vertices)
        owner = self.pair_vertex[uniq]
        row = np.full(self.n_points, -1, dtype=np.int64)
        row[vertices] = np.arange(len(vertices))
        pos = row[owner]
        k = int(np.diff(self.vr_offsets).max(initial=0))
        B = len(vertices)
        M = np.zeros((B, k + 3, 3))
        # uniq is sorted by pair id, so by vertex: the place of each pair in its vertex
        rank_in = np.arange(len(uniq)) - np.searchsorted(owner, owner, side="left")
        norm = np.linalg.norm(N, axis=1)
        M[pos, rank_in] = N / np.where(norm > 0, norm, 1.0)[:, None]
        box = self.box_axes[vertices]
        for a in range(3):
            M[box[:, a], k + a, a] = 1.0
        return M

    def _ranks(self, P):
        v = np.arange(len(P))
        M = self.constraints(P, v)
        s = np.linalg.svd(M, compute_uv=False)
        return np.count_nonzero(s > RANK_RTOL * np.maximum(s[:, :1], 1e-300), axis=1).astype(
            np.int8)

    # -- what the smoothers measure
    @property
    def n_points(self):
        return len(self.positions)

    def quantity(self, kernels=None, positions=None):
        """Every real region's volume, by the sigma-sum, in ``labels`` order."""
        P = self.positions if positions is None else positions
        f, r = self.faces, self.regions
        p = P[f[:, 0]]
        cone6 = np.einsum("ij,ij->i", p, np.cross(P[f[:, 1]] - p, P[f[:, 2]] - p))
        idx = np.searchsorted(self.labels, r)
        vol = np.zeros(len(self.labels) + 1)
        real = r != self.outside
        idx = np.where(real, idx, len(self.labels))
        vol += np.bincount(idx[:, 1], weights=cone6, minlength=len(vol))
        vol -= np.bincount(idx[:, 0], weights=cone6, minlength=len(vol))
        return vol[:-1] / 6.0

    def region_volumes(self):
        return dict(zip(self.labels.tolist(), self.quantity().tolist()))

    def _sheet_pairs(self):
        """Pairs of faces of one sheet (the same two labels) that share an edge."""
        if getattr(self, "_pairs", None) is None:
            f, r = self.faces, self.regions
            e = np.sort(np.concatenate((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]])), axis=1)
            face = np.tile(np.arange(len(f)), 3)
            lo, hi = r.min(axis=1)[face], r.max(axis=1)[face]
            keys = np.column_stack((e, lo, hi))
            _, group, counts = unique_rows(keys, return_inverse=True, return_counts=True)
            group = group.reshape(-1)
            two = counts[group] == 2
            order = np.argsort(group[two], kind="stable")
            faces2 = face[two][order].reshape(-1, 2)
            same = (r[faces2[:, 0], 0] == r[faces2[:, 1], 0])
            self._pairs = (faces2, np.where(same, 1.0, -1.0))
        return self._pairs

    def roughness(self):
        """Mean dihedral angle (degrees) between neighbouring faces of one sheet."""
        pairs, sign = self._sheet_pairs()
        if len(pairs) == 0:
            return 0.0
        n = _area_vectors(self.positions, self.faces)
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        c = np.einsum("ij,ij->i", n[pairs[:, 0]], n[pairs[:, 1]]) * sign
        return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))).mean())

    def absolute(self):
        return self._source + (self.positions - self._initial)

    def output(self):
        out = self.mesh.copy()
        out.vertices = self.absolute()
        return out

    def neighbors_csr(self):
        return self.vv_offsets, self.vv_indices


def _turned(geom, P, V, moves):
    """
    True where a face around V turns past its input orientation (or collapses) once
    every ``(vertices, new positions)`` of ``moves`` is applied; faces already turned
    may unfold.
    """
    flat, seg, counts = gather(geom.vf_offsets, V)
    f = geom.vf_faces[flat]
    tri = geom.faces[f]
    owner = np.repeat(np.arange(len(V)), counts)
    X = P[tri]
    old = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    for W, new in moves:
        X = np.where((tri == W[owner][:, None])[..., None], new[owner][:, None, :], X)
    A = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    ref = geom.face_ref[f]
    was_ok = np.einsum("ij,ij->i", old, ref) > 0
    bad = was_ok & (np.einsum("ij,ij->i", A, ref) <= _TINY * np.linalg.norm(old, axis=1))
    out = np.zeros(len(V), dtype=bool)
    np.logical_or.at(out, owner[bad], True)
    return out


def _guard(geom, P, V, new):
    """The guard for single-vertex moves."""
    return _turned(geom, P, V, [(V, new)])


def _guard_pair(geom, P, VI, new_i, VJ, new_j):
    """The guard for moving VI and VJ together (each row one pair)."""
    moves = [(VI, new_i), (VJ, new_j)]
    return _turned(geom, P, VI, moves) | _turned(geom, P, VJ, moves)


def _ring_sums(geom, P, V, weighted, skip=None):
    """
    Weights and weighted sums of every vertex's neighbours: unit weights, or inverse
    edge lengths when ``weighted``. With ``skip`` (one vertex per row) that
    neighbour's weight is returned apart and left out of the sums.

    Returns
    -------
    total : (B,) float, sums : (B, 3) float, w_skip : (B,) float
    """
    flat, seg, counts = gather(geom.vv_offsets, V)
    nb = geom.vv_indices[flat]
    owner = np.repeat(np.arange(len(V)), counts)
    if weighted:
        w = 1.0 / np.maximum(np.linalg.norm(P[nb] - P[V[owner]], axis=1), 1e-300)
    else:
        w = np.ones(len(nb))
    hit = nb == skip[owner] if skip is not None else np.zeros(len(nb), dtype=bool)
    total = np.bincount(owner, weights=w, minlength=len(V))
    ws = np.where(hit, 0.0, w)
    sums = np.column_stack([np.bincount(owner, weights=ws * P[nb, c], minlength=len(V))
                            for c in range(3)])
    return total, sums, np.bincount(owner, weights=np.where(hit, w, 0.0), minlength=len(V))


def _targets(geom, P, V, weighted=False):
    """
    Weighted centroid of the neighbours (rank 1: unit or inverse-edge-length weights)
    or midpoint of the line neighbours (rank 2).
    """
    total, sums, _ = _ring_sums(geom, P, V, weighted)
    target = sums / np.maximum(total, 1e-300)[:, None]
    line = geom.rank[V] == 2
    ln = geom.line_nb[V[line]]
    target[line] = 0.5 * (P[ln[:, 0]] + P[ln[:, 1]])
    return target


class _RegionSmoother(Smoother):
    """What the region smoothers share: the geometry, the node schedule, the sweep."""

    kinds = ("regions",)
    conserves = None
    #: whether the class has compiled sweeps (the baselines are numpy only)
    compiled = False

    def _prepare(self, mesh, regions, outside, fixed, relax, guard, backend):
        from .schedule import node_schedule

        if regions is None and not isinstance(mesh, RegionGeometry):
            raise ValueError("`regions` is needed: the (front, back) label pair of every face")
        geom = mesh if isinstance(mesh, RegionGeometry) else RegionGeometry(
            mesh, regions, outside=outside, fixed=fixed)
        self._setup(geom, fixed=None, feature_angle=None, backend=backend)
        self.relax = check_relax(relax)
        self.guard = check_bool(guard, "guard")
        g = self.geometry
        # one schedule for both backends
        self.schedule = node_schedule(g, g.movable, backend="auto")
        self.skipped = 0
        self._rough0 = g.roughness()

    def _compiled_nodes(self):
        """The node sweep with the compiled kernel; returns (max move, rejected, skipped)."""
        from .kernels.regions_numba import region_node_sweep

        g, sch = self.geometry, self.schedule
        n = len(sch.order)
        moved, rej, skip = np.zeros(n), np.zeros(n, np.int8), np.zeros(n, np.int8)
        region_node_sweep(g.positions, sch.order, sch.offsets, g.faces, g.ridx,
                          len(g.labels), g.vf_offsets, g.vf_faces, g.vv_offsets,
                          g.vv_indices, g.box_axes, g.rank, g.line_nb, g.face_ref,
                          self.relax, self._weighted, RANK_RTOL, self.guard, moved, rej, skip)
        return (moved.max() if n else 0.0), int(rej.sum()), int(skip.sum())

    def _sweep(self):
        g, P = self.geometry, self.geometry.positions
        if self.backend == "numba" and self.compiled:
            moved_max, rejected, skipped = self._compiled_nodes()
            self.skipped += skipped
            self._last_skipped = skipped
            return moved_max, rejected
        moved_max, rejected, skipped = 0.0, 0, 0
        for V in self.schedule.batches():
            d, ok = self._moves(P, V)
            new = P[V] + d
            ok &= np.isfinite(new).all(axis=1)
            bad = np.zeros(len(V), dtype=bool)
            if self.guard and ok.any():
                bad[ok] = _guard(g, P, V[ok], new[ok])
            apply = ok & ~bad
            P[V[apply]] = new[apply]
            if apply.any():
                moved_max = max(moved_max, float(np.linalg.norm(d[apply], axis=1).max()))
            rejected += int(bad.sum())
            skipped += int(np.count_nonzero(~ok))
        self.skipped += skipped
        self._last_skipped = skipped
        return moved_max, rejected

    def sweep(self):
        entry = super().sweep()
        entry["skipped"] = self._last_skipped
        return entry

    def _pair_batches(self, plan, moves):
        """Run pair operations batch by batch (numpy): ``moves(P, E, VI, VJ)`` gives
        ``(d1, d2, ok)``; returns (max move, rejected, skipped)."""
        g, P = self.geometry, self.geometry.positions
        m, rejected, skipped = 0.0, 0, 0
        for E in plan.batches():
            VI, VJ = g.edges[E, 0], g.edges[E, 1]
            d1, d2, ok = moves(P, E, VI, VJ)
            n1, n2 = P[VI] + d1, P[VJ] + d2
            ok &= np.isfinite(n1).all(axis=1) & np.isfinite(n2).all(axis=1)
            bad = np.zeros(len(E), dtype=bool)
            if self.guard and ok.any():
                bad[ok] = _guard_pair(g, P, VI[ok], n1[ok], VJ[ok], n2[ok])
            apply = ok & ~bad
            P[VI[apply]] = n1[apply]
            P[VJ[apply]] = n2[apply]
            if apply.any():
                m = max(m, float(np.maximum(np.linalg.norm(d1[apply], axis=1),
                                            np.linalg.norm(d2[apply], axis=1)).max()))
            rejected += int(bad.sum())
            skipped += int(np.count_nonzero(~ok))
        return m, rejected, skipped

    def region_volumes(self):
        """
        ``{label: volume}`` of the current positions (the sigma-sum). For every
        region's volume in the history, ask for it after each sweep:
        ``s.run(sweeps, callback=lambda entry, s: entry.update(regions=s.region_volumes()))``.
        """
        return self.geometry.region_volumes()

    def to_trimesh(self):
        return self.geometry.output()


class RegionNodeSmoother(_RegionSmoother):
    """
    Single-node volume-conserving smoothing of a multi-region interface mesh: every
    region keeps its volume exactly (see the module notes).

    Interface vertices move toward the centroid of their neighbours within the plane
    orthogonal to their constraints (the single-surface node operation, thesis Alg
    4); triple-line vertices move along their line toward the midpoint of their two
    line neighbours (Kuprat et al. 2001, Alg 5); quadruple points and box corners stay.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    regions : (F, 2) int
      ``(front, back)`` of every face (:func:`trimesh_conserve.interfaces_from_labels`).
    outside : int
      The label beyond the grid: not a region; its faces are the outer box.
    fixed : (k,) int or (n,) bool, optional
    relax : float in (0, 1]
    weights : {"umbrella", "edge"}
      Targets of interface vertices: the centroid of the neighbours, or their
      inverse-edge-length weighted mean (line vertices always take the midpoint).
    guard : bool
      Refuse a move that would turn an incident face past its input orientation.
    backend : {"auto", "numba", "numpy"}
      Compiled sweeps (``kernels/regions_numba.py``) or their numpy twin; the same
      batches for both.
    """

    method = "volume-node"
    conserves = "volume"
    compiled = True
    options = ("regions", "outside", "fixed", "relax", "weights", "guard", "backend")

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, relax=1.0,
                 weights="umbrella", guard=True, backend="auto"):
        self._prepare(geometry, regions, outside, fixed, relax, guard, backend)
        self.weights = check_weights(weights, ("umbrella", "edge"))
        self._weighted = weights == "edge"
        self._plan()
        self._start()

    def _plan(self):
        """The schedules beyond the node batches (the pair operations of subclasses)."""

    def _moves(self, P, V):
        g = self.geometry
        M = g.constraints(P, V)
        _, s, vt = np.linalg.svd(M)
        r = g.rank[V].astype(np.int64)
        # the constraints must not have gained rank since the set-up (exactness)
        nxt = np.take_along_axis(s, np.minimum(r, 2)[:, None], axis=1)[:, 0]
        ok = (r < 3) & (nxt <= RANK_RTOL * np.maximum(s[:, 0], 1e-300))
        step = self.relax * (_targets(g, P, V, self._weighted) - P[V])
        d = np.zeros_like(step)
        for j in (1, 2):  # the null space: right singular vectors r .. 2
            keep = (j >= r)[:, None]
            v = vt[:, j, :]
            d += np.where(keep, np.einsum("ij,ij->i", step, v)[:, None] * v, 0.0)
        # on a box plane the move is in it to round-off: make it exactly so
        return np.where(g.box_axes[V], 0.0, d), ok


class RegionLaplacianSmoother(_RegionSmoother):
    """
    Laplacian smoothing of a multi-region interface mesh as DREAM.3D does it, for
    comparison: interface vertices move toward the centroid of their neighbours,
    triple-line vertices toward the midpoint of their line neighbours (only along the
    line's own points), quadruple points and box corners stay, box vertices stay in
    their box planes. Conserves nothing.

    Parameters
    ----------
    lamb : float
      Step toward the target; ``lamb_line`` for line vertices (default ``lamb``).
    Others as :class:`RegionNodeSmoother`.
    """

    method = "laplacian"
    options = ("regions", "outside", "fixed", "lamb", "lamb_line", "backend")

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, lamb=0.5,
                 lamb_line=None, backend="auto"):
        self._prepare(geometry, regions, outside, fixed, 1.0, False, backend)
        self.lamb = float(lamb)
        self.lamb_line = self.lamb if lamb_line is None else float(lamb_line)
        self._start()

    def _step(self, P, V, lamb, lamb_line):
        g = self.geometry
        w = np.where(g.rank[V] == 2, lamb_line, lamb)[:, None]
        d = w * (_targets(g, P, V) - P[V])
        return np.where(g.box_axes[V], 0.0, d)  # stay in the box planes

    def _moves(self, P, V):
        return self._step(P, V, self.lamb, self.lamb_line), np.ones(len(V), dtype=bool)


class RegionTaubinSmoother(RegionLaplacianSmoother):
    """
    Taubin's lambda|mu smoothing with the same vertex classes as
    :class:`RegionLaplacianSmoother`: a sweep is a lambda step then a mu step,
    ``mu = 1 / (pass_band - 1 / lamb)``. Conserves nothing.
    """

    method = "taubin"
    options = ("regions", "outside", "fixed", "lamb", "mu", "pass_band", "backend")

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, lamb=0.5, mu=None,
                 pass_band=0.1, backend="auto"):
        super().__init__(geometry, regions=regions, outside=outside, fixed=fixed, lamb=lamb,
                         backend=backend)
        self.mu = 1.0 / (float(pass_band) - 1.0 / self.lamb) if mu is None else float(mu)

    def _sweep(self):
        lamb = self.lamb
        m1, r1 = super()._sweep()
        self.lamb = self.lamb_line = self.mu
        try:
            m2, r2 = super()._sweep()
        finally:
            self.lamb = self.lamb_line = lamb
        return max(m1, m2), r1 + r2


class RegionEdgeSmoother(RegionNodeSmoother):
    """
    Edge volume-conserving smoothing of a multi-region interface mesh: every region
    keeps its volume exactly.

    Two adjacent vertices x1, x2 of one class move together by ``d_i = s_i + c``. On an
    interface edge the targets ``s_i`` are the joint Laplacian targets of the
    single-surface edge relaxation (thesis eq. 4.3-4.4); on a triple-line edge with
    line neighbours x0 (of x1) and x3 (of x2) they are ``2/3 x0 + 1/3 x3`` and
    ``1/3 x0 + 2/3 x3`` (Kuprat et al. 2001, Alg 6). Moving both changes the volume of
    every region R by exactly
    ``(d1 . N_R(x1) + d2 . N_R(x2) + (d1 x d2) . w_R) / 6``, with
    ``w_R = sum over the faces f holding both of sigma(f, R) s_f y_f`` (y_f the third
    vertex, s_f = +1 when the face runs x1 -> x2 -> y_f); the square of c drops out,
    so every region gives one linear constraint ``c . A_R = g_R``, and so does every
    box plane the ends lie on. c is the least-norm solution of these constraints;
    an edge whose system has rank 3, or does not solve to round-off, is skipped and
    counted. Line vertices at the ends of lines (and every vertex without an edge
    operation) are relaxed by the node operation of :class:`RegionNodeSmoother` in
    the same sweep. Parameters as :class:`RegionNodeSmoother`.
    """

    method = "volume-edge"

    def _plan(self):
        from .schedule import edge_schedule, node_schedule

        g = self.geometry
        active = g.interface_edges | g.triple_edges
        self.edge_plan = edge_schedule(g, active, backend="auto")
        covered = np.zeros(g.n_points, dtype=bool)
        covered[g.edges[active].ravel()] = True
        self.schedule = node_schedule(g, g.movable & ~covered, backend="auto")

    def _sweep(self):
        m1, r1 = super()._sweep()  # node operations of the uncovered vertices
        skipped_nodes = self._last_skipped
        g, P = self.geometry, self.geometry.positions
        m2, r2, skipped = 0.0, 0, 0
        if self.backend == "numba":
            from .kernels.regions_numba import region_edge_sweep

            sch = self.edge_plan
            n = len(sch.order)
            moved, rej, skip = np.zeros(n), np.zeros(n, np.int8), np.zeros(n, np.int8)
            region_edge_sweep(P, sch.order, sch.offsets, g.edges, g.triple_edges, g.faces,
                              g.ridx, len(g.labels), g.vf_offsets, g.vf_faces, g.vv_offsets,
                              g.vv_indices, g.box_axes, g.line_nb, g.face_ref, self.relax,
                              self._weighted, RANK_RTOL, self.guard, moved, rej, skip)
            self.skipped += int(skip.sum())
            self._last_skipped = skipped_nodes + int(skip.sum())
            return max(m1, moved.max() if n else 0.0), r1 + int(rej.sum())
        m2, r2, skipped = self._pair_batches(self.edge_plan, self._pair_moves)
        self.skipped += skipped
        self._last_skipped = skipped_nodes + skipped
        return max(m1, m2), r1 + r2

    def _pair_targets(self, P, E, VI, VJ):
        g = self.geometry
        s1 = np.zeros((len(E), 3))
        s2 = np.zeros((len(E), 3))
        line = g.triple_edges[E]
        iface = ~line
        singular = np.zeros(len(E), dtype=bool)
        if iface.any():  # joint Laplacian targets, thesis eq. 4.3-4.4
            a, b = VI[iface], VJ[iface]
            W1, S1, w = _ring_sums(g, P, a, self._weighted, skip=b)
            W2, S2, _ = _ring_sums(g, P, b, self._weighted, skip=a)
            den = W1 * W2 - w * w
            bad = ~(den > 1e-13 * W1 * W2)  # an almost collapsed edge, weighted
            x1 = (W2[:, None] * S1 + w[:, None] * S2) / np.where(bad, 1.0, den)[:, None]
            x2 = (S2 + w[:, None] * x1) / W2[:, None]
            s1[iface] = x1 - P[a]
            s2[iface] = x2 - P[b]
            singular[iface] = bad
        if line.any():  # Kuprat Alg 6: 1/3 and 2/3 along x0 x3
            a, b = VI[line], VJ[line]
            na, nb = g.line_nb[a], g.line_nb[b]
            x0 = np.where(na[:, :1] == b[:, None], na[:, 1:], na[:, :1])[:, 0]
            x3 = np.where(nb[:, :1] == a[:, None], nb[:, 1:], nb[:, :1])[:, 0]
            s1[line] = (2 * P[x0] + P[x3]) / 3.0 - P[a]
            s2[line] = (P[x0] + 2 * P[x3]) / 3.0 - P[b]
        s1 *= self.relax
        s2 *= self.relax
        # stay in the box planes an end lies on
        s1 = np.where(g.box_axes[VI] | singular[:, None], 0.0, s1)
        s2 = np.where(g.box_axes[VJ] | singular[:, None], 0.0, s2)
        return s1, s2

    def _pair_moves(self, P, E, VI, VJ):
        g = self.geometry
        B = len(E)
        s1, s2 = self._pair_targets(P, E, VI, VJ)
        L = len(g.labels) + 1  # the last bucket collects `outside`
        rows = np.arange(B)
        contrib_key, contrib_n1, contrib_n2, contrib_w = [], [], [], []
        for which, V in ((0, VI), (1, VJ)):
            flat, seg, counts = gather(g.vf_offsets, V)
            owner = np.repeat(rows, counts)
            f = g.vf_faces[flat]
            tri = g.faces[f]
            A = _area_vectors(P, tri)
            other = VJ if which == 0 else VI
            for side, sign in ((1, 1.0), (0, -1.0)):
                lab = g.regions[f, side]
                li = np.where(lab == g.outside, L - 1, np.searchsorted(g.labels, lab))
                contrib_key.append(owner * L + li)
                val = sign * A
                contrib_n1.append(val if which == 0 else np.zeros_like(val))
                contrib_n2.append(val if which == 1 else np.zeros_like(val))
                w = np.zeros_like(val)
                if which == 0:  # faces holding both ends, counted once (from x1)
                    pos_i = np.argmax(tri == V[owner][:, None], axis=1)
                    has = (tri == other[owner][:, None]).any(axis=1)
                    nxt = tri[np.arange(len(tri)), (pos_i + 1) % 3]
                    s_f = np.where(nxt == other[owner], 1.0, -1.0)
                    third = np.where(has, tri.sum(axis=1) - V[owner] - other[owner], 0)
                    w = np.where(has[:, None], sign * s_f[:, None] * P[third], 0.0)
                contrib_w.append(w)
        key = np.concatenate(contrib_key)
        uniq, local = np.unique(key, return_inverse=True)
        local = local.reshape(-1)

        def total(parts):
            v = np.concatenate(parts)
            return np.column_stack([np.bincount(local, weights=v[:, c], minlength=len(uniq))
                                    for c in range(3)])

        N1, N2, W = total(contrib_n1), total(contrib_n2), total(contrib_w)
        owner = uniq // L
        real = (uniq % L) != L - 1
        owner, N1, N2, W = owner[real], N1[real], N2[real], W[real]
        a1, a2 = s1[owner], s2[owner]
        A = N1 + N2 + np.cross(W, a1 - a2)
        gR = -(np.einsum("ij,ij->i", a1, N1) + np.einsum("ij,ij->i", a2, N2)
               + np.einsum("ij,ij->i", np.cross(a1, a2), W))
        slot = np.arange(len(owner)) - np.searchsorted(owner, owner, side="left")
        K = int(slot.max(initial=-1)) + 1
        C = np.zeros((B, K + 6, 3))
        G = np.zeros((B, K + 6))
        C[owner, slot] = A
        G[owner, slot] = gR
        for a in range(3):  # box planes: (s_i + c) . e = 0, with s_i . e = 0 already
            C[g.box_axes[VI][:, a], K + a, a] = 1.0
            C[g.box_axes[VJ][:, a], K + 3 + a, a] = 1.0
        U, S, Vt = np.linalg.svd(C, full_matrices=False)
        keep = S > RANK_RTOL * np.maximum(S[:, :1], 1e-300)
        rank = keep.sum(axis=1)
        coef = np.einsum("bmk,bm->bk", U, G) / np.where(keep, S, 1.0)
        coef = np.where(keep, coef, 0.0)
        c = np.einsum("bk,bkj->bj", coef, Vt)
        resid = np.abs(np.einsum("bmj,bj->bm", C, c) - G).max(axis=1)
        # the size of the terms of the constraints: g_R sums products of the targets
        # with N_R, and may cancel to round-off (targets that already conserve)
        size = (np.linalg.norm(s1, axis=1) + np.linalg.norm(s2, axis=1)
                + np.linalg.norm(c, axis=1))
        scale = np.abs(G).max(axis=1) + np.linalg.norm(C, axis=2).max(axis=1) * size
        ok = (rank <= 2) & (resid <= 1e-9 * np.maximum(scale, 1e-300))
        # in a box plane to round-off: exactly so
        d1 = np.where(g.box_axes[VI], 0.0, s1 + c)
        d2 = np.where(g.box_axes[VJ], 0.0, s2 + c)
        return d1, d2, ok


class RegionTsurSmoother(RegionNodeSmoother):
    """
    TSUR mass-conserving smoothing of a multi-region interface mesh (thesis section
    5.3): the vertex balance of every movable vertex (the node operation of
    :class:`RegionNodeSmoother`), then undulation removal on every interface edge
    inside the box between two regions A, B: both ends go to the same height along
    ``n`` (the normalised sum of their unit ``N_A``) above the plane through the
    edge's midpoint, at ``h = (h1 g1 + h2 g2) / (g1 + g2)`` with ``g_i = n . N_A(x_i)``.
    The two moves are parallel, so their cross term vanishes and both regions keep
    their volumes exactly. Parameters as :class:`RegionNodeSmoother`.
    """

    method = "tsur"

    def _plan(self):
        from .schedule import edge_schedule

        self.edge_plan = edge_schedule(self.geometry, self.geometry.tsur_edges, backend="auto")

    def _sweep(self):
        m1, r1 = super()._sweep()  # vertex balance
        skipped_nodes = self._last_skipped
        g, P = self.geometry, self.geometry.positions
        sch = self.edge_plan
        if self.backend == "numba":
            from .kernels.regions_numba import region_tsur_sweep

            n = len(sch.order)
            moved, rej, skip = np.zeros(n), np.zeros(n, np.int8), np.zeros(n, np.int8)
            region_tsur_sweep(P, sch.order, sch.offsets, g.edges, g.tsur_label, g.faces,
                              g.ridx, g.vf_offsets, g.vf_faces, g.face_ref, self.relax,
                              self.guard, moved, rej, skip)
            m2, r2, sk = (moved.max() if n else 0.0), int(rej.sum()), int(skip.sum())
        else:
            m2, r2, sk = self._pair_batches(sch, self._tsur_moves)
        self.skipped += sk
        self._last_skipped = skipped_nodes + sk
        return max(m1, m2), r1 + r2

    def _side_normal(self, P, V, lab):
        """N_A at the vertices V for the region ``lab`` (label indices), per row."""
        g = self.geometry
        flat, seg, counts = gather(g.vf_offsets, V)
        f = g.vf_faces[flat]
        A = _area_vectors(P, g.faces[f])
        sign = np.where(g.ridx[f, 1] == np.repeat(lab, counts), 1.0, -1.0)
        return np.add.reduceat(sign[:, None] * A, seg, axis=0)

    def _tsur_moves(self, P, E, VI, VJ):
        g = self.geometry
        lab = g.tsur_label[E]
        N1 = self._side_normal(P, VI, lab)
        N2 = self._side_normal(P, VJ, lab)
        l1 = np.linalg.norm(N1, axis=1)
        l2 = np.linalg.norm(N2, axis=1)
        ok = (l1 > 0) & (l2 > 0)
        n = N1 / np.where(ok, l1, 1.0)[:, None] + N2 / np.where(ok, l2, 1.0)[:, None]
        ln = np.linalg.norm(n, axis=1)
        ok &= ln > _TINY
        n = n / np.where(ok, ln, 1.0)[:, None]
        h1 = np.einsum("ij,ij->i", 0.5 * (P[VI] - P[VJ]), n)
        h2 = -h1
        g1 = np.einsum("ij,ij->i", n, N1)
        g2 = np.einsum("ij,ij->i", n, N2)
        den = g1 + g2
        ok &= np.abs(den) > _TINY * (l1 + l2)
        h = (h1 * g1 + h2 * g2) / np.where(ok, den, 1.0)
        s1 = self.relax * (h - h1)
        s2 = self.relax * (h - h2)
        return s1[:, None] * n, s2[:, None] * n, ok
