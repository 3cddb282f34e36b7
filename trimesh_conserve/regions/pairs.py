"""
Junctions of a region map that move: a triple junction paired with a chain
neighbour, exactly (REGIONS.md, the plane).

At an inner triple junction J of regions A, B, C, pair J with q, the first point of
one of its chains c (regions A | B); C is the region that c does not border. Moving
J by dJ and q by dq changes

* C by ``dJ . g_C(J)`` only (C has no segment at q), so ``dJ`` is the junction's
  target move projected normal to ``g_C(J)``: C stays exactly;
* A by ``c0 + dq . w``, affine in ``dq`` once ``dJ`` is fixed: the bilinear term of
  the segment J-q folds into ``w``. ``dq`` is q's target move less its component
  along ``w`` that the area needs: A stays exactly;
* B by ``-(dA + dC) = 0``: every segment adds to one region what it takes from the
  other.

So a junction has its 2 degrees of freedom less one, and q its 2 less one, and both
regions' areas hold to round-off. Targets are the ring means: J towards the mean of
its three chain neighbours, q towards the middle of its new neighbours. A pass pairs
every junction with its chain ``k`` (k = 0, 1, 2 in turn over a sweep's three
passes); pairs that share a point run in different batches. A move longer than half
the shortest segment it changes is refused (the guard), so no chain is pushed across
another.

Junctions on the image border, of four or more chains, or of fewer than three
distinct regions stay fixed, and a chain of one segment (junction to junction) gives
no pair.
"""

import numpy as np

from .plane import areas_about_centres

__all__ = ["JunctionPairs", "WINDOW"]

#: chain points along each chain from a junction that the guard checks for crossings
WINDOW = 4


def _cell_size(A, B):
    """The crossing check's grid cell: twice the median extent of a segment, larger
    where long segments would cover more than a few cells each on average."""
    ext = np.maximum(np.abs(B - A).max(axis=1), 0.0)
    h = 2.0 * float(np.median(ext)) if len(ext) else 1.0
    span = float(np.ptp(np.r_[A, B], axis=0).max()) if len(ext) else 1.0
    h = max(h, span * 2.0 ** -20) if span > 0 else 1.0
    if not np.isfinite(h) or h <= 0:
        return 1.0
    while True:
        cells = ((np.floor(np.maximum(A, B) / h) - np.floor(np.minimum(A, B) / h) + 1)
                 .prod(axis=1).sum())
        if cells <= 8 * len(A) + 64:
            return h
        h *= 2.0


def _batches(points):
    """
    Split ops (rows of ``points``, the curve-point ids each op reads or writes)
    into batches whose ops share no point: a greedy colouring by smallest op id.
    """
    n = len(points)
    batch = np.full(n, -1, dtype=np.int64)
    flat = points.reshape(-1)
    width = points.shape[1]
    size = int(flat.max()) + 1 if len(flat) else 0
    colour = 0
    while (batch < 0).any():
        live = np.nonzero(batch < 0)[0]
        low = np.full(size, n, dtype=np.int64)
        np.minimum.at(low, points[live].reshape(-1), np.repeat(live, width))
        won = live[(low[points[live]] == live[:, None]).all(axis=1)]
        batch[won] = colour
        colour += 1
    return [np.nonzero(batch == c)[0] for c in range(colour)]


