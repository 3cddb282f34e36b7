"""
The numpy twin of ``regions_numba.py``: the sweeps of the multi-region smoothers,
vectorised per batch, with the same functions and signatures, and the same small
solves (``rows_numpy.py``, the twin of ``rows_numba.py``).

Labels are indices ``0 .. L - 1`` of the real regions and ``L`` for ``outside``
(``ridx[f] = (front, back)``). Every function writes ``moved``, ``rejected`` and
``skipped`` per operation (``moved`` only for ``region_laplacian_sweep``).

The compiled twin runs the operations of sheet vertices and edges (``sheet``,
``sheet_edges``, ``wings``, ``s_next``, ``s_prev``: one constraint) through the
single-surface moves; here every operation takes the general rows, which give the
same moves to round-off, so ``sheet``, ``sheet_edges`` and ``wings`` are accepted and
not read (the guard reads ``s_next``, ``s_prev``: its faces as the slots turn them,
as the compiled guard takes them). ``G``, the
guard's step budgets of the compiled sweeps, is not read either: here every move is
checked exactly, which gives the same decisions.
"""

import numpy as np

from ..arrays import gather
from .rows_numpy import _area_vectors, _constraints, _orthonormal
from .tolerances import (EXACT_RTOL, KMAX, REF_SCALE, RESIDUAL_RTOL, ROUNDOFF,
                         SHIFT_TRUST, TINY)

#: a reference's fixed point, read as in the numba twin (``guard_numba._INV_REF``)
_INV_REF = 1.0 / REF_SCALE

__all__ = ["region_node_sweep", "region_edge_sweep", "region_tsur_sweep",
           "region_laplacian_sweep", "region_laplacian_pass"]


def _batches(order, offsets):
    for b in range(len(offsets) - 1):
        yield b, order[offsets[b]:offsets[b + 1]]


def _ring_sums(P, V, vv_off, vv_idx, weighted, skip=None):
    """
    Weights and weighted sums of every vertex's neighbours: unit weights, or inverse
    edge lengths when ``weighted``. With ``skip`` (one vertex per row) that
    neighbour's weight is returned apart and left out of the sums.
    """
    flat, seg, counts = gather(vv_off, V)
    nb = vv_idx[flat]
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


def _targets(P, V, vv_off, vv_idx, rank, line_nb, weighted=False):
    """Weighted centroid of the neighbours (rank 1) or midpoint of the line neighbours
    (rank 2)."""
    total, sums, _ = _ring_sums(P, V, vv_off, vv_idx, weighted)
    target = sums / np.maximum(total, 1e-300)[:, None]
    line = rank[V] == 2
    ln = line_nb[V[line]]
    target[line] = 0.5 * (P[ln[:, 0]] + P[ln[:, 1]])
    return target


def _turned(P, V, moves, vf_off, s_next, s_prev, slot_ref, done=None):
    """
    True where a face around V turns past its reference orientation (or collapses)
    once every ``(vertices, new positions)`` of ``moves`` is applied; faces already
    turned may unfold. Every face as V's slot turns it, with the slot's reference
    (the numba twin's arithmetic). With ``done`` (a vertex per V), not the faces that
    also hold it (checked around it already, as the numba twin skips them).
    """
    flat, seg, counts = gather(vf_off, V)
    owner = np.repeat(np.arange(len(V)), counts)
    a, b = s_next[flat], s_prev[flat]
    if done is not None:
        keep = (a != done[owner]) & (b != done[owner])
        flat, owner, a, b = flat[keep], owner[keep], a[keep], b[keep]
    tri = np.stack([V[owner], a, b], axis=1)
    X = P[tri]
    old = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    for W, new in moves:
        X = np.where((tri == W[owner][:, None])[..., None], new[owner][:, None, :], X)
    A = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    ref = slot_ref[flat].astype(np.float64) * _INV_REF

    def dot(u, w):  # in the numba twin's order
        return u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1] + u[:, 2] * w[:, 2]

    was_ok = dot(old, ref) > 0
    bad = was_ok & (dot(A, ref) <= TINY * np.sqrt(dot(old, old)))
    out = np.zeros(len(V), dtype=bool)
    np.logical_or.at(out, owner[bad], True)
    return out


