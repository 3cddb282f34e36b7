"""
numpy twin of ``plane_numba.py``: the junction pair moves of a region map and the
check that no two segments of its chains meet, vectorised.

``junction_pass`` moves one batch of pairs (a triple junction J with the first point
q of its chain ``k``; the formulas are in :mod:`trimesh_conserve.regions.pairs`).
Its arguments, per junction (rows of the tables):

* ``j_pts`` (m, 3): J's copy on each of its three chains (curve points);
* ``q_pts``, ``r_pts`` (m, 3): the second and third point of each chain;
* ``S`` (m, 3) bool: J starts the chain (else it ends it);
* ``labels`` (m, 3, 2): each chain's (left, right) regions;
* ``along`` (m, 3, W): the points 1 .. W along each chain (-1 past its end), the
  window the guard checks for crossings;

``moved[op]`` gets the op's step (0 if refused) and ``rejected[op]`` 1 if refused.

``segment_hits(A, B, ends, h)`` flags every segment ``A[i] -> B[i]`` that meets
another segment anywhere (touching counts) other than at a shared end point
(``ends``: the two path-vertex ids of each segment). Segments are binned on a grid of
cell size ``h``, hashed into buckets; every pair of a bucket is tested.
"""

import numpy as np

__all__ = ["junction_pass", "segment_hits"]


def _perp(v):
    """(x, y) -> (y, -x): the gradient of ``a x b`` in ``a`` is ``perp(b)``."""
    return np.stack([v[..., 1], -v[..., 0]], axis=-1)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _orient(p, q, r):
    return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
            - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def _meet(p1, p2, p3, p4):
    """Segments p1p2 and p3p4 meet (touching and collinear overlap included)."""
    box = ((np.minimum(p1[..., 0], p2[..., 0]) <= np.maximum(p3[..., 0], p4[..., 0]))
           & (np.minimum(p3[..., 0], p4[..., 0]) <= np.maximum(p1[..., 0], p2[..., 0]))
           & (np.minimum(p1[..., 1], p2[..., 1]) <= np.maximum(p3[..., 1], p4[..., 1]))
           & (np.minimum(p3[..., 1], p4[..., 1]) <= np.maximum(p1[..., 1], p2[..., 1])))
    d1, d2 = _orient(p3, p4, p1), _orient(p3, p4, p2)
    d3, d4 = _orient(p1, p2, p3), _orient(p1, p2, p4)
    return box & (d1 * d2 <= 0) & (d3 * d4 <= 0)


def _window_pairs(k, W):
    """The segment pairs of the window the guard tests: at least one changed by the
    move (the first two of chain k, the first of the others), none sharing a point."""
    c = np.repeat(np.arange(3), W)
    i = np.tile(np.arange(W), 3)
    changed = ((c == k) & (i < 2)) | ((c != k) & (i == 0))
    u, v = np.triu_indices(3 * W, 1)
    share = ((c[u] == c[v]) & (np.abs(i[u] - i[v]) <= 1)) | ((i[u] == 0) & (i[v] == 0))
    test = (changed[u] | changed[v]) & ~share
    return u[test], v[test]


def _window_crosses(P, along, k, newJ, newq):
    """Whether a changed segment would cross another segment of the window (per op)."""
    b, _, W = along.shape
    pts = P[np.maximum(along, 0)]  # (b, 3, W, 2)
    pts[:, k, 0] = newq
    chain = np.concatenate([np.broadcast_to(newJ[:, None, None], (b, 3, 1, 2)), pts], axis=2)
    valid = np.concatenate([np.ones((b, 3, 1), dtype=bool), along >= 0], axis=2)
    A0 = chain[:, :, :-1].reshape(b, -1, 2)
    A1 = chain[:, :, 1:].reshape(b, -1, 2)
    ok = (valid[:, :, :-1] & valid[:, :, 1:]).reshape(b, -1)
    u, v = _window_pairs(k, W)
    hit = _meet(A0[:, u], A1[:, u], A0[:, v], A1[:, v]) & ok[:, u] & ok[:, v]
    return hit.any(axis=1)


