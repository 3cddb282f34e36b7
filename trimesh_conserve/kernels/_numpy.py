"""
numpy twins of the numba kernels in ``_numba.py``: same names, same signatures,
same results up to round-off. Within a batch the operations are independent, so
each batch is one set of vectorised array operations.
"""

import numpy as np

_TINY = 1e-13


def _gather(offsets, items):
    """Flat CSR slots of ``items`` and the start of every item's segment."""
    starts = offsets[items]
    counts = offsets[items + 1] - starts
    seg = np.zeros(len(items), dtype=np.int64)
    np.cumsum(counts[:-1], out=seg[1:])
    flat = np.repeat(starts - seg, counts) + np.arange(int(counts.sum()), dtype=np.int64)
    return flat, seg, counts


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _area_and_ring(P, items, vf_off, vf_next, vf_prev):
    """Area vectors and ring sums (over the ``next`` corners), as the numba twin."""
    flat, seg, counts = _gather(vf_off, items)
    X = np.repeat(P[items], counts, axis=0)
    Pb = P[vf_next[flat]]
    c = np.cross(Pb - X, P[vf_prev[flat]] - X)
    return np.add.reduceat(c, seg, axis=0), np.add.reduceat(Pb, seg, axis=0), counts


def _weighted_ring(P, items, vf_off, vf_next, skip=None):
    """Inverse-edge-length weights: totals W, weighted sums S without ``skip``, w_skip."""
    flat, seg, counts = _gather(vf_off, items)
    X = np.repeat(P[items], counts, axis=0)
    b = vf_next[flat]
    d = P[b] - X
    w = 1.0 / np.maximum(np.sqrt(_dot(d, d)), 1e-300)
    total = np.add.reduceat(w, seg)
    if skip is None:
        return total, np.add.reduceat(w[:, None] * P[b], seg, axis=0), None
    hit = b == np.repeat(skip, counts)
    ws = np.where(hit, 0.0, w)
    return (total, np.add.reduceat(ws[:, None] * P[b], seg, axis=0),
            np.add.reduceat(np.where(hit, w, 0.0), seg))


def _faces_flip(P, items, new_items, other, new_other, vf_off, vf_next, vf_prev, vf_ref):
    """
    Per item: would moving it (and ``other``, or -1) flip or collapse a face that is
    well oriented with respect to its reference? See the numba twin for the rule.
    """
    flat, seg, counts = _gather(vf_off, items)
    R = vf_ref[flat]
    X = np.repeat(P[items], counts, axis=0)
    Xn = np.repeat(new_items, counts, axis=0)
    b = vf_next[flat]
    c = vf_prev[flat]
    Pb = P[b]
    Pc = P[c]
    old = np.cross(Pb - X, Pc - X)
    if other is not None:
        o = np.repeat(other, counts)
        on = np.repeat(new_other, counts, axis=0)
        Pb = np.where((b == o)[:, None], on, Pb)
        Pc = np.where((c == o)[:, None], on, Pc)
    new = np.cross(Pb - Xn, Pc - Xn)
    good = _dot(old, R) > 0.0
    bad = good & ((_dot(new, old) <= 0.0) | (_dot(new, R) <= 0.0))
    return np.logical_or.reduceat(bad, seg)


# operations of one batch are independent, so a batch may run in pieces: this bounds
# the temporaries (and so the memory) of the vectorised steps on large meshes
CHUNK = 1 << 15


def _batches(order, offsets):
    for j in range(len(offsets) - 1):
        for lo in range(offsets[j], offsets[j + 1], CHUNK):
            hi = min(lo + CHUNK, offsets[j + 1])
            yield lo, hi, order[lo:hi]


def sweep_volume_node(P, order, offsets, vf_off, vf_next, vf_prev, vf_ref, cn0, cn1, relax,
                      weighted, guard, moved, rejected):
    for lo, hi, V in _batches(order, offsets):
        X = P[V]
        A, sums, deg = _area_and_ring(P, V, vf_off, vf_next, vf_prev)
        aa = _dot(A, A)
        ok = aa != 0.0
        aa_safe = np.where(ok, aa, 1.0)
        if weighted:  # inverse-edge-length target
            deg, sums, _ = _weighted_ring(P, V, vf_off, vf_next)
        d = sums / deg[:, None] - X  # thesis eq. 4.4
        d -= (_dot(d, A) / aa_safe)[:, None] * A  # thesis Alg 4
        crease = cn0[V] >= 0
        if crease.any():
            c = np.flatnonzero(crease)
            p, q = cn0[V[c]], cn1[V[c]]
            dc = 0.5 * (P[p] + P[q]) - X[c]
            t = P[q] - P[p]
            Ac = A[c]
            t -= (_dot(t, Ac) / aa_safe[c])[:, None] * Ac
            tt = _dot(t, t)
            ok[c] &= tt != 0.0
            d[c] = (_dot(dc, t) / np.where(tt != 0.0, tt, 1.0))[:, None] * t
        d *= relax
        new = X + d
        bad = np.zeros(len(V), dtype=bool)
        if guard:
            bad = _faces_flip(P, V, new, None, None, vf_off, vf_next, vf_prev, vf_ref) & ok
        apply = ok & ~bad
        P[V[apply]] = new[apply]
        moved[lo:hi] = np.where(apply, np.sqrt(_dot(d, d)), 0.0)
        rejected[lo:hi] = bad