def region_node_sweep(P, order, offsets, stages, pieces, faces, ridx, L, vf_off, vf_faces,
                      vv_off, vv_idx, box, rank, line_nb, slot_ref, vr_off, vr_lab, sheet,
                      s_next, s_prev, codes, relax, weighted, rtol, guard, G, moved, rejected,
                      skipped):
    """Node operations: every move in the null space of the vertex's constraints."""
    k = int(np.diff(vr_off).max(initial=0))
    for b, V in _batches(order, offsets):
        lo = offsets[b]
        rows = slice(lo, lo + len(V))
        M = _constraints(P, V, faces, ridx, L, vf_off, vf_faces, box, k)
        Q, _, r, K, _ = _orthonormal(M, np.zeros(M.shape[:2]), rtol)
        # the rank must be the set-up's: what the move keeps is what it was planned for
        ok = (r == rank[V]) & (r < 3) & (np.diff(vr_off)[V] <= KMAX)
        d = relax * (_targets(P, V, vv_off, vv_idx, rank, line_nb, weighted) - P[V])
        sn = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        # rank 1: the plane orthogonal to the kept row; rank 2: the line along the
        # cross product of the kept rows (accurate in every component, also where
        # the rows are nearly parallel)
        one = r == 1
        d[one] -= np.einsum("ij,ij->i", d[one], Q[one, 0])[:, None] * Q[one, 0]
        two = r == 2
        t = np.cross(K[two, 0], K[two, 1])
        t /= np.where(two[two], np.linalg.norm(t, axis=1), 1.0)[:, None]
        d[two] = np.einsum("ij,ij->i", d[two], t)[:, None] * t
        # on a box plane the move is in it to round-off: make it exactly so
        d = np.where(box[V], 0.0, d)
        dn = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        # a target where the constraints allow no move: nothing to do (not skipped)
        d[ok & (dn <= TINY * sn)] = 0.0
        # exact for every constraint, whatever the rank cut kept: a row that the move
        # does not keep (a nearly dependent constraint) skips it; allowed is the
        # round-off of the projection of the step s
        off = np.abs(np.einsum("bkj,bj->bk", M, d)).max(axis=1, initial=0.0)
        ok &= off <= EXACT_RTOL * dn + ROUNDOFF * sn
        new = P[V] + d
        ok &= np.isfinite(new).all(axis=1)
        bad = np.zeros(len(V), dtype=bool)
        if guard and ok.any():
            bad[ok] = _turned(P, V[ok], [(V[ok], new[ok])], vf_off, s_next, s_prev,
                              slot_ref)
        apply = ok & ~bad
        P[V[apply]] = new[apply]
        moved[rows] = np.where(apply, np.linalg.norm(d, axis=1), 0.0)
        rejected[rows] = bad
        skipped[rows] = ~ok


def region_laplacian_sweep(P, order, offsets, stages, pieces, vv_off, vv_idx, box, rank,
                           line_nb, lamb, lamb_line, weighted, moved):
    """Laplacian steps (conserving nothing): interface vertices toward the centroid of
    their neighbours by ``lamb`` (weighted by inverse edge lengths when ``weighted``),
    line vertices toward the midpoint of their line neighbours by ``lamb_line``, box
    vertices within their box planes."""
    for b, V in _batches(order, offsets):
        lo = offsets[b]
        w = np.where(rank[V] == 2, lamb_line, lamb)[:, None]
        d = w * (_targets(P, V, vv_off, vv_idx, rank, line_nb, weighted) - P[V])
        d = np.where(box[V], 0.0, d)  # stay in the box planes
        new = P[V] + d
        ok = np.isfinite(new).all(axis=1)
        P[V[ok]] = new[ok]
        moved[lo:lo + len(V)] = np.where(ok, np.linalg.norm(d, axis=1), 0.0)


def region_laplacian_pass(P, out, order, vv_off, vv_idx, box, rank, line_nb, lamb, weighted):
    """One Jacobi pass of the region Laplacian from ``P`` into ``out`` at the vertices
    ``order`` (the steps of ``region_laplacian_sweep``, ``lamb`` for every class); a
    step that is not finite is not taken."""
    V = order
    d = lamb * (_targets(P, V, vv_off, vv_idx, rank, line_nb, weighted) - P[V])
    d = np.where(box[V], 0.0, d)
    ok = np.isfinite(d[:, 0] + d[:, 1] + d[:, 2])
    out[V] = np.where(ok[:, None], P[V] + d, P[V])


