"""
Volume-conserving smoothing of triangle surfaces (thesis chapter 4 and 5.3).

* ``volume-node`` (thesis Alg 4): X <- X + d - (d . n) n with d the move to the
  umbrella centroid of the ring and n = A / |A|, A = sum of e_j x e_{j+1} over the
  ring. Moving one vertex by d changes the volume by exactly d . A / 6.
* ``volume-edge`` (thesis Alg 5): both ends of an edge move toward their joint
  Laplacian targets, then by a common shift h n that makes the exact (quadratic)
  volume change vanish: 6 dV = a . A1 + b . A2 + b . (v x a), v = Pa - Pb.
* ``tsur`` (thesis section 5.3): vertex balance (the single-node method) then
  undulation removal per edge, with the exact linear form of the volume constraint.

A closed surface keeps its volume to round-off, every body on its own; an open
surface keeps its boundary fixed and the signed cone volume from any fixed point.
With ``feature_angle``, crease vertices move only along their crease (projected so
that d . A = 0 still holds) and crease corners stay; edge operations use only
vertices off the creases, and crease vertices are relaxed by node operations in
the same sweep. The guard refuses any move that would flip or collapse a face.

References
----------
.. [1] A. Kuprat, A. Khamayseh, D. George, L. Larkey, "Volume conserving smoothing
   for piecewise linear curves, surfaces, and triple lines", J. Comput. Phys. 172
   (2001) 99-118.
.. [2] TSUR: trapezoidal sub-grid undulation removal for free-surface flow (thesis
   chapter 5, its reference [12]).
.. [3] The thesis on non-parametric area-, volume- and mass-conserving smoothing
   that this package follows (built on [1]_ and [2]_); its numbering is used
   throughout: Alg 4 and 5 and eq. 4.3-4.5 in chapter 4, eq. 5.2 in chapter 5.
"""

import numpy as np

from .. import noise, schedule
from ..options import check_bool, check_relax, check_weights
from ..registry import serves
from .base import Smoother

__all__ = ["VolumeNodeSmoother", "VolumeEdgeSmoother", "TsurSmoother"]


#: the guard's step budgets are taken again when more than this fraction of them is
#: spent (each spent vertex costs exact checks; a new pass costs about as much as
#: exact checks on a few per cent of the vertices)
RETAKE = 0.05

_PARAMETERS = """\
    Parameters
    ----------
    geometry : trimesh.Trimesh
      Consistently wound; closed (positive volume) or open.
    relax : float in (0, 1]
      Under-relaxation omega (thesis eq. 4.5): the fraction of the Laplacian move
      taken before the volume-restoring correction; any value conserves.
    weights : {"umbrella", "edge"}
      Laplacian target: the ring centroid (thesis eq. 4.4) or the inverse-edge-length
      weighted mean of the ring.
    fixed : (k,) int or (N,) bool, optional
      Vertices (indices of ``mesh.vertices``) that must not move.
    feature_angle : float, optional
      Dihedral angle in degrees above which an edge is a crease.
    guard : bool
      Refuse moves that would flip or collapse an incident face (counted in
      ``history``).
    backend : {"auto", "numba", "numpy"}
    weld : bool
      Weld vertices at the same position (UV seams) for topology; duplicates move
      together.
    non_manifold : {"raise", "pin"}
      Edges with more than two faces raise a ValueError, or (``"pin"``) have their
      end points held fixed while the rest is smoothed exactly.
    monotone : bool
      Undo a sweep that raises the mean dihedral angle (exactly: the positions
      before it are restored) and stop there, so that smoothing never makes a mesh
      rougher; ``history`` then marks the sweep ``undone`` and ``converged`` is set.
      Off by default: rounding a cube or a voxel staircase toward a sphere raises
      the mean dihedral angle (flat faces gain curvature) and is what these methods
      are for.
"""


class _Plan:
    """One schedule and its output buffers."""

    def __init__(self, sched):
        self.schedule = sched
        self.moved = np.zeros(len(sched.order))
        self.rejected = np.zeros(len(sched.order), dtype=np.int8)

    def summary(self):
        return (self.moved.max() if len(self.moved) else 0.0), int(self.rejected.sum())


