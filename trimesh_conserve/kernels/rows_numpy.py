"""
The numpy twin of ``rows_numba.py``: the constraint rows of the multi-region
operations and their small solves, vectorised over a batch, in the same order and
the same way (unit rows in label order then box order, orthonormalised one by one
with the right-hand sides carried along; moves built from the kept rows by cross
products).
"""

import numpy as np

from ..arrays import gather
from .tolerances import KMAX, REF_SCALE, TINY

__all__ = ["region_ranks", "sheet_references", "turned_references", "face_cones",
           "turned_slots", "sheet_slots", "sheet_dihedral", "open_edges", "coincident"]

#: faces (sheet_references) and face pairs (sheet_dihedral) taken at once: bounds the
#: memory of the (face, corner, slot) triples and of the normals
_FACE_CHUNK = 65536
_PAIR_CHUNK = 1 << 20


def _area_vectors(P, faces):
    a = P[faces[:, 0]]
    return np.cross(P[faces[:, 1]] - a, P[faces[:, 2]] - a)


def _orthonormal(C, G, rtol):
    """
    Modified Gram-Schmidt of the rows ``(C[:, m], G[:, m])`` in order, per operation:
    a row whose remainder is no longer than ``rtol`` is dropped. Returns the
    orthonormal rows Q (B, 3, 3) and their right-hand sides H (B, 3) (zero beyond
    the rank), the rank (B,) (more than 3 only by round-off) and the kept rows as
    they are (B, 3, 3) with their right-hand sides (B, 3).
    """
    B, m = C.shape[:2]
    Q = np.zeros((B, 3, 3))
    K = np.zeros((B, 3, 3))
    KG = np.zeros((B, 3))
    H = np.zeros((B, 3))
    r = np.zeros(B, dtype=np.int64)
    rows = np.arange(B)
    for k in range(m):
        c = C[:, k].copy()
        g = G[:, k].copy()
        for q in range(3):  # rows of Q beyond the rank are zero: no change
            p = c[:, 0] * Q[:, q, 0] + c[:, 1] * Q[:, q, 1] + c[:, 2] * Q[:, q, 2]
            c -= p[:, None] * Q[:, q]
            g -= p * H[:, q]
        nc = np.sqrt(c[:, 0] ** 2 + c[:, 1] ** 2 + c[:, 2] ** 2)
        add = nc > rtol
        put = add & (r < 3)
        Q[rows[put], r[put]] = c[put] / nc[put, None]
        H[rows[put], r[put]] = g[put] / nc[put]
        K[rows[put], r[put]] = C[put, k]
        KG[rows[put], r[put]] = G[put, k]
        r += add
    return Q, H, r, K, KG


def _constraints(P, V, faces, ridx, L, vf_off, vf_faces, box, k):
    """
    (B, k + 3, 3) unit constraint rows of every vertex: its regions' N_R (in label
    order), then the normals of its box planes; zero rows as padding. A region
    normal no larger than ``TINY`` times the summed lengths of the vertex's face area
    vectors is round-off of terms that cancel: no constraint, a zero row (both twins
    decide this the same way, whatever the order of their sums).
    """
    flat, seg, counts = gather(vf_off, V)
    f = vf_faces[flat]
    A = _area_vectors(P, faces[f])
    asum = np.bincount(np.repeat(np.arange(len(V)), counts),
                       weights=np.linalg.norm(A, axis=1), minlength=len(V))
    owner = np.repeat(V.astype(np.int64), counts)
    # every vertex-face slot adds +A_f to (v, back) and -A_f to (v, front)
    ids = np.concatenate((owner * (L + 1) + ridx[f, 1], owner * (L + 1) + ridx[f, 0]))
    side_real = np.concatenate((ridx[f, 1] != L, ridx[f, 0] != L))
    vals = np.concatenate((A, -A))
    uniq, local = np.unique(ids[side_real], return_inverse=True)
    local = local.reshape(-1)
    N = np.column_stack([np.bincount(local, weights=vals[side_real, c], minlength=len(uniq))
                         for c in range(3)])
    vert = uniq // (L + 1)
    row = np.searchsorted(np.sort(V), vert)
    pos = np.argsort(V)[row]
    rank_in = np.arange(len(uniq)) - np.searchsorted(vert, vert, side="left")
    M = np.zeros((len(V), k + 3, 3))
    norm = np.linalg.norm(N, axis=1)
    real = norm > TINY * asum[pos]
    M[pos, rank_in] = np.where(real[:, None], N / np.where(real, norm, 1.0)[:, None], 0.0)
    b = box[V]
    for a in range(3):
        M[b[:, a], k + a, a] = 1.0
    return M


