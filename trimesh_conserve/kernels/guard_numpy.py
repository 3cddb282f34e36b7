"""
numpy twin of ``guard_numba.py``: ring primitives (area vectors, ring sums) and
the guard's face check for a batch of independent operations at once, and the
guard references. Same rules, same results up to round-off.
"""

import numpy as np

from ._batch import CHUNK, dot as _dot, gather as _gather
from .tolerances import REF_SCALE

__all__ = ["slot_references", "guard_budgets", "slot_budgets", "guard_state"]

# step budget factor (see guard_numba.guard_budgets)
_BUDGET = 0.49
# a region reference's fixed point, read as in the numba twin
_INV_REF = 1.0 / REF_SCALE


def _area_and_ring(P, items, vf_off, vf_next, vf_prev):
    """Area vectors and ring sums (over the ``next`` corners), as the numba twin."""
    flat, seg, counts = _gather(vf_off, items)
    X = np.repeat(P[items], counts, axis=0)
    Pb = P[vf_next[flat]]
    c = np.cross(Pb - X, P[vf_prev[flat]] - X)
    return np.add.reduceat(c, seg, axis=0), np.add.reduceat(Pb, seg, axis=0), counts

def _faces_flip(P, items, new_items, other, new_other, vf_off, vf_next, vf_prev, vf_ref,
                skip_other=False):
    """
    Per item: would moving it (and ``other``, or -1) flip or collapse a face that is
    well oriented with respect to its reference? With ``skip_other``, not the faces
    that hold ``other`` too (checked around it). See the numba twin for the rule.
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
    good = _dot(old, R) > 0.0
    if other is not None:
        o = np.repeat(other, counts)
        on = np.repeat(new_other, counts, axis=0)
        Pb = np.where((b == o)[:, None], on, Pb)
        Pc = np.where((c == o)[:, None], on, Pc)
        if skip_other:
            good &= (b != o) & (c != o)
    new = np.cross(Pb - Xn, Pc - Xn)
    bad = good & ((_dot(new, old) <= 0.0) | (_dot(new, R) <= 0.0))
    return np.logical_or.reduceat(bad, seg)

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


def guard_budgets(P, faces, face_ref, vf_off, vf_faces, G, factor=_BUDGET):
    """
    The guard's step budgets, as the numba twin (which explains the bound): the
    numpy sweeps check every move exactly and do not read them, but the budgets
    are the same, so either backend's can be inspected and tested.
    """
    a, b, c = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    u = b - a
    w = c - a
    v = w - u
    o = np.cross(u, w)
    orr = _dot(o, face_ref)
    per2 = 3.0 * (_dot(u, u) + _dot(w, w) + _dot(v, v))
    good = orr > 0.0  # a folded face's corners get no budget (the numba twin says why)
    q = np.zeros(len(faces))
    q[good] = factor * factor * orr[good] * orr[good] / per2[good]
    G[:, :3] = P
    G[:, 3] = np.inf
    counts = np.diff(vf_off)
    nz = counts > 0
    if nz.any():
        G[nz, 3] = np.minimum.reduceat(q[vf_faces], vf_off[:-1][nz])


def slot_budgets(P, vf_off, s_next, s_prev, slot_ref, G, floor, factor):
    """The region sweeps' step budgets from every vertex's slots, as the numba twin
    (the same arithmetic, in chunks of slots)."""
    n = len(vf_off) - 1
    G[:, :3] = P
    q = np.zeros(len(s_next))
    owner = np.repeat(np.arange(n), np.diff(vf_off))
    for lo in range(0, len(s_next), 8 * CHUNK):
        part = slice(lo, lo + 8 * CHUNK)
        X = P[owner[part]]
        u = P[s_next[part]] - X
        w = P[s_prev[part]] - X
        o = np.cross(u, w)
        r = slot_ref[part].astype(np.float64) * _INV_REF
        orr = o[:, 0] * r[:, 0] + o[:, 1] * r[:, 1] + o[:, 2] * r[:, 2]
        v = w - u
        per2 = 3.0 * (u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1] + u[:, 2] * u[:, 2]
                      + w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1] + w[:, 2] * w[:, 2]
                      + v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])
        low = orr <= floor * np.sqrt(o[:, 0] * o[:, 0] + o[:, 1] * o[:, 1] + o[:, 2] * o[:, 2])
        q[part] = np.where(low, 0.0, factor * factor * orr * orr / np.where(low, 1.0, per2))
    G[:, 3] = np.inf
    nz = np.flatnonzero(vf_off[1:] > vf_off[:-1])
    if len(nz):
        G[nz, 3] = np.minimum.reduceat(q, vf_off[:-1][nz])


def guard_state(P, G):
    """``(fingerprint, spent)`` as the numba twin: the same hash, the same count."""
    B = np.ascontiguousarray(P).view(np.uint64)
    m = np.arange(len(B), dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15) | np.uint64(1)
    with np.errstate(over="ignore"):
        mix = (B[:, 0] ^ (B[:, 1] * np.uint64(3)) ^ (B[:, 2] * np.uint64(5))) * m
        acc = np.add.reduce(mix, dtype=np.uint64)
    return np.uint64(acc), int((G[:, 3] < 0.0).sum())
