"""
Compiled ring primitives and the guard, shared by the surface sweeps (and, at the
end, the guard of the region sweeps: faces by their corners' turned slots, a
reference per slot).

The area vector of vertex i, ``A_i = sum over its faces (i, b, c) of (b - i) x (c - i)``
(twice the sum of the incident face area vectors), and the sum of its ring come
from one pass over its vertex-face slots. The guard refuses a move that would
invert or collapse a well-oriented face: a face whose normal agrees with its
reference ``vf_ref[s]`` (the sum of its corners' input area vectors, a float32 unit
vector per vertex-face slot) must keep ``new . old > 0`` and ``new . ref > 0``;
a face folded against its reference may change freely, so that folds can unfold.

Step budgets make the check cheap: ``guard_budgets`` (one pass over the faces
before a kernel) gives every vertex a radius below which no face can turn, in the
guard state ``G`` (n, 4): the anchor position (columns 0-2) and the squared budget
(column 3; ``-b`` once spent). A move that keeps its vertices inside unspent
budgets needs no check; any other move is checked exactly face by face and, if it
takes a vertex out of its budget, spends the budgets of that vertex and its
neighbours (``_spend``). Every helper used inside a kernel's
parallel loop is inlined: an out-of-line call there, even one never taken, slows
the whole loop about twofold. The numpy twin is ``guard_numpy.py``; it checks
every move exactly and makes the same decisions.
"""

import numpy as np
from numba import njit, prange

from .tolerances import REF_SCALE, TINY

__all__ = ["slot_references", "guard_budgets", "slot_budgets", "guard_state"]

# step budget factor (see guard_budgets)
_BUDGET = 0.49
# a region reference's fixed point, read as q * _INV_REF (the same in the twin)
_INV_REF = 1.0 / REF_SCALE


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def _face_edges(P, faces, f):
    """The edge vectors ``b - a`` and ``c - a`` of face f = (a, b, c)."""
    a = faces[f, 0]
    b = faces[f, 1]
    c = faces[f, 2]
    return (P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2],
            P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2])


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def _faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j, newix, newiy, newiz,
                newjx, newjy, newjz, done=-1):
    """True if the move of i (and j) would flip or collapse any face around i; not
    the faces that also hold ``done`` (checked around it already; -1: none)."""
    for s in range(vf_off[i], vf_off[i + 1]):
        if vf_next[s] == done or vf_prev[s] == done:
            continue
        if _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j, newix, newiy, newiz,
                       newjx, newjy, newjz):
            return True
    return False


@njit(cache=True, inline="always")
def _within(G, i, newx, newy, newz):
    """True if vertex i at (newx, newy, newz) is inside its step budget (never when spent)."""
    dx = newx - G[i, 0]
    dy = newy - G[i, 1]
    dz = newz - G[i, 2]
    return dx * dx + dy * dy + dz * dz < G[i, 3]


@njit(cache=True, inline="always")
def _mark_spent(G, v):
    """
    Mark the budget of v spent, keeping its value: b > 0 becomes -b. A zero budget
    needs no mark: no move stays inside it, so every move of v spends.
    """
    b = G[v, 3]
    if b > 0.0:
        G[v, 3] = -b


@njit(cache=True, inline="always")
def _spend(G, i, newx, newy, newz, vf_off, vf_next):
    """
    Vertex i is about to move to (newx, newy, newz) after an exact check. If that
    leaves its budget as taken, the faces around it lose their bound: i and its
    neighbours are marked spent, and their moves are checked exactly until the
    budgets are taken again. A spent vertex that stays inside its budget as taken
    spends nothing more: its faces with vertices still inside theirs keep the bound,
    and the others already have spent corners. Safe inside a parallel batch: the
    operations of a batch share no face, so no other operation of the batch moves
    (or reads the budget of) a neighbour of i, and every store is the same value.
    """
    taken = abs(G[i, 3])
    dx = newx - G[i, 0]
    dy = newy - G[i, 1]
    dz = newz - G[i, 2]
    if dx * dx + dy * dy + dz * dz < taken:
        return
    _mark_spent(G, i)
    for s in range(vf_off[i], vf_off[i + 1]):
        _mark_spent(G, vf_next[s])