def region_ranks(P, faces, ridx, L, vf_off, vf_faces, s_next, s_prev, codes, box, vr_off,
                 vr_lab, rtol, rank):
    """The numerical rank of every vertex's constraints (``rank``, written; 3 for a
    vertex with more regions than the kernels hold), from the faces (the numba twin
    takes the same sums from the turned slots)."""
    k = int(np.diff(vr_off).max(initial=0))
    V = np.arange(len(P))
    many = np.diff(vr_off) > KMAX
    for lo in range(0, len(V), 1 << 18):  # in pieces: bounds the (B, k + 3, 3) rows
        part = V[lo:lo + (1 << 18)]
        M = _constraints(P, part, faces, ridx, L, vf_off, vf_faces, box, k)
        _, _, r, _, _ = _orthonormal(M, np.zeros(M.shape[:2]), rtol)
        rank[part] = np.where(many[part], 3, np.minimum(r, 3))


def sheet_references(P, faces, ridx, vf_off, vf_faces, out):
    """The guard's reference of every face, as the numba twin (``out``, written), in
    chunks of faces: every (face, corner, slot) triple of a chunk at once."""
    counts = np.diff(vf_off)
    A = _area_vectors(P, faces)
    for lo in range(0, len(faces), _FACE_CHUNK):
        F = np.arange(lo, min(lo + _FACE_CHUNK, len(faces)))
        V = faces[F].ravel()
        n = counts[V]
        owner = np.repeat(np.repeat(F, 3), n)
        start = np.repeat(vf_off[V] - np.concatenate(([0], np.cumsum(n)[:-1])), n)
        g = vf_faces[start + np.arange(len(owner))]
        same = (ridx[g, 0] == ridx[owner, 0]) & (ridx[g, 1] == ridx[owner, 1])
        swap = (ridx[g, 0] == ridx[owner, 1]) & (ridx[g, 1] == ridx[owner, 0])
        w = same.astype(np.float64) - swap
        r = np.stack([np.bincount(owner - lo, weights=w * A[g, k], minlength=len(F))
                      for k in range(3)], axis=1)
        norm = np.sqrt(np.einsum("ij,ij->i", r, r))
        out[F] = np.where(norm[:, None] > 0, r / np.where(norm > 0, norm, 1.0)[:, None], 0.0)


def turned_references(face_ref, vf_faces, codes, out):
    """Every slot's reference, turned as the slot turns its face, in the fixed point
    of ``REF_SCALE`` (``out``, written), as the numba twin."""
    sign = np.where(codes[:, 2] != 0, -REF_SCALE, REF_SCALE)
    for lo in range(0, len(vf_faces), 3 * _FACE_CHUNK):
        part = slice(lo, lo + 3 * _FACE_CHUNK)
        out[part] = np.rint(sign[part, None] * face_ref[vf_faces[part]]).astype(np.int16)


def open_edges(faces, regions, edge, bad):
    """Edges where some region's half-edges do not cancel (``bad``, written), as the
    numba twin: two checksums per edge (exact in float64)."""
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    sign = np.where(a < b, 1.0, -1.0)
    bad[:] = False
    for mult in (2654435761, 40503):  # two multiplicative hashes of the labels
        # one value per face, repeated once per half-edge (fewer temporaries)
        h = ((regions[:, 1] * mult) % (1 << 30) - (regions[:, 0] * mult) % (1 << 30))
        w = np.repeat(h.astype(np.float64), 3)
        del h
        w *= sign
        bad |= np.bincount(edge, weights=w, minlength=len(bad)) != 0


def coincident(P, out):
    """Vertices at exactly the position of another vertex (``out``, set where so), as
    the numba twin: neighbours in lexicographic order."""
    if len(P) < 2:
        return
    order = np.lexsort((P[:, 2], P[:, 1], P[:, 0]))
    a, b = P[order[1:]], P[order[:-1]]
    same = (a[:, 0] == b[:, 0]) & (a[:, 1] == b[:, 1]) & (a[:, 2] == b[:, 2])
    out[order[1:][same]] = True
    out[order[:-1][same]] = True


