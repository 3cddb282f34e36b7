"""
Compiled ring primitives and the guard, shared by the surface sweeps.

The area vector of vertex i, ``A_i = sum over its faces (i, b, c) of (b - i) x (c - i)``
(twice the sum of the incident face area vectors), and the sum of its ring come
from one pass over its vertex-face slots. The guard refuses a move that would
invert or collapse a well-oriented face: a face whose normal agrees with its
reference ``vf_ref[s]`` (the sum of its corners' input area vectors, a float32 unit
vector per vertex-face slot) must keep ``new . old > 0`` and ``new . ref > 0``;
a face folded against its reference may change freely, so that folds can unfold.
A per-vertex safe radius, below which no face around the vertex can turn, lets
most moves skip the exact check. The numpy twin is ``guard_numpy.py``.
"""

import numpy as np
from numba import njit, prange

__all__ = ["slot_references"]

# margin on the guard's safe radius (its references are float32 unit vectors)
_SAFE = 0.98


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True)
def _area_and_ring(P, i, vf_off, vf_next, vf_prev):
    """
    Area vector of vertex i and the sum of its ring, in one pass over its faces:
    around an interior vertex every neighbour is the ``next`` corner of exactly one
    face, so the number of faces is the number of neighbours.
    """
    xi0 = P[i, 0]
    xi1 = P[i, 1]
    xi2 = P[i, 2]
    ax = 0.0
    ay = 0.0
    az = 0.0
    sx = 0.0
    sy = 0.0
    sz = 0.0
    for s in range(vf_off[i], vf_off[i + 1]):
        b = vf_next[s]
        c = vf_prev[s]
        bx = P[b, 0]
        by = P[b, 1]
        bz = P[b, 2]
        sx += bx
        sy += by
        sz += bz
        cx, cy, cz = _cross(bx - xi0, by - xi1, bz - xi2,
                            P[c, 0] - xi0, P[c, 1] - xi1, P[c, 2] - xi2)
        ax += cx
        ay += cy
        az += cz
    return ax, ay, az, sx, sy, sz


@njit(cache=True)
def _area_ring_radius(P, i, vf_off, vf_next, vf_prev, vf_ref, j):
    """
    As ``_area_and_ring``, plus the squared radius r2 of moves of i alone that can
    flip no well-oriented face around i (faces that also hold j are left out; they
    are checked exactly; their slots sa, sb are returned, -1 if absent). For a face
    (i, b, c) with normal o and unit reference r,
    moving i by d changes the normal by -d x (c - b), so |d| < min(|o|, o.r) / |c - b|
    keeps o_new . o > 0 and o_new . r > 0.
    """
    xi0 = P[i, 0]
    xi1 = P[i, 1]
    xi2 = P[i, 2]
    ax = 0.0
    ay = 0.0
    az = 0.0
    sx = 0.0
    sy = 0.0
    sz = 0.0
    num = 1.0  # r2 = num / den, kept as a fraction to avoid divisions
    den = 0.0
    sa = -1
    sb = -1
    for s in range(vf_off[i], vf_off[i + 1]):
        b = vf_next[s]
        c = vf_prev[s]
        bx = P[b, 0]
        by = P[b, 1]
        bz = P[b, 2]
        cx = P[c, 0]
        cy = P[c, 1]
        cz = P[c, 2]
        sx += bx
        sy += by
        sz += bz
        ox, oy, oz = _cross(bx - xi0, by - xi1, bz - xi2, cx - xi0, cy - xi1, cz - xi2)
        ax += ox
        ay += oy
        az += oz
        if b == j or c == j:
            if sa < 0:
                sa = s
            else:
                sb = s
            continue
        orr = ox * vf_ref[s, 0] + oy * vf_ref[s, 1] + oz * vf_ref[s, 2]
        if orr <= 0.0:
            continue  # folded: free to change
        q = min(ox * ox + oy * oy + oz * oz, orr * orr)
        wx = cx - bx
        wy = cy - by
        wz = cz - bz
        w = wx * wx + wy * wy + wz * wz
        if q * den < num * w:  # q / w < num / den
            num = q
            den = w
    r2 = np.inf if den == 0.0 else num / den
    return ax, ay, az, sx, sy, sz, r2, sa, sb