@njit(cache=True, inline="always")
def _node_allowed(P, G, i, newx, newy, newz, guard, vf_off, vf_next, vf_prev, vf_ref):
    """The guard for a move of vertex i alone: True if it may be applied."""
    if not guard or _within(G, i, newx, newy, newz):
        return True
    if _faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, -1, newx, newy, newz,
                   0.0, 0.0, 0.0):
        return False
    _spend(G, i, newx, newy, newz, vf_off, vf_next)
    return True


@njit(cache=True, inline="always")
def _pair_allowed(P, G, i, j, new1x, new1y, new1z, new2x, new2y, new2z, guard, vf_off,
                  vf_next, vf_prev, vf_ref):
    """
    The guard for a joint move of vertices i and j: True if it may be applied. Inside
    both budgets nothing is checked; otherwise every face around either end is
    checked exactly with both new positions, once: the edge's wings around i.
    """
    if not guard or (_within(G, i, new1x, new1y, new1z)
                     and _within(G, j, new2x, new2y, new2z)):
        return True
    if (_faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j,
                    new1x, new1y, new1z, new2x, new2y, new2z)
            or _faces_flip(P, j, vf_off, vf_next, vf_prev, vf_ref, i,
                           new2x, new2y, new2z, new1x, new1y, new1z, i)):
        return False
    _spend(G, i, new1x, new1y, new1z, vf_off, vf_next)
    _spend(G, j, new2x, new2y, new2z, vf_off, vf_next)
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


@njit(cache=True, parallel=True)
def guard_budgets(P, faces, face_ref, vf_off, vf_faces, G, factor=_BUDGET):
    """
    Take the guard's step budgets: for every vertex, its position now (``G[:, :3]``)
    and its squared budget (``G[:, 3]``). While every vertex stays within the square
    root of its budget of that position, no well-oriented face can flip or collapse,
    so the exact check would accept every such move.

    For a face (a, b, c) with normal o and unit reference r (``face_ref``), moving the
    corners by d_a, d_b, d_c changes o by ``d_a x (b - c) + d_b x (c - a) + d_c x (a - b)``
    plus ``(d_b - d_a) x (d_c - d_a)``. With every |d| at most
    ``rho = 0.49 (o . r) / perimeter`` (half the inradius times cos(o, r), with a margin
    for the float32 references) the change is below ``rho perimeter + 3 rho^2 < 0.56 o . r``
    (a triangle's ``|o|`` is at most ``perimeter^2 / (6 sqrt 3)``), so ``new . r > 0`` and
    the normal stays within 34 degrees of o: any two positions inside the budgets are
    within 68 degrees of each other, so ``new . old > 0``. The perimeter is bounded by
    ``sqrt(3 (|ab|^2 + |bc|^2 + |ca|^2))``, which needs no square root. A folded face
    (``o . r <= 0``) gives its corners a budget of 0, so that every move of them is
    checked exactly: with no budget, an unchecked move could unfold it and a second
    one fold it back, which the exact check refuses. A vertex's budget is the least
    of its faces'.

    ``factor`` is the 0.49 above. In general, with ``rho = factor (o . r) /
    perimeter`` the change of ``o`` is at most ``(factor + factor^2 / (2 sqrt 3))
    (o . r)``: below ``o . r`` for any factor up to 0.8. The region sweeps take
    their budgets slot by slot (``slot_budgets``).
    """
    m = len(faces)
    q = np.zeros(m)
    for f in prange(m):
        ux, uy, uz, wx, wy, wz = _face_edges(P, faces, f)
        ox, oy, oz = _cross(ux, uy, uz, wx, wy, wz)
        orr = ox * face_ref[f, 0] + oy * face_ref[f, 1] + oz * face_ref[f, 2]
        if orr <= 0.0:  # folded: its corners get no budget
            q[f] = 0.0
            continue
        vx = wx - ux
        vy = wy - uy
        vz = wz - uz
        per2 = 3.0 * (ux * ux + uy * uy + uz * uz + wx * wx + wy * wy + wz * wz
                      + vx * vx + vy * vy + vz * vz)
        q[f] = factor * factor * orr * orr / per2
    n = len(vf_off) - 1
    for i in prange(n):
        G[i, 0] = P[i, 0]
        G[i, 1] = P[i, 1]
        G[i, 2] = P[i, 2]
        best = np.inf
        for s in range(vf_off[i], vf_off[i + 1]):
            best = min(best, q[vf_faces[s]])
        G[i, 3] = best