def _apply_pairs(P, E, VI, VJ, d1, d2, ok, vf_off, s_next, s_prev, slot_ref, guard, rows,
                 moved, rejected, skipped):
    n1, n2 = P[VI] + d1, P[VJ] + d2
    ok = ok & np.isfinite(n1).all(axis=1) & np.isfinite(n2).all(axis=1)
    bad = np.zeros(len(E), dtype=bool)
    if guard and ok.any():
        mv = [(VI[ok], n1[ok]), (VJ[ok], n2[ok])]
        # the faces of both (the edge's wings) are checked around VI only
        bad[ok] = (_turned(P, VI[ok], mv, vf_off, s_next, s_prev, slot_ref)
                   | _turned(P, VJ[ok], mv, vf_off, s_next, s_prev, slot_ref, VI[ok]))
    apply = ok & ~bad
    P[VI[apply]] = n1[apply]
    P[VJ[apply]] = n2[apply]
    moved[rows] = np.where(apply, np.maximum(np.linalg.norm(d1, axis=1),
                                             np.linalg.norm(d2, axis=1)), 0.0)
    rejected[rows] = bad
    skipped[rows] = ~ok


def _pair_targets(P, VI, VJ, kind, box, vv_off, vv_idx, rank, line_nb, relax, weighted):
    """Joint Laplacian targets (interface edges), the 1/3, 2/3 targets along a line, or
    each end's own (a pair of two classes)."""
    s1 = np.zeros((len(VI), 3))
    s2 = np.zeros((len(VI), 3))
    line, mixed = kind == 1, kind == 2
    iface = kind == 0
    singular = np.zeros(len(VI), dtype=bool)
    if mixed.any():  # each end toward its node target (ring or line midpoint)
        a, b = VI[mixed], VJ[mixed]
        s1[mixed] = _targets(P, a, vv_off, vv_idx, rank, line_nb) - P[a]
        s2[mixed] = _targets(P, b, vv_off, vv_idx, rank, line_nb) - P[b]
    if iface.any():  # joint Laplacian targets, thesis eq. 4.3-4.4
        a, b = VI[iface], VJ[iface]
        W1, S1, w = _ring_sums(P, a, vv_off, vv_idx, weighted, skip=b)
        W2, S2, _ = _ring_sums(P, b, vv_off, vv_idx, weighted, skip=a)
        den = W1 * W2 - w * w
        bad = ~(den > TINY * W1 * W2)  # an almost collapsed edge, weighted
        x1 = (W2[:, None] * S1 + w[:, None] * S2) / np.where(bad, 1.0, den)[:, None]
        x2 = (S2 + w[:, None] * x1) / W2[:, None]
        s1[iface] = x1 - P[a]
        s2[iface] = x2 - P[b]
        singular[iface] = bad
    if line.any():  # Kuprat Alg 6: 1/3 and 2/3 along x0 x3
        a, b = VI[line], VJ[line]
        na, nb = line_nb[a], line_nb[b]
        x0 = np.where(na[:, :1] == b[:, None], na[:, 1:], na[:, :1])[:, 0]
        x3 = np.where(nb[:, :1] == a[:, None], nb[:, 1:], nb[:, :1])[:, 0]
        s1[line] = (2 * P[x0] + P[x3]) / 3.0 - P[a]
        s2[line] = (P[x0] + 2 * P[x3]) / 3.0 - P[b]
    s1 *= relax
    s2 *= relax
    # stay in the box planes an end lies on
    s1 = np.where(box[VI] | singular[:, None], 0.0, s1)
    s2 = np.where(box[VJ] | singular[:, None], 0.0, s2)
    return s1, s2