class _VolumeSmoother(Smoother):
    """
    Base of the volume-conserving smoothers; its parameters are theirs.
    """

    kinds = ("surface",)
    conserves = "volume"
    options = ("relax", "weights", "fixed", "feature_angle", "guard", "backend", "weld",
               "non_manifold", "monotone")

    def __init__(self, geometry, *, relax=1.0, weights="umbrella", fixed=None,
                 feature_angle=None, guard=True, backend="auto", weld=True,
                 non_manifold="raise", monotone=False):
        self._setup(geometry, fixed=fixed, feature_angle=feature_angle, backend=backend,
                    weld=weld, non_manifold=non_manifold)
        self.relax = check_relax(relax)
        self.guard = check_bool(guard, "guard")
        self.monotone = check_bool(monotone, "monotone")
        hint = (" (cotangent targets are not available in the conserving methods)"
                if weights == "cotangent" else "")
        self.weights = check_weights(weights, ("umbrella", "edge"), hint)
        self._weighted = weights == "edge"
        t = self.geometry.table
        self._t = t
        # read by the kernels only when the guard is on
        self.vf_ref = self._references() if self.guard else np.zeros((1, 3), np.float32)
        # the guard's step budgets, for the compiled kernels (the numpy twins check
        # every move exactly and take a placeholder)
        self._budgeted = self.guard and self.kernels.name == "numba"
        self._G = np.zeros((t.n_vertices if self._budgeted else 1, 4))
        self._mark = None  # fingerprint of the positions they are valid for
        self._pending = False
        if self._budgeted:
            self._face_ref = self.face_ref
        self._plan()
        self._start()

    def roughness(self):
        """Mean dihedral angle (degrees) of the current positions (compiled)."""
        return self.geometry.roughness(self.kernels)

    def noise_level(self):
        """
        Standard deviation of the input's noise along the normals, estimated from
        the input (see :mod:`trimesh_conserve.noise`); the target of ``sweeps="auto"``.
        """
        if not hasattr(self, "_noise"):
            g, t = self.geometry, self._t
            self._normals0 = noise.vertex_normals(g._initial, t.faces)
            self._noise = noise.noise_level(g._initial, t.faces, t.edges, g.movable)
        return self._noise

    def normal_displacement(self):
        """Root-mean-square displacement of the movable vertices along the input normals."""
        self.noise_level()
        g = self.geometry
        return noise.normal_displacement(g.positions, g._initial, self._normals0, g.movable)

    def _plan(self):  # pragma: no cover - abstract
        """Build the schedules of one sweep."""
        raise NotImplementedError

    def _references(self):
        """
        Reference orientation of every face for the guard, stored per vertex-face slot
        (float32, read in order by the kernels): the sum of the ring area vectors of
        the face's three corners in the input, a local orientation that a single
        folded face does not spoil. Faces whose normal opposes it count as folded.
        """
        t = self._t
        return self.kernels.slot_references(self.geometry.positions, t.faces, t.vf_offsets,
                                            t.vf_faces, t.vf_next, t.vf_prev)

    @property
    def face_ref(self):
        """Reference orientation of every face, (m, 3) (see ``vf_ref``)."""
        t = self._t
        out = np.zeros((t.n_faces, 3), dtype=np.float32)
        out[t.vf_faces] = self.vf_ref
        return out

    def _budgets(self):
        """
        The guard state for the next kernel: the step budgets below which moves need
        no check (see ``guard_numba.guard_budgets``). They stay valid while only the
        kernels move the vertices, so they are taken again (one pass over the faces)
        only when the positions changed since the last kernel (set from outside, or
        a sweep undone) or more than ``RETAKE`` of them are spent.
        """
        if self._budgeted:
            k, t, P = self.kernels, self._t, self.geometry.positions
            mark, spent = k.guard_state(P, self._G)
            if mark != self._mark or spent > RETAKE * len(P):
                k.guard_budgets(P, t.faces, self._face_ref, t.vf_offsets, t.vf_faces, self._G)
            self._pending = True
        return self._G

    def _kernel_done(self):
        """Record the positions the budgets are valid for (after every guarded kernel)."""
        if self._pending:
            self._mark = self.kernels.guard_state(self.geometry.positions, self._G)[0]
            self._pending = False

    def _node_plan(self, vertices):
        return _Plan(schedule.node_schedule(self._t, vertices))

    def _edge_plan(self):
        free = self.geometry.unconstrained
        e = self._t.edges
        active = (free[e[:, 0]] & free[e[:, 1]] & ~self._t.boundary_edges
                  & ~self._t.nonmanifold_edges)
        return _Plan(schedule.edge_schedule(self._t, active))

    def _run_node(self, plan):
        t, g, s = self._t, self.geometry, plan.schedule
        self.kernels.sweep_volume_node(
            g.positions, s.order, s.offsets, t.vf_offsets, t.vf_next, t.vf_prev,
            self.vf_ref, self._budgets(), g.crease_n0, g.crease_n1, self.relax, self._weighted,
            self.guard, plan.moved, plan.rejected)
        self._kernel_done()
        return plan.summary()

    def _run_edge(self, plan, kernel, weighted=None, targets=None):
        """One edge kernel through the guard (``targets`` for ``sweep_target_edge``)."""
        t, g, s = self._t, self.geometry, plan.schedule
        lead = (g.positions,) if targets is None else (g.positions, targets)
        args = lead + (s.order, s.offsets, t.edges, t.edge_wings, t.vf_offsets,
                       t.vf_next, t.vf_prev, self.vf_ref, self._budgets(), self.relax)
        if weighted is not None:
            args = args + (weighted,)
        kernel(*args, self.guard, plan.moved, plan.rejected)
        self._kernel_done()
        return plan.summary()


