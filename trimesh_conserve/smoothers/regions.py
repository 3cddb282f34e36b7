"""
Smoothers of multi-region interface meshes (:mod:`trimesh_conserve.regions`:
``regions[f] = (front, back)``, the normal pointing into ``front``).

Thin classes on :class:`_RegionSmoother`: the geometry
(:class:`~trimesh_conserve.regions.RegionGeometry`) classifies every vertex by the
numerical rank of its region constraints, the schedules give independent batches,
and the sweeps are kernels (``kernels/regions_numba.py`` and its numpy twin
``kernels/regions_numpy.py``, the same batches for both):

* rank 1, an *interface* vertex: moves in the plane orthogonal to its constraints,
  toward the centroid of its neighbours;
* rank 2, a *line* vertex (a triple line, an interface meeting the box, a box edge):
  moves along the line, toward the midpoint of its two line neighbours (Kuprat et
  al. 2001, Alg 5);
* rank 3 (quadruple points, box corners) and line vertices without exactly two line
  neighbours stay fixed, and are counted; with ``volume-edge`` a junction that is not
  a box corner moves in a pair with a line neighbour.

Every move is orthogonal to every constraint at the current positions, so every
region keeps its volume to round-off and the outer box stays a box. A move whose
current constraints have gained rank since the set-up is skipped (counted in
``history`` as ``skipped``), and the guard refuses a move that would turn any
incident face (of any label pair) past the input orientation of its sheet around it
(the sum of its corners' ring area vectors over the faces of its label pair, as
single surfaces take it), or collapse it.
"""

import numbers

import numpy as np

from ..blocks import blocked, cell_grid, unblocked
from ..kernels.tolerances import RANK_RTOL, TINY
from ..options import check_bool, check_outside, check_positive, check_relax, check_taubin
from ..options import check_weights
from ..regions.geometry import RegionGeometry
from ..registry import serves
from ..schedule import edge_schedule, node_schedule
from .base import Smoother
from .untangling import sweep_apart
from .volume import RETAKE

__all__ = ["RegionNodeSmoother", "RegionEdgeSmoother", "RegionTsurSmoother",
           "RegionLaplacianSmoother", "RegionTaubinSmoother"]


#: the guard's budget factor for region sweeps (``guard_numba.slot_budgets``): their
#: exact check compares a face with its reference only, so the budgets need only keep
#: ``o . r`` positive: the change of ``o`` inside them is at most
#: ``(0.75 + 0.75^2 / (2 sqrt 3)) (o . r) = 0.913 (o . r)`` (0.49, the surfaces'
#: factor, also keeps the new normal within 34 degrees of the old one). At 128³, 4
#: edge sweeps took about 15 % less time than with 0.49, the same moves taken
BUDGET = 0.75
#: budgets only for faces with ``o . r > _FLOOR |o|``: inside the budgets a face's
#: ``o . r`` keeps more than 0.087 of its value and ``|o|`` grows by at most 1.92x,
#: so the exact check's ``new . r > TINY |o|`` holds when ``o . r > 22.1 TINY |o|``
#: (the references' fixed point, within 2.7e-5 of unit length, included)
_FLOOR = 25.0 * TINY


#: the step of the Laplacian passes of the region ``volume-edge`` targets
PASS_STEP = 0.9
#: passes of the pair operations of one ``volume-edge`` sweep toward its shared
#: targets. Each pair puts back exactly what its own move would change of every
#: region, so one pass leaves the targets' smooth shrinkage put back pair by pair,
#: as noise: on a 128³ Voronoi volume one sweep reaches a mean sheet dihedral of
#: 10.4 deg toward targets of 2.0. A second pass toward the same targets spreads
#: it (3.46 deg after one sweep with 6 target passes, 1.42 after two, against 4
#: sweeps of one pass to 1.46): each pass stays exact, and the targets, the node
#: operations and the check for crossings are taken once per sweep
PAIR_PASSES = 2


def _check_passes(passes):
    if isinstance(passes, bool) or not isinstance(passes, numbers.Integral) or passes < 0:
        raise ValueError(f"`target_passes` must be a whole number >= 0 (the Laplacian "
                         f"passes of the targets of a sweep; 0 takes each class's own), "
                         f"got {passes!r}")
    return int(passes)