class JunctionPairs:
    """
    The pair moves of a region map's inner triple junctions.

    Parameters
    ----------
    adapter : RegionPathAdapter
    kernels : Backend
      The compiled or numpy sweep functions (``junction_pass``, ``segment_hits``).
    relax : float
      Fraction of the way to the targets.
    """

    def __init__(self, adapter, kernels, relax=1.0):
        self.relax = float(relax)
        self.kernels = kernels
        curves, reg = adapter.curves, adapter.regions
        vi, off = adapter.vertex_index, curves.offsets
        n_ent = len(off) - 1
        first, last = off[:-1], off[1:] - 1
        length = np.diff(off)
        closed = curves.closed
        nv = len(adapter.vertices)
        # chain ends at each vertex: (entity, end) with end 0 = start, 1 = end
        ent = np.r_[np.arange(n_ent), np.arange(n_ent)]
        end = np.r_[np.zeros(n_ent, np.int64), np.ones(n_ent, np.int64)]
        ok = ~np.r_[closed, closed]
        ent, end = ent[ok], end[ok]
        at = vi[np.where(end == 0, first[ent], last[ent])]
        count = np.bincount(at, minlength=nv)
        border = np.zeros(nv, dtype=bool)
        out_ent = (reg == adapter.outside).any(axis=1)
        border[vi[np.r_[first, last][np.r_[out_ent, out_ent]]]] = True
        triple = (count[at] == 3) & ~border[at]
        order = np.argsort(at[triple], kind="stable")
        J = at[triple][order].reshape(-1, 3)[:, 0]
        E = ent[triple][order].reshape(-1, 3)  # the three chains of each junction
        S = end[triple][order].reshape(-1, 3) == 0  # J is the chain's start
        labs = reg[E]  # (J, 3, 2)
        six = np.sort(labs.reshape(len(J), 6), axis=1)
        keep = (np.diff(six, axis=1) != 0).sum(axis=1) == 2  # three distinct regions
        self.J, self.E, self.S, self.labels = J[keep], E[keep], S[keep], labs[keep]
        m = len(self.J)
        # curve points: J's copy on each chain, the chain's second and third points
        self.j_pts = np.where(self.S, first[self.E], last[self.E])
        step = np.where(self.S, 1, -1)
        self.q_pts = self.j_pts + step
        self.r_pts = self.j_pts + 2 * step
        self.long = length[self.E] >= 3  # q is an inner point (r exists)
        # the points 1 .. WINDOW along each chain (-1 past its end): the guard's window
        reach = np.arange(1, WINDOW + 1)
        along = self.j_pts[..., None] + step[..., None] * reach
        inside = reach <= (length[self.E] - 1)[..., None]
        self.along = np.where(inside, along, -1)  # (J, 3, WINDOW)
        self.n = m
        self._vertex = vi  # batches by path vertex: a junction's copies are one point
        self.active = np.ones(m, dtype=bool)  # junctions not held by the crossing guard
        # the segments of the curves, as curve-point pairs (for the crossing check)
        nxt = np.asarray(curves.next)
        has = nxt >= 0
        self._seg = np.column_stack([np.nonzero(has)[0], nxt[has]])
        self._ends = np.ascontiguousarray(vi[self._seg])
        self._offsets, self._regions, self._outside = off, reg, adapter.outside

    def sweep(self, P, movable):
        """
        Three passes of pair moves on the curve positions ``P`` (in place).

        Returns
        -------
        max_move : float
        rejected : int
        """
        key = (id(movable), self.active.tobytes())
        if getattr(self, "_key", None) != key:  # the batches change only with `hold`
            self._key, self._plan = key, self._schedule(movable)
        moved = np.zeros(self.n)
        rejected = np.zeros(self.n, dtype=np.int8)
        max_move, count = 0.0, 0
        for k, batch in self._plan:
            self.kernels.junction_pass(P, batch, k, self.j_pts, self.q_pts, self.r_pts, self.S,
                                       self.labels, self.along, self.relax, moved, rejected)
            max_move = max(max_move, float(moved[batch].max()))
            count += int(rejected[batch].sum())
        return max_move, count

    def _schedule(self, movable):
        """``(k, ops)`` of every batch of a sweep: pairs on chain k = 0, 1, 2 in turn,
        the pairs of one batch sharing no path vertex."""
        plan = []
        for k in range(3):
            ops = np.nonzero(self.long[:, k] & movable[self.q_pts[:, k]] & self.active)[0]
            if not len(ops):
                continue
            others = [(k + 1) % 3, (k + 2) % 3]
            pts = np.column_stack([self.j_pts[ops], self.q_pts[ops, k], self.r_pts[ops, k],
                                   self.q_pts[ops][:, others]])
            plan += [(k, np.ascontiguousarray(ops[b])) for b in _batches(self._vertex[pts])]
        return plan

    def region_areas(self, P):
        """``(labels, areas)`` of every region but ``outside``, from curve positions."""
        seg = self._seg
        curve = np.searchsorted(self._offsets, seg[:, 0], side="right") - 1
        labels, area = areas_about_centres(P, seg[:, 0], seg[:, 1], self._regions[curve, 0],
                                           self._regions[curve, 1])
        keep = labels != self._outside
        return labels[keep], area[keep]

    def crossing_points(self, P):
        """
        Path vertices of segments that meet another segment anywhere but at a
        shared end point (a crossing, or an end point on another's inside).
        """
        seg = self._seg
        A, B = np.ascontiguousarray(P[seg[:, 0]]), np.ascontiguousarray(P[seg[:, 1]])
        if not hasattr(self, "_cell"):  # chains keep their segment lengths nearly
            self._cell = _cell_size(A, B)  # (the grid only sets the cost, not the result)
        hit = self.kernels.segment_hits(A, B, self._ends, self._cell)
        return np.unique(self._ends[hit])

    def hold(self, vertices):
        """Hold the junctions whose pairs reach any of these path vertices."""
        if self.n == 0:  # no junction to hold
            return 0
        pts = np.concatenate([self.j_pts, self.q_pts, self.r_pts,
                              np.maximum(self.along.reshape(self.n, -1), 0)], axis=1)
        near = np.isin(self._vertex[pts], vertices).any(axis=1)
        self.active &= ~near
        return int(near.sum())
