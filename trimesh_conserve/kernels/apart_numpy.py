"""
numpy twin of ``apart_numba.py``: pairs of faces that share one vertex and pass
through each other, the stars grouped by size and taken in pieces. The same
arithmetic, the same decisions.
"""

import numpy as np

from ._batch import CHUNK, dot as _dot
from .tolerances import CROSS_EPS

__all__ = ["star_crossings", "face_grid", "zone_crossings"]


def _pierces(P, seg, tri):
    """Per row: the segment ``P[seg[:, 0]] P[seg[:, 1]]`` through the inside of the
    triangle ``P[tri]``, as the numba twin (the same arithmetic)."""
    p, q = P[seg[:, 0]], P[seg[:, 1]]
    A, B, C = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    d, e1, e2 = q - p, B - A, C - A
    h = np.cross(d, e2)
    det = _dot(e1, h)
    size = (_dot(e1, e1) * _dot(d, d) * _dot(e2, e2)) ** 0.5
    ok = np.abs(det) > 1e-14 * size
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    w = p - A
    u = _dot(w, h) * inv
    qv = np.cross(w, e1)
    v = _dot(d, qv) * inv
    r = _dot(e2, qv) * inv
    return ok & (u > CROSS_EPS) & (v > CROSS_EPS) & (u + v < 1.0 - CROSS_EPS) & (
        r > CROSS_EPS) & (r < 1.0 - CROSS_EPS)


def _apart(P, v, ab, cd):
    """Per row: ``P[ab]`` strictly on two sides of the plane of the triangle ``v cd``
    (as the numba twin: ``n = (c - v) x (d - v)``, ``n . (x - v)``)."""
    X = P[v]
    c, d, a, b = P[cd[:, 0]] - X, P[cd[:, 1]] - X, P[ab[:, 0]] - X, P[ab[:, 1]] - X
    n = np.cross(c, d)
    sa = n[:, 0] * a[:, 0] + n[:, 1] * a[:, 1] + n[:, 2] * a[:, 2]
    sb = n[:, 0] * b[:, 0] + n[:, 1] * b[:, 1] + n[:, 2] * b[:, 2]
    return ((sa < 0.0) & (sb > 0.0)) | ((sa > 0.0) & (sb < 0.0))


def _opposite(faces, f, v):
    """The two corners of faces ``f`` after the corner ``v``, in the face's order."""
    F = faces[f]
    j = np.argmax(F == v[:, None], axis=1)
    rows = np.arange(len(f))
    return np.column_stack([F[rows, (j + 1) % 3], F[rows, (j + 2) % 3]])


def _one_side(P, faces, s, t):
    """Per row: the corners of faces t strictly on one side of the plane of faces s,
    as the numba twin (``n = (b - a) x (c - a)``, ``n . (x - a)``)."""
    A, B, C = P[faces[s, 0]], P[faces[s, 1]], P[faces[s, 2]]
    n = np.cross(B - A, C - A)
    above = np.zeros(len(s), dtype=np.int64)
    below = np.zeros(len(s), dtype=np.int64)
    for k in range(3):
        X = P[faces[t, k]] - A
        d = X[:, 0] * n[:, 0] + X[:, 1] * n[:, 1] + X[:, 2] * n[:, 2]
        above += d > 0.0
        below += d < 0.0
    return (above == 3) | (below == 3)


def star_crossings(P, faces, vf_off, vf_faces, vertices, flags, disk, s_next, s_prev):
    """Crossing pairs of faces that share one vertex, in the stars of ``vertices``:
    as the numba twin (the stars grouped by size, in pieces of about ``CHUNK`` pairs).
    ``disk``, ``s_next`` and ``s_prev`` are not read: the numba twin skips only the
    stars it proves have no such pair, so every star tested here gives the same."""
    vertices = np.asarray(vertices, dtype=np.int64)
    deg = vf_off[vertices + 1] - vf_off[vertices]
    count = 0
    for d in np.unique(deg[deg >= 2]):  # one group per star size
        vs = vertices[deg == d]
        i, j = np.triu_indices(d, 1)
        step = max(1, CHUNK // len(i))
        for lo in range(0, len(vs), step):
            part = vs[lo:lo + step]
            base = vf_off[part][:, None]
            f, g = vf_faces[base + i].ravel(), vf_faces[base + j].ravel()
            v = np.repeat(part, len(i))
            ab, cd = _opposite(faces, f, v), _opposite(faces, g, v)
            shared = (ab[:, :, None] == cd[:, None, :]).any(axis=(1, 2))
            hit = ~shared & _apart(P, v, ab, cd) & _apart(P, v, cd, ab)
            hit &= _pierces(P, ab, faces[g]) | _pierces(P, cd, faces[f])
            flags[f[hit]] = 1
            flags[g[hit]] = 1
            count += int(hit.sum())
    return count


def face_grid(P, faces):
    """The numba twin's grid of the faces for ``zone_crossings``; this twin takes
    its candidates from a k-d tree of the positions of each call, and needs none."""
    return None


def zone_crossings(P, faces, zone, in_zone, flags, grid, stale):
    """Crossing pairs of a face of ``zone`` and any face sharing no vertex, as the
    numba twin (the candidates by a k-d tree of the face centres where they are,
    instead of a grid and the moved faces' own: the same pairs whose spheres meet;
    ``grid`` and ``stale`` are not needed)."""
    from scipy.spatial import cKDTree  # the fallback only: the compiled twin needs none

    if not len(zone) or not len(faces):
        return 0
    X = P[faces]
    centre = X.sum(axis=1) / 3.0
    radius = np.sqrt(((X - centre[:, None, :]) ** 2).sum(axis=2).max(axis=1))
    hits = cKDTree(centre).query_ball_point(centre[zone], radius[zone] + radius.max())
    f = np.repeat(zone, [len(x) for x in hits])
    g = np.concatenate([np.asarray(x, dtype=np.int64) for x in hits])
    d = centre[g] - centre[f]
    keep = ((g != f) & ~(in_zone[g] & (g < f))
            & (_dot(d, d) <= (radius[f] + radius[g]) ** 2)
            & ~(faces[f][:, :, None] == faces[g][:, None, :]).any(axis=(1, 2)))
    f, g = f[keep], g[keep]
    keep = ~_one_side(P, faces, f, g) & ~_one_side(P, faces, g, f)  # the planes first
    f, g = f[keep], g[keep]
    hit = np.zeros(len(f), dtype=bool)
    for s, t in ((f, g), (g, f)):
        for k in range(3):
            seg = np.column_stack((faces[s, k], faces[s, (k + 1) % 3]))
            hit |= _pierces(P, seg, faces[t])
    flags[f[hit]] = 1
    flags[g[hit]] = 1
    return int(hit.sum())