def _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose):
    for lo, hi, Es in _batches(order, offsets):
        i = edges[Es, 0]
        j = edges[Es, 1]
        ok, d1, d2 = propose(i, j, Es)
        n1 = P[i] + d1
        n2 = P[j] + d2
        bad = np.zeros(len(Es), dtype=bool)
        if guard:
            bad = (_faces_flip(P, i, n1, j, n2, vf_off, vf_next, vf_prev, vf_ref)
                   | _faces_flip(P, j, n2, i, n1, vf_off, vf_next, vf_prev, vf_ref)) & ok
        apply = ok & ~bad
        P[i[apply]] = n1[apply]
        P[j[apply]] = n2[apply]
        moved[lo:hi] = np.where(
            apply, np.maximum(np.sqrt(_dot(d1, d1)), np.sqrt(_dot(d2, d2))), 0.0)
        rejected[lo:hi] = bad


def sweep_volume_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                      relax, weighted, guard, moved, rejected):
    def propose(i, j, Es):
        A1, s1, n1 = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
        A2, s2, n2 = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
        if weighted:
            w1, s1, w = _weighted_ring(P, i, vf_off, vf_next, j)
            w2, s2, _ = _weighted_ring(P, j, vf_off, vf_next, i)
            w1, w2, w = w1[:, None], w2[:, None], w[:, None]
        else:
            s1 = s1 - P[j]
            s2 = s2 - P[i]
            w1 = n1.astype(np.float64)[:, None]
            w2 = n2.astype(np.float64)[:, None]
            w = 1.0
        x1 = (w2 * s1 + w * s2) / (w1 * w2 - w * w)  # thesis eq. 4.3
        x2 = (s2 + w * x1) / w2  # thesis eq. 4.4
        d1 = relax * (x1 - P[i])  # thesis eq. 4.5
        d2 = relax * (x2 - P[j])
        v = P[wings[Es, 0]] - P[wings[Es, 1]]
        A = A1 + A2 + np.cross(v, d1 - d2)
        norm_a = np.sqrt(_dot(A, A))
        scale = np.sqrt(_dot(A1, A1)) + np.sqrt(_dot(A2, A2))
        ok = (norm_a > _TINY * scale) & (norm_a != 0.0)
        safe = np.where(ok, norm_a, 1.0)
        h = -(_dot(d1, A1) + _dot(d2, A2) + _dot(d2, np.cross(v, d1))) / safe
        u = A / safe[:, None]
        d1 = d1 + h[:, None] * u
        d2 = d2 + h[:, None] * u
        return ok, d1, d2

    _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose)


def sweep_tsur_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                    relax, guard, moved, rejected):
    def propose(i, j, Es):
        A1 = _area_and_ring(P, i, vf_off, vf_next, vf_prev)[0]
        A2 = _area_and_ring(P, j, vf_off, vf_next, vf_prev)[0]
        l1 = np.sqrt(_dot(A1, A1))
        l2 = np.sqrt(_dot(A2, A2))
        ok = (l1 != 0.0) & (l2 != 0.0)
        n = A1 / np.where(ok, l1, 1.0)[:, None] + A2 / np.where(ok, l2, 1.0)[:, None]
        ln = np.sqrt(_dot(n, n))
        ok &= ln > _TINY
        n = n / np.where(ok, ln, 1.0)[:, None]
        h1 = _dot(0.5 * (P[i] - P[j]), n)
        h2 = -h1
        g1 = _dot(n, A1)
        g2 = _dot(n, A2)
        den = g1 + g2
        ok &= np.abs(den) > _TINY * (l1 + l2)
        h = (h1 * g1 + h2 * g2) / np.where(ok, den, 1.0)
        s1 = relax * (h - h1)
        s2 = relax * (h - h2)
        return ok, s1[:, None] * n, s2[:, None] * n

    _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose)


def _orient(a, b, c):
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _cross_segments(p1, p2, p3, p4):
    d1 = _orient(p3, p4, p1)
    d2 = _orient(p3, p4, p2)
    d3 = _orient(p1, p2, p3)
    d4 = _orient(p1, p2, p4)
    return (d1 * d2 < 0.0) & (d3 * d4 < 0.0)


