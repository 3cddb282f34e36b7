"""
Compiled ring primitives and the guard, shared by the surface sweeps.

The area vector of vertex i, ``A_i = sum over its faces (i, b, c) of (b - i) x (c - i)``
(twice the sum of the incident face area vectors), and the sum of its ring come
from one pass over its vertex-face slots. The guard refuses a move that would
invert or collapse a well-oriented face: a face whose normal agrees with its
reference ``vf_ref[s]`` (the sum of its corners' input area vectors, a float32 unit
vector per vertex-face slot) must keep ``new . old > 0`` and ``new . ref > 0``;
a face folded against its reference may change freely, so that folds can unfold.
A per-vertex step budget, taken once per sweep (``guard_budgets``), below which no
face can turn whatever its corners do inside theirs, lets most moves skip the
check altogether; a move outside it is checked exactly, face by face. Both give
the same decisions as checking every move. The numpy twin is ``guard_numpy.py``.
"""

import numpy as np
from numba import njit, prange

__all__ = ["slot_references", "guard_budgets"]

# margin on the guard's safe radius (its references are float32 unit vectors)
_SAFE = 0.98
# step budget factor (see guard_budgets): half the margin
_BUDGET = 0.5 * _SAFE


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


@njit(cache=True, parallel=True)
def guard_budgets(P, faces, face_ref, vf_off, vf_faces, S, budget):
    """
    Squared step budget of every vertex (``budget``) and its position now (``S``):
    while every vertex stays within ``sqrt(budget)`` of ``S``, no well-oriented
    face can flip or collapse, so moves inside the budgets need no check at all.

    For a face (a, b, c) with normal o and unit reference r (``face_ref``), moving
    each corner by at most rho changes o by at most ``rho * perimeter + 3 rho^2``
    (the linear terms are ``d_a x (b - c) + d_b x (c - a) + d_c x (a - b)``). With
    ``rho <= 0.49 (o . r) / perimeter`` (half the inradius times cos(o, r), with a
    margin for the float32 references) that is less than ``o . r``, so the new
    normal keeps ``new . r > 0`` and stays within 35 degrees of o, hence
    ``new . old > 0`` for any two positions inside the budgets: the exact check
    would accept every such move. The perimeter is bounded by
    ``sqrt(3 (|ab|^2 + |bc|^2 + |ca|^2))`` (equal for an equilateral face), which
    needs no square root. Folded faces (``o . r <= 0``) may change freely and set
    no budget. A vertex's budget is the least of its faces'.
    """
    m = len(faces)
    q = np.zeros(m)
    for f in prange(m):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ux = P[b, 0] - P[a, 0]
        uy = P[b, 1] - P[a, 1]
        uz = P[b, 2] - P[a, 2]
        wx = P[c, 0] - P[a, 0]
        wy = P[c, 1] - P[a, 1]
        wz = P[c, 2] - P[a, 2]
        ox, oy, oz = _cross(ux, uy, uz, wx, wy, wz)
        orr = ox * face_ref[f, 0] + oy * face_ref[f, 1] + oz * face_ref[f, 2]
        if orr <= 0.0:
            q[f] = np.inf
            continue
        vx = wx - ux
        vy = wy - uy
        vz = wz - uz
        per2 = 3.0 * (ux * ux + uy * uy + uz * uz + wx * wx + wy * wy + wz * wz
                      + vx * vx + vy * vy + vz * vz)
        q[f] = _BUDGET * _BUDGET * orr * orr / per2
    n = len(vf_off) - 1
    for i in prange(n):
        S[i, 0] = P[i, 0]
        S[i, 1] = P[i, 1]
        S[i, 2] = P[i, 2]
        best = np.inf
        for s in range(vf_off[i], vf_off[i + 1]):
            best = min(best, q[vf_faces[s]])
        budget[i] = best


@njit(cache=True, inline="always")
def _within(P, S, budget, i, newx, newy, newz):
    """True if vertex i at (newx, newy, newz) is inside its step budget."""
    dx = newx - S[i, 0]
    dy = newy - S[i, 1]
    dz = newz - S[i, 2]
    return dx * dx + dy * dy + dz * dz < budget[i]


@njit(cache=True)
def _spend(budget, i, vf_off, vf_next):
    """
    Vertex i moved outside its budget (after an exact check): its faces lose the
    bound, so i and its neighbours are checked exactly from now on in this sweep.
    Safe inside a parallel batch: the neighbours of a moved vertex are never moved
    in the same batch (operations of a batch share no face).
    """
    budget[i] = 0.0
    for s in range(vf_off[i], vf_off[i + 1]):
        budget[vf_next[s]] = 0.0


@njit(cache=True)
def _pair_refused(P, budget, i, j, new1x, new1y, new1z, new2x, new2y, new2z,
                  vf_off, vf_next, vf_prev, vf_ref):
    """
    The slow path of the guard, for a move outside a budget: True if the move of i
    and j would flip or collapse a face around either; else their budgets (and
    their neighbours') are spent, since the move is about to be taken.
    """
    if (_faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j,
                    new1x, new1y, new1z, new2x, new2y, new2z)
            or _faces_flip(P, j, vf_off, vf_next, vf_prev, vf_ref, i,
                           new2x, new2y, new2z, new1x, new1y, new1z)):
        return True
    _spend(budget, i, vf_off, vf_next)
    _spend(budget, j, vf_off, vf_next)
    return False