def _laplacian_pass(kernels, g, P, sch, lamb, lamb_line, weighted):
    """One Gauss-Seidel pass of the region Laplacian over the batches ``sch``, on the
    positions ``P`` (in place); returns the longest move."""
    moved = np.zeros(len(sch.order))
    kernels.region_laplacian_sweep(P, sch.order, sch.offsets, sch.stages, sch.pieces,
                                   g.vv_offsets, g.vv_indices, g.box_axes, g.rank, g.line_nb,
                                   lamb, lamb_line, weighted, moved)
    return float(moved.max()) if len(moved) else 0.0


def _outputs(n):
    """The per-operation arrays every region kernel writes."""
    return np.zeros(n), np.zeros(n, np.int8), np.zeros(n, np.int8)


class _RegionSmoother(Smoother):
    """What the region smoothers share: the geometry, the node schedule, the sweep."""

    kinds = ("regions",)
    conserves = None

    def _prepare(self, mesh, regions, outside, fixed, relax, guard, backend):
        if regions is None and not isinstance(mesh, RegionGeometry):
            raise ValueError("`regions` is needed: the (front, back) label pair of every face")
        geom = mesh if isinstance(mesh, RegionGeometry) else RegionGeometry(
            mesh, regions, outside=check_outside(outside), fixed=fixed)
        self._setup(geom, fixed=None, feature_angle=None, backend=backend)
        self.relax = check_relax(relax)
        self.guard = check_bool(guard, "guard")
        g = self.geometry
        # one schedule for both backends (the pairs' laid out in blocks of space)
        self._grid = cell_grid(g.positions, g.edges, g.vv_offsets, g.vv_indices)
        self.schedule = self._nodes(g.movable)
        self.skipped = 0
        self._last_skipped = 0
        self._last_crossings = 0
        self._last_undone = False
        self._last_held = 0
        self._held = None  # the sweep up to which a vertex is held (untangling)
        self._G = np.zeros((g.n_points, 4))
        self._mark = None  # fingerprint of the positions the budgets hold for

    def _nodes(self, movable):
        """The node operations of the ``movable`` vertices, as they are: their few
        batches (7 on a 128³ Voronoi volume) each stream through the tables once, and
        in blocks they took as long or longer (72.7 against 71.9 ms per node sweep,
        34 against 24 ms per target pass)."""
        return unblocked(node_schedule(self.geometry, movable, backend="auto"))

    def _edges(self, active):
        """The pair operations of the ``active`` edges, laid out in blocks of space
        (:mod:`~trimesh_conserve.blocks`): of their many batches (about 36), each would
        read the tables from memory again."""
        g = self.geometry
        return blocked(edge_schedule(g, active, backend="auto"), g.edges[:, 0], self._grid)

    def _budgets(self):
        """
        The guard's step budgets for this sweep (``guard_numba.slot_budgets``): the
        compiled sweeps take a move whose vertices stay inside them unchecked. The
        floor ``_FLOOR`` keeps a budget only where the exact check
        (``new . r > TINY |o|``) must pass. As for single surfaces, they are taken
        again only when the positions changed since the last sweep (set from
        outside) or more than ``RETAKE`` of them are spent: every kernel keeps each
        vertex inside its budget or spends it.
        """
        if self.guard:
            g = self.geometry
            mark, spent = self.kernels.guard_state(g.positions, self._G)
            if mark != self._mark or spent > RETAKE * len(g.positions):
                self.kernels.slot_budgets(g.positions, g.vf_offsets, g.slot_next, g.slot_prev,
                                          g.slot_ref, self._G, _FLOOR, BUDGET)
        return self._G

    def _swept(self):
        """Record the positions the budgets hold for (after every guarded sweep)."""
        if self.guard:
            self._mark = self.kernels.guard_state(self.geometry.positions, self._G)[0]

    @property
    def _rough0(self):
        """The roughness of the input (measured when first asked for)."""
        if getattr(self, "_rough_input", None) is None:
            self._rough_input = self.geometry.roughness(self.geometry._initial)
        return self._rough_input

    def _node_sweep(self):
        """The node operations; returns (max move, rejected, skipped)."""
        g, sch = self.geometry, self.schedule
        moved, rej, skip = _outputs(len(sch.order))
        self.kernels.region_node_sweep(
            g.positions, sch.order, sch.offsets, sch.stages, sch.pieces, g.faces, g.ridx,
            len(g.labels), g.vf_offsets, g.vf_faces, g.vv_offsets, g.vv_indices, g.box_axes,
            g.rank, g.line_nb, g.slot_ref, g.vr_offsets, g.vr_labels, g.sheet, g.slot_next,
            g.slot_prev, g.slot_codes, self.relax, self._weighted, RANK_RTOL, self.guard,
            self._G, moved, rej, skip)
        return _summary(moved, rej, skip)

    def _moves(self):
        """The operations of one sweep; returns (max move, rejected)."""
        self._budgets()
        moved_max, rejected, skipped = self._node_sweep()
        self._swept()
        self.skipped += skipped
        self._last_skipped = skipped
        return moved_max, rejected

    def _sweep(self):
        """The sweep's moves; with the guard, the crossings they make are undone
        (:func:`~trimesh_conserve.smoothers.untangling.sweep_apart`)."""
        return sweep_apart(self) if self.guard else self._moves()

    def sweep(self):
        entry = super().sweep()
        entry["skipped"] = self._last_skipped
        if self.guard:
            entry["crossings"] = self._last_crossings
            entry["undone"] = self._last_undone
            entry["held"] = self._last_held
        return entry

    def region_volumes(self):
        """
        ``{label: volume}`` of the current positions (the sigma-sum). For every
        region's volume in the history, ask for it after each sweep:
        ``s.run(sweeps, callback=lambda entry, s: entry.update(regions=s.region_volumes()))``.
        """
        return self.geometry.region_volumes()

    def to_trimesh(self):
        return self.geometry.output()