def face_cones(P, faces, out):
    """Six times the signed volume of every face's cone from the origin (``out``)."""
    a = P[faces[:, 0]]
    out[:] = np.einsum("ij,ij->i", a, np.cross(P[faces[:, 1]] - a, P[faces[:, 2]] - a))


def turned_slots(faces, ridx, vf_off, vf_faces, corner, vr_off, vr_lab, s_next, s_prev,
                 codes):
    """The turned slots and the places of their turned front and back among every
    vertex's regions, as the numba twin."""
    n = len(vf_off) - 1
    owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(vf_off))
    pos = corner % 3
    flat = faces.reshape(-1)
    base = 3 * vf_faces.astype(np.int64)
    nxt = flat[base + (pos + 1) % 3]
    prv = flat[base + (pos + 2) % 3]
    nreg = np.diff(vr_off)
    lo = np.full(n, -1, dtype=np.int64)
    lo[nreg > 0] = vr_lab[vr_off[:-1][nreg > 0]]
    flip = ridx[vf_faces, 1] != lo[owner]
    s_next[:] = np.where(flip, prv, nxt)
    s_prev[:] = np.where(flip, nxt, prv)
    # (vertex, label) keys of the region lists are sorted: a label's place is its
    # key's position less the vertex's first
    L1 = int(max(ridx.max(initial=0), vr_lab.max(initial=0))) + 2
    keys = np.repeat(np.arange(n, dtype=np.int64), nreg) * L1 + vr_lab
    for side, col in ((0, 1), (1, 0)):  # turned front, turned back
        lab = np.where(flip, ridx[vf_faces, col], ridx[vf_faces, side]).astype(np.int64)
        at = np.searchsorted(keys, owner * L1 + lab)
        hit = at < len(keys)
        hit[hit] = keys[at[hit]] == (owner * L1 + lab)[hit]
        place = at - vr_off[:-1][owner]
        codes[:, side] = np.where(hit & (place < 255), place, 255)
    codes[:, 2] = flip


def sheet_slots(vf_off, vf_faces, corner, candidate, halfedge_edge, edges, s_next, s_prev,
                codes, sheet, wings):
    """The sheet vertices and the wings of their edges, as the numba twin: the fan
    checked by sorting every candidate's (vertex, next) and (vertex, prev) pairs."""
    n = len(vf_off) - 1
    owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(vf_off))
    pos = corner % 3
    base = 3 * vf_faces.astype(np.int64)
    flip = codes[:, 2].astype(bool)
    on = candidate[owner]
    kn = np.sort(owner[on] * n + s_next[on])
    kp = np.sort(owner[on] * n + s_prev[on])
    bad = np.zeros(n, dtype=bool)
    bad[kn[kn != kp] // n] = True
    bad[kp[kn != kp] // n] = True
    dup = kn[1:] == kn[:-1]
    bad[kn[1:][dup] // n] = True
    sheet[:] = candidate & ~bad
    on = sheet[owner]
    k = np.where(flip, (pos + 2) % 3, pos)[on]
    e = halfedge_edge[base[on] + k]
    v = owner[on]
    wings[e, (edges[e, 0] != v).astype(np.int64)] = s_prev[on]


def sheet_dihedral(P, faces, f0, f1, sign):
    """Mean angle in degrees between the normals of the face pairs, the second turned
    by ``sign``, as the numba twin (in chunks of pairs)."""
    if len(f0) == 0:
        return 0.0
    total = 0.0
    for lo in range(0, len(f0), _PAIR_CHUNK):
        k = slice(lo, lo + _PAIR_CHUNK)
        unit = []
        for f in (f0[k], f1[k]):
            a = _area_vectors(P, faces[f])
            n = np.sqrt(np.einsum("ij,ij->i", a, a))
            unit.append(a / np.where(n > 0, n, 1.0)[:, None])
        c = sign[k] * np.einsum("ij,ij->i", unit[0], unit[1])
        total += np.arccos(np.clip(c, -1.0, 1.0)).sum()
    return float(np.degrees(total / len(f0)))