@njit(cache=True)
def _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j, newix, newiy, newiz,
                newjx, newjy, newjz):
    """
    True if moving vertex i to (newix, newiy, newiz), and vertex j (or -1) to
    (newjx, newjy, newjz), would flip or collapse the face of vertex-face slot s.

    A face is well oriented when its normal points the way of its reference
    ``vf_ref[s]`` (the local orientation of the input surface). Such a face must
    keep new . old > 0 and new . reference > 0. A face folded against its reference
    may change freely, so that the smoother can unfold it.
    """
    xi0 = P[i, 0]
    xi1 = P[i, 1]
    xi2 = P[i, 2]
    rx = vf_ref[s, 0]
    ry = vf_ref[s, 1]
    rz = vf_ref[s, 2]
    b = vf_next[s]
    c = vf_prev[s]
    bx = P[b, 0]
    by = P[b, 1]
    bz = P[b, 2]
    cx = P[c, 0]
    cy = P[c, 1]
    cz = P[c, 2]
    ox, oy, oz = _cross(bx - xi0, by - xi1, bz - xi2, cx - xi0, cy - xi1, cz - xi2)
    if ox * rx + oy * ry + oz * rz <= 0.0:
        return False
    if b == j:
        bx = newjx
        by = newjy
        bz = newjz
    if c == j:
        cx = newjx
        cy = newjy
        cz = newjz
    mx, my, mz = _cross(bx - newix, by - newiy, bz - newiz, cx - newix, cy - newiy, cz - newiz)
    return mx * ox + my * oy + mz * oz <= 0.0 or mx * rx + my * ry + mz * rz <= 0.0


@njit(cache=True)
def _faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j, newix, newiy, newiz,
                newjx, newjy, newjz):
    """True if the move of i (and j) would flip or collapse any face around i."""
    for s in range(vf_off[i], vf_off[i + 1]):
        if _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j, newix, newiy, newiz,
                       newjx, newjy, newjz):
            return True
    return False


@njit(cache=True)
def _move_pair(P, i, j, new1x, new1y, new1z, new2x, new2y, new2z, shared, ia, ib, ja, jb, guard,
               vf_off, vf_next, vf_prev, vf_ref):
    """
    Move vertices i and j unless the guard refuses; True when moved. With ``shared``
    both moves lie inside their safe radii and only the faces that hold both ends
    (slots ia, ib of i and ja, jb of j; -1 if absent) need the exact check.
    """
    if guard:
        if shared:
            for s in (ia, ib):
                if s >= 0 and _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j,
                                          new1x, new1y, new1z, new2x, new2y, new2z):
                    return False
            for s in (ja, jb):
                if s >= 0 and _slot_flips(P, j, s, vf_next, vf_prev, vf_ref, i,
                                          new2x, new2y, new2z, new1x, new1y, new1z):
                    return False
        elif (_faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j,
                          new1x, new1y, new1z, new2x, new2y, new2z)
              or _faces_flip(P, j, vf_off, vf_next, vf_prev, vf_ref, i,
                             new2x, new2y, new2z, new1x, new1y, new1z)):
            return False
    P[i, 0] = new1x
    P[i, 1] = new1y
    P[i, 2] = new1z
    P[j, 0] = new2x
    P[j, 1] = new2y
    P[j, 2] = new2z
    return True


@njit(cache=True, parallel=True)
def slot_references(P, faces, vf_off, vf_faces, vf_next, vf_prev):
    """
    Guard references per vertex-face slot: for the face of slot s, the sum of the
    ring area vectors of its three corners, as a float32 unit vector.
    """
    n = len(vf_off) - 1
    A = np.zeros((n, 3))
    for i in prange(n):
        ax, ay, az, _, _, _ = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
        A[i, 0] = ax
        A[i, 1] = ay
        A[i, 2] = az
    out = np.zeros((len(vf_faces), 3), dtype=np.float32)
    for s in prange(len(vf_faces)):
        f = vf_faces[s]
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        rx = A[a, 0] + A[b, 0] + A[c, 0]
        ry = A[a, 1] + A[b, 1] + A[c, 1]
        rz = A[a, 2] + A[b, 2] + A[c, 2]
        r = np.sqrt(rx * rx + ry * ry + rz * rz)
        if r > 0.0:
            out[s, 0] = rx / r
            out[s, 1] = ry / r
            out[s, 2] = rz / r
    return out