def _summary(moved, rej, skip):
    return (float(moved.max()) if len(moved) else 0.0), int(rej.sum()), int(skip.sum())


@serves("laplacian")
class RegionLaplacianSmoother(_RegionSmoother):
    """
    Laplacian smoothing of a multi-region interface mesh as DREAM.3D does it, for
    comparison: interface vertices move toward the centroid of their neighbours,
    triple-line vertices toward the midpoint of their line neighbours (only along the
    line's own points), quadruple points and box corners stay, box vertices stay in
    their box planes. Conserves nothing, and has no guard.

    Parameters
    ----------
    lamb : float
      Step toward the target, > 0; ``lamb_line`` for line vertices (default ``lamb``).
    Others as :class:`RegionNodeSmoother`.
    """

    method = "laplacian"
    options = ("regions", "outside", "fixed", "lamb", "lamb_line", "backend")

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, lamb=0.5,
                 lamb_line=None, backend="auto"):
        self._prepare(geometry, regions, outside, fixed, 1.0, False, backend)
        self.lamb = check_positive(lamb, "lamb")
        self.lamb_line = self.lamb if lamb_line is None else check_positive(lamb_line,
                                                                            "lamb_line")
        self._start()

    def _step(self, lamb, lamb_line):
        g = self.geometry
        return _laplacian_pass(self.kernels, g, g.positions, self.schedule, lamb, lamb_line,
                               False)

    def _sweep(self):
        self._last_skipped = 0
        return self._step(self.lamb, self.lamb_line), 0


@serves("taubin")
class RegionTaubinSmoother(RegionLaplacianSmoother):
    """
    Taubin's two-step smoothing of a multi-region interface mesh, conserving nothing.

    The same vertex classes as :class:`RegionLaplacianSmoother`; a sweep is a lambda
    step then a mu step, ``mu = 1 / (pass_band - 1 / lamb)`` with ``mu < -lamb < 0``.
    """

    method = "taubin"
    options = ("regions", "outside", "fixed", "lamb", "mu", "pass_band", "backend")

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, lamb=0.5, mu=None,
                 pass_band=None, backend="auto"):
        super().__init__(geometry, regions=regions, outside=outside, fixed=fixed, lamb=lamb,
                         backend=backend)
        _, self.mu = check_taubin(self.lamb, mu, pass_band)

    def _sweep(self):
        self._last_skipped = 0
        m1 = self._step(self.lamb, self.lamb_line)
        m2 = self._step(self.mu, self.mu)
        return max(m1, m2), 0


