"""
An interface mesh with regions, ready for smoothing: the working positions, the
vertex and edge tables, every vertex's class (the numerical rank of its region
constraints) and what may move.

For a vertex x and a region R, ``N_R(x) = sum over the faces f at x of
sigma(f, R) A_f`` with ``A_f`` the face's area vector (twice its area along its
normal) and sigma = +1 when R is the face's back, -1 when it is its front. Moving x
by d changes the volume of every region R by exactly ``d . N_R / 6``. A vertex's
class is the numerical rank of its constraints, the ``N_R`` of its regions (not
``outside``) and the normals of the grid's outer box planes it lies on:

* rank 1, an *interface* vertex (two regions, or one region on a box face);
* rank 2, a *line* vertex (a triple line, an interface meeting the box, a box edge);
* rank 3 (quadruple points, a triple line meeting the box, box corners): fixed
  alone; a junction that is not a box corner moves in a pair with a line neighbour.

Pairs of two classes (``mixed_edges``): a line vertex and a sheet neighbour, or a
line vertex and a junction. Each end moves toward its own target; the pair's common
shift keeps the regions of both (rank 2, or 3 with a junction, where it is unique).
Such a pair is how a triple line trades volume with the sheets beside it: alone, a
line moves sideways only as far as its own pairs keep their three regions.
"""

import functools
import warnings

import numpy as np
import trimesh

from ..arrays import csr_offsets, triangle_edges, unique_rows
from ..kernels import layer
from ..kernels.tolerances import RANK_RTOL, REF_SCALE
from ..options import check_indices, check_outside
from .measure import _closes, _open_edges, check_regions

__all__ = ["RegionGeometry", "MIXED_PAIRS"]

#: pairs of two classes (a line vertex and a sheet neighbour or a junction) move
#: together (off: line vertices pair only along their lines, junctions stay)
MIXED_PAIRS = True


def _label_indices(r, outside):
    """The real labels (ascending) and the label index of every face side for the
    compiled sweeps: ``0 .. L - 1``, and ``L`` for ``outside``. Labels of a compact
    range (as label volumes give) by a table, others by sorting."""
    lo, hi = (int(r.min()), int(r.max())) if len(r) else (0, 0)
    if hi - lo < max(4 * r.size, 1 << 20):
        shifted = r - lo
        present = np.bincount(shifted.ravel(), minlength=hi - lo + 1) > 0
        if lo <= outside <= hi:
            present[outside - lo] = False
        labels = (np.flatnonzero(present) + lo).astype(r.dtype)
        table = np.full(hi - lo + 1, len(labels), dtype=np.int32)
        table[labels - lo] = np.arange(len(labels), dtype=np.int32)
        return labels, np.ascontiguousarray(table[shifted])
    labels = np.unique(r[r != outside])
    ridx = np.where(r == outside, len(labels), np.searchsorted(labels, r))
    return labels, np.ascontiguousarray(ridx, dtype=np.int32)