@njit(cache=True, parallel=True)
def slot_budgets(P, vf_off, s_next, s_prev, slot_ref, G, floor, factor):
    """
    The step budgets of the region sweeps (``guard_budgets``' bound, ``factor`` as
    there), from every vertex's slots: its faces as its slots turn them, with their
    turned references ``slot_ref`` (int16 of ``REF_SCALE``, the values the exact
    check reads), so the faces of a vertex are read in the order of its slots. Their
    exact check compares a face with its reference only (``new . r > TINY |o|``), so
    a face with ``o . r <= floor |o|`` (``floor >= 0``), folded ones included, gives
    its corner no budget: every move of it is checked exactly. ``floor`` must be
    >= 0: below, a folded face would give its corners a budget and fold back
    unchecked.
    """
    n = len(vf_off) - 1
    for v in prange(n):
        px, py, pz = P[v, 0], P[v, 1], P[v, 2]
        G[v, 0] = px
        G[v, 1] = py
        G[v, 2] = pz
        best = np.inf
        for s in range(vf_off[v], vf_off[v + 1]):
            a, b = s_next[s], s_prev[s]
            ux, uy, uz = P[a, 0] - px, P[a, 1] - py, P[a, 2] - pz
            wx, wy, wz = P[b, 0] - px, P[b, 1] - py, P[b, 2] - pz
            ox, oy, oz = _cross(ux, uy, uz, wx, wy, wz)
            orr = (ox * (slot_ref[s, 0] * _INV_REF) + oy * (slot_ref[s, 1] * _INV_REF)
                   + oz * (slot_ref[s, 2] * _INV_REF))
            if orr <= floor * np.sqrt(ox * ox + oy * oy + oz * oz):
                best = 0.0
                break
            vx, vy, vz = wx - ux, wy - uy, wz - uz
            per2 = 3.0 * (ux * ux + uy * uy + uz * uz + wx * wx + wy * wy + wz * wz
                          + vx * vx + vy * vy + vz * vz)
            best = min(best, factor * factor * orr * orr / per2)
        G[v, 3] = best


@njit(cache=True, parallel=True)
def guard_state(P, G):
    """
    ``(fingerprint, spent)``: a hash of the bits of the positions ``P`` (C-contiguous
    float64), which changes with any coordinate, and the number of spent budgets in
    ``G``. The budgets stay valid from one kernel to the next while the positions are
    changed by the kernels alone (each keeps every vertex inside its budget or spends
    it), so a smoother takes them again only when the fingerprint has changed (the
    positions were set from outside) or many are spent.
    """
    B = P.view(np.uint64)
    acc = np.uint64(0)
    spent = 0
    for i in prange(B.shape[0]):
        m = np.uint64(i) * np.uint64(0x9E3779B97F4A7C15) | np.uint64(1)  # odd: bijective
        acc += (B[i, 0] ^ (B[i, 1] * np.uint64(3)) ^ (B[i, 2] * np.uint64(5))) * m
        spent += G[i, 3] < 0.0
    return acc, spent


@njit(cache=True, inline="always")
def _area(P, faces, f):
    ux, uy, uz, vx, vy, vz = _face_edges(P, faces, f)
    return _cross(ux, uy, uz, vx, vy, vz)


# -- the guard of the region sweeps (regions_numba.py): faces by the turned slots of
# their corners (RegionGeometry.slot_next, slot_prev), with the references turned
# alike, slot by slot (RegionGeometry.slot_ref)

