"""
numpy twins of the compiled surface sweeps in ``surface_numba.py``: same names,
same signatures, same results up to round-off. Within a batch the operations are
independent, so each batch is one set of vectorised array operations (run in
pieces of ``CHUNK`` operations to bound the temporaries). They check every guarded
move exactly and leave the guard state ``G`` (the compiled step budgets) alone: the
budgets only spare checks that would pass, so the decisions are the same.
"""

import numpy as np

from ._batch import CHUNK, batches as _batches, dot as _dot, gather as _gather
from .guard_numpy import _area_and_ring, _faces_flip
from .tolerances import SHIFT_TRUST, TINY

__all__ = ["sweep_volume_node", "sweep_volume_edge", "sweep_tsur_edge", "sweep_target_edge",
           "signed_volume", "mean_edge_length", "mean_dihedral"]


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

def sweep_volume_node(P, order, offsets, vf_off, vf_next, vf_prev, vf_ref, G, cn0, cn1,
                      relax, weighted, guard, moved, rejected):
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
        ok &= np.isfinite(d).all(axis=1)  # never write a non-finite coordinate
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
        with np.errstate(invalid="ignore", over="ignore"):
            ok, d1, d2 = propose(i, j, Es)
        # never write a non-finite coordinate
        ok &= np.isfinite(d1).all(axis=1) & np.isfinite(d2).all(axis=1)
        n1 = P[i] + d1
        n2 = P[j] + d2
        bad = np.zeros(len(Es), dtype=bool)
        if guard:
            bad = (_faces_flip(P, i, n1, j, n2, vf_off, vf_next, vf_prev, vf_ref)
                   | _faces_flip(P, j, n2, i, n1, vf_off, vf_next, vf_prev, vf_ref,
                                 True)) & ok
        apply = ok & ~bad
        P[i[apply]] = n1[apply]
        P[j[apply]] = n2[apply]
        moved[lo:hi] = np.where(
            apply, np.maximum(np.sqrt(_dot(d1, d1)), np.sqrt(_dot(d2, d2))), 0.0)
        rejected[lo:hi] = bad


def _exact_pair(P, wings, A1, A2, d1, d2):
    """The common shift h u that makes the pair moves d1, d2 keep the volume exactly."""
    v = P[wings[:, 0]] - P[wings[:, 1]]
    A = A1 + A2 + np.cross(v, d1 - d2)
    norm_a = np.sqrt(_dot(A, A))
    scale = np.sqrt(_dot(A1, A1)) + np.sqrt(_dot(A2, A2))
    ok = (norm_a > TINY * scale) & (norm_a != 0.0)
    safe = np.where(ok, norm_a, 1.0)
    h = -(_dot(d1, A1) + _dot(d2, A2) + _dot(d2, np.cross(v, d1))) / safe
    u = A / safe[:, None]
    return ok, d1 + h[:, None] * u, d2 + h[:, None] * u


def sweep_volume_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref, G,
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
        den = w1 * w2 - w * w
        # a very short edge makes the 2x2 system singular to round-off: skip it
        regular = (den > TINY * w1 * w2)[:, 0] if weighted else np.ones(len(i), bool)
        x1 = (w2 * s1 + w * s2) / np.where(den > TINY * w1 * w2, den, 1.0)  # eq. 4.3
        x2 = (s2 + w * x1) / w2  # thesis eq. 4.4
        d1 = relax * (x1 - P[i])  # thesis eq. 4.5
        d2 = relax * (x2 - P[j])
        ok, d1, d2 = _exact_pair(P, wings[Es], A1, A2, d1, d2)
        return ok & regular, d1, d2

    _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose)


def sweep_tsur_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref, G,
                    relax, guard, moved, rejected):
    def propose(i, j, Es):
        A1 = _area_and_ring(P, i, vf_off, vf_next, vf_prev)[0]
        A2 = _area_and_ring(P, j, vf_off, vf_next, vf_prev)[0]
        l1 = np.sqrt(_dot(A1, A1))
        l2 = np.sqrt(_dot(A2, A2))
        ok = (l1 != 0.0) & (l2 != 0.0)
        n = A1 / np.where(ok, l1, 1.0)[:, None] + A2 / np.where(ok, l2, 1.0)[:, None]
        ln = np.sqrt(_dot(n, n))
        ok &= ln > TINY
        n = n / np.where(ok, ln, 1.0)[:, None]
        h1 = _dot(0.5 * (P[i] - P[j]), n)
        h2 = -h1
        g1 = _dot(n, A1)
        g2 = _dot(n, A2)
        den = g1 + g2
        ok &= np.abs(den) > TINY * (l1 + l2)
        h = (h1 * g1 + h2 * g2) / np.where(ok, den, 1.0)
        s1 = relax * (h - h1)
        s2 = relax * (h - h2)
        return ok, s1[:, None] * n, s2[:, None] * n

    _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose)

def sweep_target_edge(P, T, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                      G, relax, guard, moved, rejected):
    def propose(i, j, Es):
        A1 = _area_and_ring(P, i, vf_off, vf_next, vf_prev)[0]
        A2 = _area_and_ring(P, j, vf_off, vf_next, vf_prev)[0]
        d1, d2 = relax * (T[i] - P[i]), relax * (T[j] - P[j])
        ok, m1, m2 = _exact_pair(P, wings[Es], A1, A2, d1, d2)
        shift = np.sqrt(_dot(m1 - d1, m1 - d1))  # |h|: the shift is a unit vector's h
        reach = np.maximum(np.sqrt(_dot(d1, d1)), np.sqrt(_dot(d2, d2)))
        return ok & (shift <= SHIFT_TRUST * reach), m1, m2

    _edge_common(P, order, offsets, edges, vf_off, vf_next, vf_prev, vf_ref, guard, moved,
                 rejected, propose)


def signed_volume(P, faces, ox, oy, oz):
    o = np.array([ox, oy, oz])
    total = 0.0
    for lo in range(0, len(faces), 8 * CHUNK):  # in pieces, to bound the temporaries
        f = faces[lo:lo + 8 * CHUNK]
        a = P[f[:, 0]] - o
        total += float(_dot(a, np.cross(P[f[:, 1]] - o, P[f[:, 2]] - o)).sum())
    return total / 6.0

def mean_edge_length(P, edges):
    d = P[edges[:, 0]] - P[edges[:, 1]]
    return float(np.sqrt(_dot(d, d)).sum() / max(len(edges), 1))


def mean_dihedral(P, faces, f0, f1):
    if not len(f0):
        return 0.0
    tri = P[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.sqrt(_dot(n, n))
    n /= np.where(ln > 0.0, ln, 1.0)[:, None]
    cos = np.clip(_dot(n[f0], n[f1]), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos).mean()))