def sweep_area_node(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    for lo, hi, K in _batches(order, offsets):
        p = prev[K]
        q = nxt[K]
        X0, X1, X2 = P[p], P[K], P[q]
        c = X2 - X0
        ll = _dot(c, c)
        ok = ll != 0.0
        perp = np.column_stack((-c[:, 1], c[:, 0]))
        a2 = _dot(perp, X1 - X0)  # thesis Alg 2: (X2 - X0)^perp . (X1 - X0) = 2A
        target = 0.5 * (X0 + X2) + (a2 / np.where(ok, ll, 1.0))[:, None] * perp
        d = relax * (target - X1)
        new = X1 + d
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            pp = prev[p]
            qq = nxt[q]
            m = (pp >= 0) & (pp != q)
            bad[m] |= _cross_segments(new[m], X2[m], P[pp[m]], X0[m])
            m = (qq >= 0) & (qq != p)
            bad[m] |= _cross_segments(X0[m], new[m], X2[m], P[qq[m]])
            bad &= ok
        apply = ok & ~bad
        P[K[apply]] = new[apply]
        moved[lo:hi] = np.where(apply, np.sqrt(_dot(d, d)), 0.0)
        rejected[lo:hi] = bad


def sweep_area_edge(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    for lo, hi, K in _batches(order, offsets):
        k2 = nxt[K]
        p = prev[K]
        q = nxt[k2]
        X0 = P[p]
        x3 = P[q] - X0
        x1 = P[K] - X0
        x2 = P[k2] - X0
        ll = np.sqrt(_dot(x3, x3))
        ok = ll != 0.0
        ls = np.where(ok, ll, 1.0)
        n = np.column_stack((-x3[:, 1], x3[:, 0])) / ls[:, None]

        def cr(a, b):
            return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

        d0 = cr(x1, x2) + cr(x2, x3)
        h = -0.75 * d0 / ls  # thesis Alg 3: h = 3 A / (2 l)
        t1 = x3 / 3.0 + h[:, None] * n
        t2 = 2.0 * x3 / 3.0 + h[:, None] * n
        q1 = x1 + relax * (t1 - x1)
        q2 = x2 + relax * (t2 - x2)
        dq = cr(q1, q2) + cr(q2, x3)
        slope = cr(q1 - q2 - x3, n)
        ok &= np.abs(slope) > _TINY * ll
        c = (d0 - dq) / np.where(ok, slope, 1.0)
        q1 = q1 + c[:, None] * n
        q2 = q2 + c[:, None] * n
        bad = np.zeros(len(K), dtype=bool)
        if guard:
            zero = np.zeros_like(x3)
            bad |= _cross_segments(zero, q1, q2, x3)
            pp = prev[p]
            qq = nxt[q]
            m = (pp >= 0) & (pp != q)
            a = P[pp[m]] - X0[m]
            bad[m] |= (_cross_segments(q1[m], q2[m], a, zero[m])
                       | _cross_segments(q2[m], x3[m], a, zero[m]))
            m = (qq >= 0) & (qq != p)
            b = P[qq[m]] - X0[m]
            bad[m] |= (_cross_segments(zero[m], q1[m], x3[m], b)
                       | _cross_segments(q1[m], q2[m], x3[m], b))
            bad &= ok
        apply = ok & ~bad
        n1 = X0 + q1
        n2 = X0 + q2
        d1 = n1 - P[K]
        d2 = n2 - P[k2]
        P[K[apply]] = n1[apply]
        P[k2[apply]] = n2[apply]
        moved[lo:hi] = np.where(
            apply, np.maximum(np.sqrt(_dot(d1, d1)), np.sqrt(_dot(d2, d2))), 0.0)
        rejected[lo:hi] = bad


def signed_volume(P, faces, ox, oy, oz):
    o = np.array([ox, oy, oz])
    total = 0.0
    for lo in range(0, len(faces), 8 * CHUNK):  # in pieces, to bound the temporaries
        f = faces[lo:lo + 8 * CHUNK]
        a = P[f[:, 0]] - o
        total += float(_dot(a, np.cross(P[f[:, 1]] - o, P[f[:, 2]] - o)).sum())
    return total / 6.0


def slot_references(P, faces, vf_off, vf_faces, vf_next, vf_prev):
    n = len(vf_off) - 1
    A = np.zeros((n, 3))
    nz = np.flatnonzero(vf_off[1:] > vf_off[:-1])
    for lo in range(0, len(nz), 8 * CHUNK):  # in pieces, to bound the temporaries
        part = nz[lo:lo + 8 * CHUNK]
        A[part] = _area_and_ring(P, part, vf_off, vf_next, vf_prev)[0]
    ref = A[faces[:, 0]]
    ref += A[faces[:, 1]]
    ref += A[faces[:, 2]]
    r = np.sqrt(_dot(ref, ref))
    ref /= np.where(r > 0, r, 1.0)[:, None]
    return np.ascontiguousarray(ref.astype(np.float32)[vf_faces])


def mean_edge_length(P, edges):
    d = P[edges[:, 0]] - P[edges[:, 1]]
    return float(np.sqrt(_dot(d, d)).sum() / max(len(edges), 1))


def curve_signed_areas(P, offsets):
    """Shoelace signed area of every curve, closed back to its first point."""
    n = len(P)
    sizes = np.diff(offsets)
    curve = np.repeat(np.arange(len(sizes)), sizes)
    nxt = np.arange(1, n + 1)
    last = offsets[1:] - 1
    nxt[last[sizes > 0]] = offsets[:-1][sizes > 0]
    origin = P[offsets[:-1]][curve]
    a = P - origin
    b = P[nxt] - origin
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return 0.5 * np.bincount(curve, weights=cross, minlength=len(sizes))