def junction_pass(P, ops, k, j_pts, q_pts, r_pts, S, labels, along, relax, moved, rejected):
    """One batch of junction pair moves on chain ``k`` (in place on ``P``)."""
    others = [(k + 1) % 3, (k + 2) % 3]
    jp = j_pts[ops]
    Jx = P[jp[:, 0]]
    q = P[q_pts[ops, k]]
    r = P[r_pts[ops, k]]
    qo = P[q_pts[ops][:, others]]  # (b, 2, 2): the other chains' neighbours
    s = S[ops]
    lab = labels[ops]
    A, B = lab[:, k, 0], lab[:, k, 1]  # chain k: A on its left, B on its right
    ol = lab[:, others]
    cand = ol.reshape(len(ops), 4)  # C: the label of the other chains not A nor B
    C = np.where((cand != A[:, None]) & (cand != B[:, None]), cand, np.iinfo(np.int64).min
                 ).max(axis=1)
    # dA/dJ of a segment at J: perp(other) if J starts it, -perp(other) if it ends it
    rj_o = np.where(s[:, others][..., None], _perp(qo), -_perp(qo))
    sig_C = (ol[..., 0] == C[:, None]).astype(float) - (ol[..., 1] == C[:, None])
    sig_A = (ol[..., 0] == A[:, None]).astype(float) - (ol[..., 1] == A[:, None])
    g_C = 0.5 * (sig_C[..., None] * rj_o).sum(axis=1)
    # the junction's target move, with C's area held
    dJ = relax * ((q + qo[:, 0] + qo[:, 1]) / 3.0 - Jx)
    gg = _dot(g_C, g_C)
    fine = gg > 1e-24 * _dot(Jx - q, Jx - q)
    dJ = dJ - (_dot(dJ, g_C) / np.where(fine, gg, 1.0))[:, None] * g_C
    sgn = np.where(s[:, k], 1.0, -1.0)[:, None]
    # A's change, affine in dq: c0 + dq . w (A is the left of chain k)
    c0 = _dot(dJ, 0.5 * (sig_A[..., None] * rj_o).sum(axis=1)) + 0.5 * _dot(dJ, sgn * _perp(q))
    w = 0.5 * sgn * (_perp(r) - _perp(Jx) - _perp(dJ))  # J-q, q-r and dJ x dq
    dq = relax * (0.5 * (Jx + dJ + r) - q)
    ww = _dot(w, w)
    fine &= ww > 0.0
    dq = dq - ((c0 + _dot(dq, w)) / np.where(fine, ww, 1.0))[:, None] * w
    # the guard: no move longer than half the shortest segment it changes, and no
    # changed segment crossing another segment of the three chains near J
    seg = np.minimum.reduce([np.linalg.norm(q - Jx, axis=1), np.linalg.norm(r - q, axis=1),
                             np.linalg.norm(qo[:, 0] - Jx, axis=1),
                             np.linalg.norm(qo[:, 1] - Jx, axis=1)])
    step = np.maximum(np.linalg.norm(dJ, axis=1), np.linalg.norm(dq, axis=1))
    go = fine & (step < 0.5 * seg) & np.isfinite(step)
    newJ, newq = Jx + dJ, q + dq
    go &= ~_window_crosses(P, along[ops], k, newJ, newq)
    for c in range(3):
        P[jp[go, c]] = newJ[go]
    P[q_pts[ops[go], k]] = newq[go]
    moved[ops] = np.where(go, step, 0.0)
    rejected[ops] = ~go


def _buckets(A, B, h):
    """(bucket of every grid entry, its segment), one entry per cell a segment's box
    covers; cells hashed into a power of two of buckets."""
    lo = np.minimum(A, B)
    hi = np.maximum(A, B)
    base = lo.min(axis=0)
    c0 = np.floor((lo - base) / h).astype(np.int64)
    c1 = np.floor((hi - base) / h).astype(np.int64)
    nx = c1[:, 0] - c0[:, 0] + 1
    ny = c1[:, 1] - c0[:, 1] + 1
    count = nx * ny
    total = int(count.sum())
    size = 1 << max(int(total - 1).bit_length() + 1, 1)
    seg = np.repeat(np.arange(len(A)), count)
    rank = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    cx = c0[seg, 0] + rank // ny[seg]
    cy = c0[seg, 1] + rank % ny[seg]
    key = (cx * 73856093) ^ (cy * 19349663)
    return key & (size - 1), seg


def segment_hits(A, B, ends, h):
    """Flags of the segments that meet a segment they share no end point with."""
    n = len(A)
    hit = np.zeros(n, dtype=bool)
    if n < 2:
        return hit
    bucket, seg = _buckets(A, B, h)
    order = np.argsort(bucket, kind="stable")
    bucket, seg = bucket[order], seg[order]
    start = np.flatnonzero(np.r_[True, bucket[1:] != bucket[:-1]])
    size = np.diff(np.r_[start, len(bucket)])
    end = np.repeat(start + size, size)
    npart = end - np.arange(len(bucket)) - 1
    left = np.repeat(np.arange(len(bucket)), npart)
    right = left + 1 + np.arange(len(left)) - np.repeat(np.cumsum(npart) - npart, npart)
    i, j = seg[left], seg[right]
    e_i, e_j = ends[i], ends[j]
    share = (e_i[:, :, None] == e_j[:, None, :]).any(axis=(1, 2))
    keep = ~share & (i != j)
    i, j = i[keep], j[keep]
    bad = _meet(A[i], B[i], A[j], B[j])
    hit[i[bad]] = True
    hit[j[bad]] = True
    return hit