@njit(cache=True, inline="always")
def _at(P, w, i, ix, iy, iz, j, jx, jy, jz):
    if w == i:
        return ix, iy, iz
    if w == j:
        return jx, jy, jz
    return P[w, 0], P[w, 1], P[w, 2]


@njit(cache=True)
def _turns(P, vf_off, s_next, s_prev, slot_ref, v, i, ix, iy, iz, j, jx, jy, jz, done):
    """True if a face around v turns past its reference once i and j move to their
    new positions ``(ix, iy, iz)`` and ``(jx, jy, jz)`` (each face as v's slot turns
    it, with the slot's reference); not the faces that also hold ``done`` (checked
    around it already; -1: none)."""
    px, py, pz = P[v, 0], P[v, 1], P[v, 2]
    for s in range(vf_off[v], vf_off[v + 1]):
        a, b = s_next[s], s_prev[s]
        if a == done or b == done:
            continue
        ox, oy, oz = _cross(P[a, 0] - px, P[a, 1] - py, P[a, 2] - pz,
                            P[b, 0] - px, P[b, 1] - py, P[b, 2] - pz)
        rx = slot_ref[s, 0] * _INV_REF
        ry = slot_ref[s, 1] * _INV_REF
        rz = slot_ref[s, 2] * _INV_REF
        if ox * rx + oy * ry + oz * rz <= 0.0:
            continue  # already turned: may unfold
        x0, y0, z0 = _at(P, v, i, ix, iy, iz, j, jx, jy, jz)
        x1, y1, z1 = _at(P, a, i, ix, iy, iz, j, jx, jy, jz)
        x2, y2, z2 = _at(P, b, i, ix, iy, iz, j, jx, jy, jz)
        ax, ay, az = _cross(x1 - x0, y1 - y0, z1 - z0, x2 - x0, y2 - y0, z2 - z0)
        norm = np.sqrt(ox * ox + oy * oy + oz * oz)
        if ax * rx + ay * ry + az * rz <= TINY * norm:
            return True
    return False


@njit(cache=True, inline="always")
def _allowed(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, i, ix, iy, iz, j, jx, jy,
             jz):
    """
    The guard for a move of i (and of j, or -1) to the given positions: True if it may
    be applied. Inside the step budgets (``slot_budgets`` with a floor, so that every
    face of a budgeted vertex is well oriented with a margin) the check would pass and
    is not made; otherwise every face around the moved vertices is checked exactly and
    a taken move spends their budgets and their neighbours' (``guard_numba._spend``).
    """
    if _within(G, i, ix, iy, iz) and (j < 0 or _within(G, j, jx, jy, jz)):
        return True
    if _turns(P, vf_off, s_next, s_prev, slot_ref, i, i, ix, iy, iz, j, jx, jy, jz, -1):
        return False
    # the faces of both (the edge's wings) were checked around i
    if j >= 0 and _turns(P, vf_off, s_next, s_prev, slot_ref, j, i, ix, iy, iz, j, jx, jy, jz,
                         i):
        return False
    _spend(G, i, ix, iy, iz, vv_off, vv_idx)
    if j >= 0:
        _spend(G, j, jx, jy, jz, vv_off, vv_idx)
    return True


@njit(cache=True, inline="always")
def _move_pair(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, guard, i, j, d1x, d1y,
               d1z, d2x, d2y, d2z, t, moved, rejected):
    """Move i by d1 and j by d2 unless the guard refuses; record the operation t."""
    ix, iy, iz = P[i, 0] + d1x, P[i, 1] + d1y, P[i, 2] + d1z
    jx, jy, jz = P[j, 0] + d2x, P[j, 1] + d2y, P[j, 2] + d2z
    if guard and not _allowed(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, i, ix, iy,
                              iz, j, jx, jy, jz):
        rejected[t] = 1
        return
    P[i, 0], P[i, 1], P[i, 2] = ix, iy, iz
    P[j, 0], P[j, 1], P[j, 2] = jx, jy, jz
    moved[t] = max(np.sqrt(d1x * d1x + d1y * d1y + d1z * d1z),
                   np.sqrt(d2x * d2x + d2y * d2y + d2z * d2z))