def _pair_moves(P, T, E, VI, VJ, kind, faces, ridx, L, vf_off, vf_faces, vv_off, vv_idx, box,
                rank, line_nb, vr_off, relax, weighted, rtol):
    B = len(E)
    given = len(T) > 0
    if given:  # toward the targets given
        s1 = np.where(box[VI], 0.0, relax * (T[VI] - P[VI]))
        s2 = np.where(box[VJ], 0.0, relax * (T[VJ] - P[VJ]))
    else:
        s1, s2 = _pair_targets(P, VI, VJ, kind[E], box, vv_off, vv_idx, rank, line_nb, relax,
                               weighted)
    Lb = L + 1  # the last bucket collects `outside`
    rows = np.arange(B)
    contrib_key, contrib_n1, contrib_n2, contrib_w, asums, ysums = [], [], [], [], [], []
    for which, V in ((0, VI), (1, VJ)):
        flat, seg, counts = gather(vf_off, V)
        owner = np.repeat(rows, counts)
        f = vf_faces[flat]
        tri = faces[f]
        A = _area_vectors(P, tri)
        other = VJ if which == 0 else VI
        for side, sign in ((1, 1.0), (0, -1.0)):
            contrib_key.append(owner * Lb + ridx[f, side])
            asums.append(np.linalg.norm(A, axis=1))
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
            ysums.append(np.linalg.norm(w, axis=1))
    key = np.concatenate(contrib_key)
    uniq, local = np.unique(key, return_inverse=True)
    local = local.reshape(-1)
    ysum = np.concatenate(ysums)

    def total(parts):
        v = np.concatenate(parts)
        return np.column_stack([np.bincount(local, weights=v[:, c], minlength=len(uniq))
                                for c in range(3)])

    N1, N2, W = total(contrib_n1), total(contrib_n2), total(contrib_w)
    owner = uniq // Lb
    real = (uniq % Lb) != Lb - 1
    owner, N1, N2, W = owner[real], N1[real], N2[real], W[real]
    a1, a2 = s1[owner], s2[owner]
    A = N1 + N2 + np.cross(W, a1 - a2)
    gR = -(np.einsum("ij,ij->i", a1, N1) + np.einsum("ij,ij->i", a2, N2)
           + np.einsum("ij,ij->i", np.cross(a1, a2), W))
    # scale-free rows: every region row of unit length, like the box rows, so that
    # the rank cut and the residual test do not depend on the size of the voxels;
    # a row that is round-off of its terms is no constraint, if its g is too
    asum = np.concatenate(asums)
    scale_a = (np.bincount(local, weights=asum, minlength=len(uniq))[real]
               + np.bincount(local, weights=ysum, minlength=len(uniq))[real]
               * np.linalg.norm(a1 - a2, axis=1))
    scale_g = (np.linalg.norm(a1, axis=1) * np.linalg.norm(N1, axis=1)
               + np.linalg.norm(a2, axis=1) * np.linalg.norm(N2, axis=1)
               + np.linalg.norm(np.cross(a1, a2), axis=1) * np.linalg.norm(W, axis=1))
    na = np.linalg.norm(A, axis=1)
    null = ~(na > TINY * scale_a)
    lost = np.zeros(B, dtype=bool)
    np.logical_or.at(lost, owner, null & (np.abs(gR) > RESIDUAL_RTOL * scale_g))
    A = np.where(null[:, None], 0.0, A / np.where(null, 1.0, na)[:, None])
    gR = np.where(null, 0.0, gR / np.where(null, 1.0, na))
    slot = np.arange(len(owner)) - np.searchsorted(owner, owner, side="left")
    K = int(slot.max(initial=-1)) + 1
    C = np.zeros((B, K + 6, 3))
    G = np.zeros((B, K + 6))
    C[owner, slot] = A
    G[owner, slot] = gR
    for a in range(3):  # box planes: (s_i + c) . e = 0, with s_i . e = 0 already
        C[box[VI][:, a], K + a, a] = 1.0
        C[box[VJ][:, a], K + 3 + a, a] = 1.0
    _, _, rank, K, KG = _orthonormal(C, G, rtol)
    c = np.zeros((B, 3))
    one = rank == 1
    c[one] = KG[one, 0:1] * K[one, 0]
    # rank 2, the least-norm solution of a . c = ga, b . c = gb by cross products:
    # c = (ga b x t + gb t x a) / |t|^2, t = a x b (accurate in every component)
    two = rank == 2
    a, b = K[two, 0], K[two, 1]
    t = np.cross(a, b)
    t2 = t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1] + t[:, 2] * t[:, 2]
    c[two] = (KG[two, 0:1] * np.cross(b, t) + KG[two, 1:2] * np.cross(t, a)) / t2[:, None]
    # rank 3, a pair with a junction: the unique shift, c = sum_k g_k (a_k+1 x a_k+2) / det
    mixed = kind[E] == 2
    three = (rank == 3) & mixed
    if three.any():
        R, g3 = K[three, :3], KG[three, :3]
        u = np.stack([np.cross(R[:, (k + 1) % 3], R[:, (k + 2) % 3]) for k in range(3)], 1)
        det = np.einsum("ij,ij->i", R[:, 0], u[:, 0])
        c[three] = np.einsum("bk,bkj->bj", g3, u) / det[:, None]
    resid = np.abs(np.einsum("bmj,bj->bm", C, c) - G).max(axis=1)
    # the size of the terms of the constraints: g_R sums products of the targets
    # with N_R, and may cancel to round-off (targets that already conserve)
    size = (np.linalg.norm(s1, axis=1) + np.linalg.norm(s2, axis=1)
            + np.linalg.norm(c, axis=1))
    scale = np.abs(G).max(axis=1) + np.linalg.norm(C, axis=2).max(axis=1) * size
    ok = (rank <= np.where(mixed, 3, 2)) & ~lost
    ok &= resid <= RESIDUAL_RTOL * np.maximum(scale, 1e-300)
    # a pair of two classes, or any pair toward given targets, is taken only when its
    # shift (unique with a junction) is not much longer than its moves (SHIFT_TRUST)
    reach = np.maximum(np.linalg.norm(s1, axis=1), np.linalg.norm(s2, axis=1))
    ok &= ~((mixed | given) & (np.linalg.norm(c, axis=1) > SHIFT_TRUST * reach))
    ok &= (np.diff(vr_off)[VI] <= KMAX) & (np.diff(vr_off)[VJ] <= KMAX)
    # in a box plane to round-off: exactly so
    d1 = np.where(box[VI], 0.0, s1 + c)
    d2 = np.where(box[VJ], 0.0, s2 + c)
    return d1, d2, ok