@serves("volume-node")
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
      Refuse a move that would turn an incident face past the input orientation of
      its sheet (see the module notes).
    backend : {"auto", "numba", "numpy"}
      Compiled sweeps (``kernels/regions_numba.py``) or their numpy twin; the same
      batches for both.
    """

    method = "volume-node"
    conserves = "volume"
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


@serves("volume-edge")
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
    counted. Pairs of two classes (``RegionGeometry.mixed_edges``: a line vertex with a
    sheet neighbour or with a junction, not beside a vertex held where a region touches
    itself across an edge) move too, each end toward its own target (a line vertex
    toward the midpoint of its line neighbours, a sheet vertex or a junction toward the
    centroid of its ring), with the least-norm shift; a junction (rank 3: a quadruple
    point, or a triple line meeting the box) with its 4 regions (or 3 and a box plane)
    makes the shift unique, the 3-D analogue of the junction pairs of 2-D label maps.
    These pairs are taken when the shift is at most ``SHIFT_TRUST`` times the longer of
    the moves. They let a triple line trade volume with the sheets beside it, which its
    pairs along itself cannot. Line vertices at the ends of lines (and every vertex
    without an edge operation) are relaxed by the node operation of
    :class:`RegionNodeSmoother` in the same sweep.

    By default (``target_passes=6``) every pair moves toward shared targets: the
    positions after ``target_passes`` Jacobi passes of the region Laplacian from the
    current ones (a step of ``PASS_STEP`` toward the ring centroid, along its line for
    a line vertex, junctions and box corners held; the steps of
    :class:`RegionLaplacianSmoother`, every vertex from the last pass's positions),
    with the same least-norm shift, taken only when it is at most ``SHIFT_TRUST``
    times the longer move, in ``PAIR_PASSES`` (2) passes of the pair operations
    toward the same targets. The targets carry a stair several vertices along in one
    sweep, where the thesis's targets reach only the ring; the second pass spreads
    what the first put back of every region pair by pair. On a 128³ Voronoi volume
    with 300 grains, 2 sweeps reach a mean sheet dihedral of 1.42 deg (1.5x what
    VTK's default smoothing reaches is 1.47), where each class's own targets
    (``target_passes=0``, one pass) took 7 (the measures of the Jacobi passes: the
    docs' performance page). The guard undoes the crossings of faces that share a
    vertex, and of faces near the copies of split corners that share none, after
    every sweep (:func:`~trimesh_conserve.smoothers.untangling.sweep_apart`); with
    it no face crossed another on Voronoi and Potts volumes of 20³ to 128³, on
    random fragmented volumes and on grains that touch themselves across an edge or
    at a corner (:func:`~trimesh_conserve.checks.crossing_faces` over every face).

    Parameters
    ----------
    target_passes : int >= 0
      Laplacian passes for the targets of a sweep (default 6; 0: each class's own
      targets, the thesis's, in one pass of the pair operations). Halved after every
      sweep that was undone, to at least 1 (:meth:`sweep`).
    Others as :class:`RegionNodeSmoother`.
    """

    method = "volume-edge"
    options = RegionNodeSmoother.options + ("target_passes",)

    def __init__(self, geometry, *, regions=None, outside=-1, fixed=None, relax=1.0,
                 weights="umbrella", guard=True, target_passes=6, backend="auto"):
        self.target_passes = _check_passes(target_passes)
        self.passes = self.target_passes  #: the next sweep's (halved when one is undone)
        self.pair_passes = PAIR_PASSES
        super().__init__(geometry, regions=regions, outside=outside, fixed=fixed, relax=relax,
                         weights=weights, guard=guard, backend=backend)

    def _plan(self):
        g = self.geometry
        # the targets' passes visit every movable vertex, in memory order
        self.pass_plan = np.flatnonzero(g.movable) if self.target_passes else None
        active = g.interface_edges | g.triple_edges | g.mixed_edges
        self.edge_plan = self._edges(active)
        covered = np.zeros(g.n_points, dtype=bool)
        covered[g.edges[active].ravel()] = True
        self.schedule = self._nodes(g.movable & ~covered)

    def targets(self):
        """The targets of the next sweep's pairs: ``target_passes`` Jacobi passes of the
        region Laplacian from the current positions (an empty (0, 3) array with none:
        each class's own)."""
        g, V = self.geometry, self.pass_plan
        if not self.target_passes:
            return np.zeros((0, 3))
        T, spare = g.positions.copy(), g.positions.copy()
        for _ in range(self.passes):
            self.kernels.region_laplacian_pass(T, spare, V, g.vv_offsets, g.vv_indices,
                                               g.box_axes, g.rank, g.line_nb, PASS_STEP,
                                               self._weighted)
            T, spare = spare, T
        return T

    def sweep(self):
        """One sweep, its ``target_passes`` in ``history``; after an undone sweep the
        later ones take half the passes (at least 1): gentler targets, where the pairs
        could not take these without faces crossing (docs: performance)."""
        used = self.passes
        entry = super().sweep()
        if self.target_passes:
            entry["target_passes"] = used
        if entry.get("undone") and self.passes > 1:
            self.passes //= 2
        return entry

    def _stuck(self, entry):  # with fewer passes the next sweep is another one
        return super()._stuck(entry) and not entry.get("target_passes", 0) > self.passes

    def _moves(self):
        self._budgets()
        m1, r1, s1 = self._node_sweep()  # node operations of the uncovered vertices
        g, sch = self.geometry, self.edge_plan
        T = self.targets()
        moved, rej, skip = _outputs(len(sch.order))
        m2 = r2 = s2 = 0
        # toward given targets, PAIR_PASSES passes (toward each class's own, one)
        for p in range(self.pair_passes if len(T) else 1):
            if p:  # the budgets the last pass spent, taken again
                self._swept()
                self._budgets()
            self.kernels.region_edge_sweep(
                g.positions, T, sch.order, sch.offsets, sch.stages, sch.pieces, g.edges,
                g.edge_kind, g.faces, g.ridx, len(g.labels), g.vf_offsets, g.vf_faces,
                g.vv_offsets, g.vv_indices, g.box_axes, g.rank, g.line_nb, g.slot_ref,
                g.vr_offsets, g.vr_labels, g.sheet_edges, g.wings, g.slot_next,
                g.slot_prev, g.slot_codes, self.relax, self._weighted, RANK_RTOL, self.guard,
                self._G, moved, rej, skip)
            m, r, k = _summary(moved, rej, skip)
            m2, r2, s2 = max(m2, m), r2 + r, s2 + k
        self._swept()
        self.skipped += s1 + s2
        self._last_skipped = s1 + s2
        return max(m1, m2), r1 + r2