@serves("volume-node")
class VolumeNodeSmoother(_VolumeSmoother):
    """
    Single-node volume-conserving smoothing (thesis Alg 4; Kuprat et al. 2001).

    Every movable vertex moves to ``X + d - (d . n) n``, with ``d`` the move to its
    Laplacian target (the ring centroid, thesis eq. 4.4) times ``relax`` and
    ``n = A / |A|``, ``A = sum over its faces (X, b, c) of (b - X) x (c - X)``.
    Moving one vertex by ``d`` changes the enclosed volume by exactly ``d . A / 6``,
    so the tangential move keeps it. Crease vertices move along their crease, with
    the move made perpendicular to ``A``.

    {parameters}
    Examples
    --------
    >>> import trimesh, trimesh_conserve as tc
    >>> m = trimesh.creation.icosphere(3)
    >>> s = tc.VolumeNodeSmoother(m).run(5)
    >>> bool(abs(s.to_trimesh().volume / m.volume - 1) < 1e-12)
    True
    """

    method = "volume-node"

    def _plan(self):
        self._nodes = self._node_plan(self.geometry.movable)

    def _sweep(self):
        return self._run_node(self._nodes)


@serves("volume-edge")
class VolumeEdgeSmoother(_VolumeSmoother):
    """
    Edge-relaxation volume-conserving smoothing (thesis Alg 5; Kuprat et al. 2001).

    Both ends X1, X2 of an edge move toward their joint Laplacian targets
    ``X1* = (n2 S1 + S2) / (n1 n2 - 1)``, ``X2* = (X1* + S2) / n2`` (``n_i`` the
    degrees, ``S_i`` the sums of each end's other neighbours; thesis eq. 4.3-4.4),
    by ``d_i = relax (X_i* - X_i)``, then by a common shift ``h u``. With ``Pa`` and
    ``Pb`` the wing vertices of the faces holding X1->X2 and X2->X1 and
    ``v = Pa - Pb``, moving X1 by a and X2 by b changes the volume by exactly
    ``(a . A1 + b . A2 + b . (v x a)) / 6``; the shift's square drops out, so
    ``A = A1 + A2 + v x (d1 - d2)``, ``u = A / |A|`` and
    ``h = -(d1 . A1 + d2 . A2 + d2 . (v x d1)) / |A|`` keep the volume exactly.
    An edge with ``|A|`` below 1e-13 times ``|A1| + |A2|`` is skipped.

    Edges with a fixed or crease end point are skipped; crease vertices are relaxed
    along their creases by single-node operations in the same sweep.

    {parameters}    """

    method = "volume-edge"

    def _plan(self):
        self._edges = self._edge_plan()
        crease = self.geometry.movable & (self.geometry.crease_n0 >= 0)
        self._creases = self._node_plan(crease) if crease.any() else None

    def _sweep(self):
        m, r = self._run_edge(self._edges, self.kernels.sweep_volume_edge, self._weighted)
        if self._creases is not None:
            m2, r2 = self._run_node(self._creases)
            m, r = max(m, m2), r + r2
        return m, r


@serves("tsur")
class TsurSmoother(_VolumeSmoother):
    """
    TSUR mass-conserving smoothing of surfaces (thesis section 5.3).

    One sweep is the vertex balance of every movable vertex (the single-node method
    with the ring centroid as target) followed by undulation removal on every edge
    whose end points are unconstrained. For edge V1 V2: ``n`` = normalised
    ``n1 + n2`` of the two vertex normals (thesis eq. 5.2), ``m`` the midpoint,
    ``h_i = (V_i - m) . n`` and ``p_i = V_i - h_i n``; both vertices go to the same
    height ``h`` above their ``p_i``. The common shift makes the volume of the two
    stars linear in ``h``, so ``h = (sum_i h_i g_i) / (sum_i g_i)`` with
    ``g_i = n . A_i`` keeps it exactly (the thesis' ``h = V / V_u`` is this with
    the stars treated as disjoint). ``relax`` scales both moves.

    On curves TSUR is the edge relaxation (thesis Alg 6 = Alg 3): the registry
    serves ``tc.smooth(path, method="tsur")`` with
    :class:`~trimesh_conserve.AreaEdgeSmoother`; this class takes surfaces only.

    {parameters}    """

    method = "tsur"

    def _plan(self):
        self._nodes = self._node_plan(self.geometry.movable)
        self._edges = self._edge_plan()

    def _sweep(self):
        m1, r1 = self._run_node(self._nodes)
        m2, r2 = self._run_edge(self._edges, self.kernels.sweep_tsur_edge)
        return max(m1, m2), r1 + r2


for _cls in (VolumeNodeSmoother, VolumeEdgeSmoother, TsurSmoother):
    _cls.__doc__ = _cls.__doc__.replace("{parameters}", _PARAMETERS.strip() + "\n")