def region_edge_sweep(P, T, order, offsets, stages, pieces, edges, kind, faces, ridx, L,
                      vf_off, vf_faces, vv_off, vv_idx, box, rank, line_nb, slot_ref, vr_off,
                      vr_lab, sheet_edges, wings, s_next, s_prev, codes, relax, weighted, rtol,
                      guard, G, moved, rejected, skipped):
    """Pair operations on interface, triple-line and two-class edges (``kind`` 0, 1, 2
    per edge), every region exact; toward the targets ``T`` (n, 3) when it has rows,
    else toward each class's own."""
    for b, E in _batches(order, offsets):
        lo = offsets[b]
        VI, VJ = edges[E, 0], edges[E, 1]
        d1, d2, ok = _pair_moves(P, T, E, VI, VJ, kind, faces, ridx, L, vf_off, vf_faces,
                                 vv_off, vv_idx, box, rank, line_nb, vr_off, relax, weighted,
                                 rtol)
        _apply_pairs(P, E, VI, VJ, d1, d2, ok, vf_off, s_next, s_prev, slot_ref, guard,
                     slice(lo, lo + len(E)), moved, rejected, skipped)


def _side_normal(P, V, lab, faces, ridx, vf_off, vf_faces):
    """N_A at the vertices V for the region ``lab`` (label indices), per row."""
    flat, seg, counts = gather(vf_off, V)
    f = vf_faces[flat]
    A = _area_vectors(P, faces[f])
    sign = np.where(ridx[f, 1] == np.repeat(lab, counts), 1.0, -1.0)
    return np.add.reduceat(sign[:, None] * A, seg, axis=0)


def region_tsur_sweep(P, order, offsets, stages, pieces, edges, tsur_label, faces, ridx,
                      vf_off, vf_faces, vv_off, vv_idx, sheet, s_next, s_prev, codes, slot_ref,
                      relax, guard, G, moved, rejected, skipped):
    """TSUR undulation removal on interface edges between two regions."""
    for b, E in _batches(order, offsets):
        lo = offsets[b]
        VI, VJ = edges[E, 0], edges[E, 1]
        lab = tsur_label[E]
        N1 = _side_normal(P, VI, lab, faces, ridx, vf_off, vf_faces)
        N2 = _side_normal(P, VJ, lab, faces, ridx, vf_off, vf_faces)
        l1 = np.linalg.norm(N1, axis=1)
        l2 = np.linalg.norm(N2, axis=1)
        ok = (l1 > 0) & (l2 > 0)
        n = N1 / np.where(ok, l1, 1.0)[:, None] + N2 / np.where(ok, l2, 1.0)[:, None]
        ln = np.linalg.norm(n, axis=1)
        ok &= ln > TINY
        n = n / np.where(ok, ln, 1.0)[:, None]
        h1 = np.einsum("ij,ij->i", 0.5 * (P[VI] - P[VJ]), n)
        h2 = -h1
        g1 = np.einsum("ij,ij->i", n, N1)
        g2 = np.einsum("ij,ij->i", n, N2)
        den = g1 + g2
        ok &= np.abs(den) > TINY * (l1 + l2)
        h = (h1 * g1 + h2 * g2) / np.where(ok, den, 1.0)
        s1 = relax * (h - h1)
        s2 = relax * (h - h2)
        _apply_pairs(P, E, VI, VJ, s1[:, None] * n, s2[:, None] * n, ok, vf_off, s_next,
                     s_prev, slot_ref, guard, slice(lo, lo + len(E)), moved, rejected,
                     skipped)