@serves("tsur")
class RegionTsurSmoother(RegionNodeSmoother):
    """
    TSUR mass-conserving smoothing of a multi-region interface mesh (thesis section
    5.3): the vertex balance of every movable vertex (the node operation of
    :class:`RegionNodeSmoother`), then undulation removal on every interface edge
    inside the box between two regions A, B: both ends go to the same height along
    ``n`` (the normalised sum of their unit ``N_A``) above the plane through the
    edge's midpoint, at ``h = (h1 g1 + h2 g2) / (g1 + g2)`` with ``g_i = dot(n, N_A(x_i))``.
    The two moves are parallel, so their cross term vanishes and both regions keep
    their volumes exactly. Parameters as :class:`RegionNodeSmoother`.
    """

    method = "tsur"

    def _plan(self):
        self.edge_plan = self._edges(self.geometry.tsur_edges)

    def _moves(self):
        self._budgets()
        m1, r1, s1 = self._node_sweep()  # vertex balance
        g, sch = self.geometry, self.edge_plan
        moved, rej, skip = _outputs(len(sch.order))
        self.kernels.region_tsur_sweep(
            g.positions, sch.order, sch.offsets, sch.stages, sch.pieces, g.edges,
            g.tsur_label, g.faces, g.ridx, g.vf_offsets, g.vf_faces, g.vv_offsets,
            g.vv_indices, g.sheet, g.slot_next, g.slot_prev, g.slot_codes, g.slot_ref,
            self.relax, self.guard, self._G, moved, rej, skip)
        m2, r2, s2 = _summary(moved, rej, skip)
        self._swept()
        self.skipped += s1 + s2
        self._last_skipped = s1 + s2
        return max(m1, m2), r1 + r2