class RegionGeometry:
    """
    An interface mesh with regions, ready for smoothing.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    regions : (F, 2) int
    outside : int
    fixed : (k,) int, optional
      Vertices held.
    piece : bool
      The mesh is a piece of a closed one (a chunk of :func:`smooth_labels`): its
      regions need not close, and its vertices on edges where they do not are held.

    Attributes
    ----------
    positions : (n, 3) float64
      Working positions relative to ``origin`` (the vertex centroid).
    faces : (F, 3) int32 (int64 beyond 2**31 slots)
    regions : (F, 2) int64
    labels : (k,) int64
      The real regions (not ``outside``), in increasing order.
    rank : (n,) int8
      Numerical rank of every vertex's constraints at the input.
    movable : (n,) bool
      Rank 1 or 2 (with two line neighbours), not ``fixed``.
    line_nb : (n, 2) int32
      The two line neighbours of a line vertex, else -1.
    box_axes : (n, 3) bool
      The outer box planes (by axis) that a vertex lies on.
    copies : (n,) bool
      Vertices at exactly the position of another (the copies of a corner split
      where a region touches itself); ``copy_vertices``, ``copy_offsets`` list them
      by corner. They move; the guard keeps the faces near them apart.
    slot_ref : (3F, 3) int16
      The guard's reference of every vertex-face slot's face (the orientation of the
      sheet around it), turned as the slot turns it, in units of ``1 / REF_SCALE``
      (``face_references`` gives one per face).
    """

    kind = "regions"
    quantity_name = "volume"

    def __init__(self, mesh, regions, outside=-1, fixed=None, piece=False):
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"expected a trimesh.Trimesh with `regions`, got "
                             f"{type(mesh).__name__}")
        self.mesh = mesh
        self.outside = check_outside(outside)
        r = check_regions(mesh, regions, closed=False)
        P0 = np.asarray(mesh.vertices, dtype=np.float64)
        if not np.isfinite(P0).all():
            raise ValueError("mesh vertices contain NaN or inf: repair them first")
        n = len(P0)
        # 32-bit indices, as the single-surface tables (the slots count 3 per face)
        it = np.int32 if max(3 * len(mesh.faces), n) < 2 ** 31 - 1 else np.int64
        faces = np.ascontiguousarray(mesh.faces, dtype=it)
        if len(faces) and (faces.min() < 0 or faces.max() >= n):
            raise ValueError(f"mesh faces index vertices outside 0..{n - 1}: the mesh is "
                             "broken; rebuild it from valid faces")
        repeated = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                    | (faces[:, 2] == faces[:, 0]))
        if repeated.any():
            raise ValueError(
                f"{int(repeated.sum())} faces repeat a vertex (e.g. face "
                f"{int(np.argmax(repeated))}): collapsed faces leave a region without a "
                "closed surface; rebuild the interfaces from the labels "
                "(tc.interfaces_from_labels) or merge no vertices of one face")
        self.faces, self.regions = faces, r
        self.origin = P0.mean(axis=0)
        self._source = P0
        self.positions = P0 - self.origin
        self.labels, self.ridx = _label_indices(r, self.outside)
        if len(r) and not piece and not (r == self.outside).any():
            warnings.warn(
                f"no face borders `outside` ({self.outside}): nothing is taken as the grid's "
                "outer box, so no vertex is held on it; pass the label beyond the grid as "
                "`outside` (interfaces_from_labels uses -1)", stacklevel=3)
        # the tables (compiled, with a numpy twin; the numpy one is the single surfaces'
        # table code): vertex -> face slots (every corner of every face), unique edges,
        # the edge of every half-edge and the faces around it, vertex -> neighbours
        # (ascending), vertex -> real regions (label indices ascending)
        (self.vf_offsets, self.vf_faces, corner, edges, halfedge_edge, edge_faces,
         self.vv_offsets, self.vv_indices, self.vr_offsets, self.vr_labels) = layer(
            "tables").build_region_tables(faces, self.ridx, n, len(self.labels))
        # a piece of a closed mesh (a chunk of a chunked run) may be open: its
        # vertices on edges that do not close are held
        rim = np.zeros(n, dtype=bool)
        if len(faces) and piece:
            rim[edges[_open_edges(faces, r, halfedge_edge)].ravel()] = True
        elif len(faces) and not _closes(faces, r, halfedge_edge):
            check_regions(mesh, regions)  # names the edge where a region does not close
        self.edges = edges
        self.degree = np.diff(self.vv_offsets)
        L1 = len(self.labels) + 1
        # outer box planes: the axes of the vertex's faces that border `outside`
        on_box = (r[:, 0] == self.outside) | (r[:, 1] == self.outside)
        box = np.zeros((n, 3), dtype=bool)
        layer("tables").box_planes(self.positions, faces, on_box, box)
        self.box_axes = box
        # labels around every edge: line edges have three or more; a label met more
        # than twice at an edge is a region touching itself there. An edge of two
        # faces has their two labels (every region closes), so only the edges of
        # more faces are counted, by one int64 key pass over their half-edges
        n_labels = np.full(len(edges), 2, dtype=np.int16)  # at most the faces of an edge
        contact = np.zeros(len(edges), dtype=bool)
        busy = (edge_faces > 2)[halfedge_edge]  # a gather of bytes, not of counts
        del edge_faces
        if busy.any():
            he_edge = halfedge_edge[busy].astype(np.int64)
            hf = np.flatnonzero(busy) // 3
            key = np.concatenate((he_edge * L1 + self.ridx[hf, 0], he_edge * L1 + self.ridx[hf, 1]))
            del he_edge, hf
            el, el_count = np.unique(key, return_counts=True)
            del key
            el_edge = el // L1
            many_edges = el_edge[np.r_[True, el_edge[1:] != el_edge[:-1]]]  # sorted: no sort
            n_labels[many_edges] = np.bincount(el_edge, minlength=len(edges))[many_edges]
            contact[el_edge[el_count > 2]] = True
            del el, el_count, el_edge
        del busy
        # the box planes both ends lie on, as bits of one byte per vertex (one small
        # gather per end, not three of bools)
        bits = box[:, 0] | (box[:, 1].view(np.uint8) << 1) | (box[:, 2].view(np.uint8) << 2)
        both = bits[edges[:, 0]] & bits[edges[:, 1]]
        shared_box = (both & (both - 1)) != 0  # two bits or more
        del bits, both
        line_edge = (n_labels >= 3) | shared_box
        del n_labels, shared_box
        # the turned slots of every vertex and the places of their labels
        self.slot_next = np.zeros(len(self.vf_faces), dtype=it)
        self.slot_prev = np.zeros(len(self.vf_faces), dtype=it)
        self.slot_codes = np.zeros((len(self.vf_faces), 3), dtype=np.uint8)
        layer("rows").turned_slots(faces, self.ridx, self.vf_offsets, self.vf_faces, corner,
                                   self.vr_offsets, self.vr_labels, self.slot_next,
                                   self.slot_prev, self.slot_codes)
        self.rank = self._ranks(self.positions)
        # line neighbours: the ends of a line vertex's line edges
        lv = np.concatenate((edges[line_edge, 0], edges[line_edge, 1]))
        lw = np.concatenate((edges[line_edge, 1], edges[line_edge, 0]))
        count = np.bincount(lv, minlength=n)
        line_nb = np.full((n, 2), -1, dtype=np.int32)
        two = count == 2
        order = np.argsort(lv, kind="stable")
        lv, lw = lv[order], lw[order]
        first = csr_offsets(lv, n)[:-1]
        sel = np.flatnonzero(two)
        line_nb[sel, 0] = lw[first[sel]]
        line_nb[sel, 1] = lw[first[sel] + 1]
        self.line_nb = line_nb
        movable = (self.rank == 1) | ((self.rank == 2) & two)
        # where a region touches itself across an edge, its two sides are not one
        # surface: those vertices stay (as single surfaces pin their non-manifold
        # edges). The coincident copies of a corner split where a region touches
        # itself (interfaces_from_labels) move: each is a manifold vertex of its own
        # side, and the guard keeps the faces of copies apart (``copies``)
        self.contact_vertices = np.zeros(n, dtype=bool)
        self.contact_vertices[edges[contact].ravel()] = True
        del contact
        self.copies = np.zeros(n, dtype=bool)
        layer("rows").coincident(P0, self.copies)
        # the copies by their corner: copy_vertices[copy_offsets[k]:copy_offsets[k+1]]
        cv = np.flatnonzero(self.copies)
        _, group = np.unique(P0[cv] + 0.0, axis=0, return_inverse=True)  # -0.0 as 0.0
        group = group.reshape(-1)
        self.copy_vertices = cv[np.argsort(group, kind="stable")].astype(it)
        self.copy_offsets = csr_offsets(np.sort(group), int(group.max(initial=-1)) + 1)
        held = self.contact_vertices | rim
        if fixed is not None:
            held[check_indices(fixed, n)] = True
        movable &= ~held
        self.movable = movable
        # junctions (rank 3: a quadruple point, a triple line on the box) that may move
        # in a pair with a line neighbour: the pair's common shift is then unique
        free3 = (self.rank == 3) & (box.sum(axis=1) < 3) & ~held
        del held
        # pair operations: both ends movable and of one class, along a line or not
        # (interface, triple), pairs of two classes (mixed: a junction and a movable
        # line vertex it ends, or a line vertex and a sheet neighbour, not beside a
        # vertex held where a region touches itself across an edge), and the kind of
        # every pair operation: 1 along a line, 2 of two classes, 0 else
        (self.interface_edges, self.triple_edges, self.mixed_edges,
         self.edge_kind) = layer("tables").edge_classes(
            edges, movable, self.rank, line_nb, line_edge, free3, self.contact_vertices,
            self.vv_offsets, self.vv_indices, MIXED_PAIRS)
        del free3
        any_box = box[:, 0] | box[:, 1] | box[:, 2]
        self._sheet_tables(halfedge_edge, corner)
        del corner, halfedge_edge
        # the guard's reference: the orientation of the sheet around every face, per
        # vertex-face slot as the slot turns the face (int16 of REF_SCALE): the guard
        # reads it slot by slot. At 128³ the first pair pass of a sweep took 0.41
        # against 0.49 s with a float32 reference per face, gathered by face (least
        # of 5, twice); 18 bytes per face against 12
        face_ref = np.zeros((len(faces), 3), dtype=np.float32)
        layer("rows").sheet_references(self.positions, faces, self.ridx, self.vf_offsets,
                                       self.vf_faces, face_ref)
        self.slot_ref = np.zeros((len(self.vf_faces), 3), dtype=np.int16)
        layer("rows").turned_references(face_ref, self.vf_faces, self.slot_codes,
                                        self.slot_ref)
        del face_ref
        self.quadruple_points = int(np.count_nonzero(
            np.diff(self.vr_offsets) + any_box >= 4))
        self.stuck = int(np.count_nonzero((self.rank == 2) & ~two))
        self.mean_edge_length = float(layer("surface").mean_edge_length(self.positions, edges))

    def face_references(self):
        """(F, 3) float64: the guard's reference of every face in the face's own
        orientation (``slot_ref``, int16 of ``REF_SCALE`` per vertex-face slot, as one
        of its slots turns it, turned back; made when asked for)."""
        out = np.zeros((len(self.faces), 3))
        sign = np.where(self.slot_codes[:, 2] != 0, -1.0, 1.0) / REF_SCALE
        out[self.vf_faces] = self.slot_ref * sign[:, None]
        return out

    @functools.cached_property
    def tsur_edges(self):
        """(e,) bool: the edges of TSUR's undulation removal, interface edges inside the
        box between two regions (made when first asked for)."""
        a, b = self.edges[:, 0], self.edges[:, 1]
        two_regions = np.diff(self.vr_offsets) == 2
        inside = ~self.box_axes.any(axis=1) & two_regions
        return self.interface_edges & inside[a] & inside[b]

    @functools.cached_property
    def tsur_label(self):
        """(e,) int32: the smaller label index of every edge's first face at its first
        end (the region A of TSUR's ``N_A``; made when first asked for)."""
        first_face = self.vf_faces[self.vf_offsets[self.edges[:, 0]]]
        return np.minimum(self.ridx[first_face, 0], self.ridx[first_face, 1]).astype(np.int32)

    def _sheet_tables(self, halfedge_edge, corner):
        """
        The tables of the fast path: a *sheet* vertex is a movable rank-1 vertex whose
        faces form one consistently oriented fan, of exactly two regions off the box,
        or of one region inside one face of the box; a *sheet* edge joins two of them.
        Around a sheet vertex v with regions A < B, ``N_A(v)`` is the sum over its
        slots of ``(x_next - v) x (x_prev - v)`` with every face turned so that A is
        its back, and ``N_B = -N_A``: one constraint, so its operations are the
        single-surface ones on these slots. Inside a box face, ``N_A`` is normal to
        the face's plane, the moves stay in it (their component along the plane's
        axis set to zero) and keep every volume exactly.

        Sets ``sheet`` (n,) bool, ``sheet_edges`` (e,) bool and ``wings`` (e, 2) int32
        (the third vertex of the face holding ``edges[e, 0] -> edges[e, 1]`` turned
        so, then of the one holding the reverse; -1 off the sheet edges), from the
        turned slots ``slot_next``, ``slot_prev`` (3F,) (aligned with ``vf_faces``;
        taken before the ranks, with ``slot_codes``, the places of every slot's
        turned front and back among its vertex's regions and whether it is turned,
        by which the compiled sweeps sum every ``N_R`` and guard every face).
        """
        n = self.n_points
        nreg = np.diff(self.vr_offsets)
        bx = self.box_axes
        nbox = bx[:, 0].astype(np.int8) + bx[:, 1] + bx[:, 2]
        candidate = ((((nreg == 2) & (nbox == 0)) | ((nreg == 1) & (nbox == 1)))
                     & self.movable & (self.rank == 1)
                     & (np.diff(self.vf_offsets) == self.degree))
        self.sheet = np.zeros(n, dtype=bool)
        self.wings = np.full((len(self.edges), 2), -1, dtype=np.int32)
        layer("rows").sheet_slots(self.vf_offsets, self.vf_faces, corner, candidate,
                                  halfedge_edge, self.edges, self.slot_next, self.slot_prev,
                                  self.slot_codes, self.sheet, self.wings)
        a, b = self.edges[:, 0], self.edges[:, 1]
        self.sheet_edges = (self.interface_edges & self.sheet[a] & self.sheet[b]
                            & (self.wings[:, 0] >= 0) & (self.wings[:, 1] >= 0))

    def _ranks(self, P):
        """The numerical rank of every vertex's constraints (the compiled rows where
        numba is there: both twins decide the same way, to round-off)."""
        rank = np.zeros(len(P), dtype=np.int8)
        layer("rows").region_ranks(
            P, self.faces, self.ridx, len(self.labels), self.vf_offsets, self.vf_faces,
            self.slot_next, self.slot_prev, self.slot_codes, self.box_axes, self.vr_offsets,
            self.vr_labels, RANK_RTOL, rank)
        return rank

    # -- what the smoothers measure
    @property
    def n_points(self):
        return len(self.positions)

    def quantity(self, kernels=None, positions=None):
        """Every real region's volume, by the sigma-sum, in ``labels`` order."""
        P = self.positions if positions is None else np.ascontiguousarray(positions)
        cone6 = np.zeros(len(self.faces))
        layer("rows").face_cones(P, self.faces, cone6)
        L1 = len(self.labels) + 1
        vol = (np.bincount(self.ridx[:, 1], weights=cone6, minlength=L1)
               - np.bincount(self.ridx[:, 0], weights=cone6, minlength=L1))
        return vol[:-1] / 6.0

    def region_volumes(self):
        return dict(zip(self.labels.tolist(), self.quantity().tolist()))

    def _sheet_pairs(self):
        """Pairs of faces of one sheet (the same two labels) that share an edge, and
        +1 where the two are oriented alike, -1 where they are not: the two faces of
        an edge of two faces (one sheet, as every region closes), and at an edge of
        more the two of a label pair when there are exactly two."""
        if getattr(self, "_pairs", None) is None:
            f, r = self.faces, self.regions
            _, _, counts, order = triangle_edges(f, self.n_points)
            first = np.concatenate(([0], np.cumsum(counts)[:-1]))
            two = first[counts == 2]
            f0 = (order[two] // 3).astype(np.int32)
            f1 = (order[two + 1] // 3).astype(np.int32)
            busy = np.flatnonzero(counts > 2)
            if len(busy):
                n_he = counts[busy]
                pos = np.repeat(first[busy] - np.concatenate(([0], np.cumsum(n_he)[:-1])),
                                n_he) + np.arange(int(n_he.sum()))
                face = order[pos] // 3
                edge = np.repeat(busy, n_he)
                lo = np.minimum(r[face, 0], r[face, 1])
                hi = np.maximum(r[face, 0], r[face, 1])
                _, group, gcount = unique_rows(np.column_stack((edge, lo, hi)),
                                               return_inverse=True, return_counts=True)
                group = group.reshape(-1)
                keep = gcount[group] == 2
                k = np.argsort(group[keep], kind="stable")
                pairs = face[keep][k].reshape(-1, 2).astype(np.int32)
                f0 = np.concatenate((f0, pairs[:, 0]))
                f1 = np.concatenate((f1, pairs[:, 1]))
            sign = np.where(r[f0, 0] == r[f1, 0], 1, -1).astype(np.int8)
            self._pairs = (np.ascontiguousarray(f0), np.ascontiguousarray(f1), sign)
        return self._pairs

    def roughness(self, positions=None):
        """Mean dihedral angle (degrees) between neighbouring faces of one sheet."""
        f0, f1, sign = self._sheet_pairs()
        if len(f0) == 0:
            return 0.0
        P = self.positions if positions is None else np.ascontiguousarray(positions)
        return float(layer("rows").sheet_dihedral(P, self.faces, f0, f1, sign))

    @property
    def _initial(self):
        """The input positions relative to ``origin`` (taken when asked for, the same
        values as the working copy's start: not held beside it)."""
        return self._source - self.origin

    def absolute(self):
        return self._source + (self.positions - self._initial)

    def output(self):
        out = self.mesh.copy()
        out.vertices = self.absolute()
        return out

    def neighbors_csr(self):
        return self.vv_offsets, self.vv_indices
