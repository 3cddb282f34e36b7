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
import shapely

from .plane import areas_about_centres

__all__ = ["JunctionPairs", "WINDOW"]

#: chain points along each chain from a junction that the guard checks for crossings
WINDOW = 4


def _perp(v):
    """(x, y) -> (y, -x): the gradient of ``a x b`` in ``a`` is ``perp(b)``."""
    return np.stack([v[..., 1], -v[..., 0]], axis=-1)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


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
    relax : float
      Fraction of the way to the targets.
    """

    def __init__(self, adapter, relax=1.0):
        self.relax = float(relax)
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
        self._offsets, self._regions, self._outside = off, reg, adapter.outside

    def sweep(self, P, movable):
        """
        Three passes of pair moves on the curve positions ``P`` (in place).

        Returns
        -------
        max_move : float
        rejected : int
        """
        max_move, rejected = 0.0, 0
        for k in range(3):
            ops = np.nonzero(self.long[:, k] & movable[self.q_pts[:, k]] & self.active)[0]
            if not len(ops):
                continue
            others = [(k + 1) % 3, (k + 2) % 3]
            pts = np.column_stack([self.j_pts[ops], self.q_pts[ops, k], self.r_pts[ops, k],
                                   self.q_pts[ops][:, others]])
            for batch in _batches(self._vertex[pts]):
                mv, rej = self._pass(P, ops[batch], k, others)
                max_move, rejected = max(max_move, mv), rejected + rej
        return max_move, rejected

    def _pass(self, P, ops, k, others):
        jp = self.j_pts[ops]  # (b, 3): J's three copies
        Jx = P[jp[:, 0]]
        q = P[self.q_pts[ops, k]]
        r = P[self.r_pts[ops, k]]
        qo = P[self.q_pts[ops][:, others]]  # (b, 2, 2): the other chains' neighbours
        S = self.S[ops]
        lab = self.labels[ops]  # (b, 3, 2): (left, right) of each chain
        A, B = lab[:, k, 0], lab[:, k, 1]  # chain k: A on its left, B on its right
        ol = lab[:, others]  # (b, 2, 2)
        # C: the label of the other chains that is neither A nor B
        cand = ol.reshape(len(ops), 4)
        C = np.where((cand != A[:, None]) & (cand != B[:, None]), cand, np.iinfo(np.int64).min
                     ).max(axis=1)
        # dA/dJ of a segment at J: perp(other) if J starts it, -perp(other) if it ends it
        so = S[:, others]  # (b, 2)
        rj_o = np.where(so[..., None], _perp(qo), -_perp(qo))  # (b, 2, 2)
        sig_C = (ol[..., 0] == C[:, None]).astype(float) - (ol[..., 1] == C[:, None])
        sig_A = (ol[..., 0] == A[:, None]).astype(float) - (ol[..., 1] == A[:, None])
        g_C = 0.5 * (sig_C[..., None] * rj_o).sum(axis=1)
        # the junction's target move, with C's area held
        target = (q + qo.sum(axis=1)) / 3.0
        dJ = self.relax * (target - Jx)
        gg = _dot(g_C, g_C)
        fine = gg > 1e-24 * _dot(Jx - q, Jx - q)
        dJ = dJ - (_dot(dJ, g_C) / np.where(fine, gg, 1.0))[:, None] * g_C
        sk = S[:, k]
        # A's change, affine in dq: c0 + dq . w (A is the left of chain k: sign +1)
        c0 = 0.5 * (sig_A[..., None] * rj_o).sum(axis=1)
        c0 = _dot(dJ, c0)
        c0 = c0 + 0.5 * _dot(dJ, np.where(sk[:, None], _perp(q), -_perp(q)))
        w = np.where(sk[:, None], -_perp(Jx), _perp(Jx))  # the far end of J-q
        w = w + np.where(sk[:, None], _perp(r), -_perp(r))  # the segment q-r
        w = w - np.where(sk[:, None], _perp(dJ), -_perp(dJ))  # dJ x dq (bilinear term)
        w = 0.5 * w
        dq = self.relax * (0.5 * (Jx + dJ + r) - q)
        ww = _dot(w, w)
        fine &= ww > 0.0
        dq = dq - ((c0 + _dot(dq, w)) / np.where(fine, ww, 1.0))[:, None] * w
        # the guard: no move longer than half the shortest segment it changes, and
        # no changed segment crossing another segment of the three chains near J
        seg = np.minimum.reduce([np.linalg.norm(q - Jx, axis=1), np.linalg.norm(r - q, axis=1),
                                 np.linalg.norm(qo[:, 0] - Jx, axis=1),
                                 np.linalg.norm(qo[:, 1] - Jx, axis=1)])
        step = np.maximum(np.linalg.norm(dJ, axis=1), np.linalg.norm(dq, axis=1))
        go = fine & (step < 0.5 * seg) & np.isfinite(step)
        newJ = Jx + dJ
        go &= ~self._crosses(P, ops, k, others, newJ, q + dq)
        for c in range(3):
            P[jp[go, c]] = newJ[go]
        P[self.q_pts[ops[go], k]] = (q + dq)[go]
        return (float(step[go].max()) if go.any() else 0.0), int((~go).sum())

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
        lines = shapely.linestrings(np.stack([P[seg[:, 0]], P[seg[:, 1]]], axis=1))
        i, j = shapely.STRtree(lines).query(lines, predicate="intersects")
        vi = self._vertex
        ends_i, ends_j = vi[seg[i]], vi[seg[j]]
        share = (ends_i[:, :, None] == ends_j[:, None, :]).any(axis=(1, 2))
        bad = (i < j) & ~share
        return np.unique(np.r_[ends_i[bad].ravel(), ends_j[bad].ravel()])

    def hold(self, vertices):
        """Hold the junctions whose pairs reach any of these path vertices."""
        pts = np.concatenate([self.j_pts, self.q_pts, self.r_pts,
                              np.maximum(self.along.reshape(self.n, -1), 0)], axis=1)
        near = np.isin(self._vertex[pts], vertices).any(axis=1)
        self.active &= ~near
        return int(near.sum())

    def _crosses(self, P, ops, k, others, newJ, newq):
        """Whether a changed segment would cross a segment of the window (per op)."""
        along = self.along[ops]  # (b, 3, WINDOW)
        b = len(ops)
        # the window after the move: J, then each chain's points (q moved on chain k)
        pts = P[np.maximum(along, 0)]  # (b, 3, W, 2)
        pts[:, k, 0] = newq
        ok = along >= 0
        chain = np.concatenate([np.broadcast_to(newJ[:, None, None], (b, 3, 1, 2)), pts], axis=2)
        valid = np.concatenate([np.ones((b, 3, 1), dtype=bool), ok], axis=2)
        a0, a1 = chain[:, :, :-1], chain[:, :, 1:]  # (b, 3, W, 2): segments i -> i + 1
        seg_ok = valid[:, :, :-1] & valid[:, :, 1:]
        A0, A1 = a0.reshape(b, -1, 2), a1.reshape(b, -1, 2)
        okf = seg_ok.reshape(b, -1)
        n = A0.shape[1]
        c = np.repeat(np.arange(3), WINDOW)
        i = np.tile(np.arange(WINDOW), 3)
        # segment pairs to test: at least one changed (the first two of chain k, the
        # first of the others), and not sharing an end point
        changed = ((c == k) & (i < 2)) | ((c != k) & (i == 0))
        u, v = np.triu_indices(n, 1)
        share = ((c[u] == c[v]) & (np.abs(i[u] - i[v]) <= 1)) | ((i[u] == 0) & (i[v] == 0))
        test = (changed[u] | changed[v]) & ~share
        u, v = u[test], v[test]

        def orient(p, q, r):
            return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                    - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

        p1, p2, p3, p4 = A0[:, u], A1[:, u], A0[:, v], A1[:, v]
        d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
        d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
        hit = (d1 * d2 <= 0) & (d3 * d4 <= 0) & okf[:, u] & okf[:, v]
        return hit.any(axis=1)
