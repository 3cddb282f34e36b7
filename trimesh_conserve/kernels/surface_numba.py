"""
Compiled surface sweeps (numba ``prange`` over the operations of a batch, batches
one after another). The numpy twin is ``surface_numpy.py``: same names, same
signatures, same results up to round-off.

Arguments shared by the sweep kernels
-------------------------------------
P : (n, 3) float64
  Positions, updated in place.
order, offsets : int64
  Operations sorted by batch; batch ``j`` is ``order[offsets[j]:offsets[j + 1]]``.
vf_off, vf_next, vf_prev : int
  The vertex-face CSR of a SurfaceTable: ``(i, vf_next[s], vf_prev[s])`` is a
  rotation of the face of slot s of vertex i.
vf_ref : (3m, 3) float32
  Guard reference per vertex-face slot (read only when ``guard``).
G : (n, 4) float64
  Guard state (``guard_budgets``; read and written only when ``guard``): the anchor
  of every vertex and its squared step budget. A move that keeps its vertices inside
  unspent budgets is taken unchecked; any other is checked exactly face by face, and
  a taken one that leaves a budget spends that vertex's and its neighbours'. The
  numpy twins check every move exactly; both make the same decisions.
relax : float
  Under-relaxation factor omega in (0, 1] (thesis eq. 4.5).
guard : bool
  Refuse a move that would flip or collapse a well-oriented incident face.
moved : (len(order),) float64
  Output: length of the applied move of each operation (0 when skipped).
rejected : (len(order),) int8
  Output: 1 where the guard rejected the move.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _area_and_ring, _cross, _node_allowed, _pair_allowed
from .tolerances import SHIFT_TRUST, TINY

__all__ = ["sweep_volume_node", "sweep_volume_edge", "sweep_tsur_edge", "sweep_target_edge",
           "signed_volume", "mean_edge_length", "mean_dihedral"]


@njit(cache=True, inline="always")
def _weighted_ring(P, i, vf_off, vf_next, skip):
    """
    Inverse-edge-length weights around interior vertex i: their total W, the
    weighted sum S of the neighbours other than ``skip`` and the weight of ``skip``.
    """
    xi0 = P[i, 0]
    xi1 = P[i, 1]
    xi2 = P[i, 2]
    total = 0.0
    sx = 0.0
    sy = 0.0
    sz = 0.0
    wskip = 0.0
    for s in range(vf_off[i], vf_off[i + 1]):
        b = vf_next[s]
        dx = P[b, 0] - xi0
        dy = P[b, 1] - xi1
        dz = P[b, 2] - xi2
        w = 1.0 / max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-300)
        total += w
        if b == skip:
            wskip = w
        else:
            sx += w * P[b, 0]
            sy += w * P[b, 1]
            sz += w * P[b, 2]
    return total, sx, sy, sz, wskip


@njit(cache=True, parallel=True)
def sweep_volume_node(P, order, offsets, vf_off, vf_next, vf_prev, vf_ref, G, cn0, cn1,
                      relax, weighted, guard, moved, rejected):
    """
    Single-node volume-conserving relaxation (thesis Alg 4).

    ``cn0[i], cn1[i]`` are the crease neighbours of vertex i (-1 when i is not on a
    crease): such a vertex targets their midpoint and moves only along the crease
    direction, made perpendicular to its area vector.
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            i = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            xi0 = P[i, 0]
            xi1 = P[i, 1]
            xi2 = P[i, 2]
            ax, ay, az, sx, sy, sz = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
            aa = ax * ax + ay * ay + az * az
            if aa == 0.0:
                continue
            if cn0[i] >= 0:
                p = cn0[i]
                q = cn1[i]
                dx = 0.5 * (P[p, 0] + P[q, 0]) - xi0
                dy = 0.5 * (P[p, 1] + P[q, 1]) - xi1
                dz = 0.5 * (P[p, 2] + P[q, 2]) - xi2
                tx = P[q, 0] - P[p, 0]
                ty = P[q, 1] - P[p, 1]
                tz = P[q, 2] - P[p, 2]
                ta = (tx * ax + ty * ay + tz * az) / aa
                tx -= ta * ax
                ty -= ta * ay
                tz -= ta * az
                tt = tx * tx + ty * ty + tz * tz
                if tt == 0.0:
                    continue
                dt = (dx * tx + dy * ty + dz * tz) / tt
                dx = dt * tx
                dy = dt * ty
                dz = dt * tz
            else:
                if weighted:  # inverse-edge-length target
                    deg, sx, sy, sz, _ = _weighted_ring(P, i, vf_off, vf_next, -1)
                else:
                    deg = vf_off[i + 1] - vf_off[i]
                dx = sx / deg - xi0  # thesis eq. 4.4: umbrella target
                dy = sy / deg - xi1
                dz = sz / deg - xi2
                da = (dx * ax + dy * ay + dz * az) / aa  # thesis Alg 4: remove d.n n
                dx -= da * ax
                dy -= da * ay
                dz -= da * az
            dx *= relax
            dy *= relax
            dz *= relax
            if not np.isfinite(dx + dy + dz):
                continue  # never write a non-finite coordinate
            newx = xi0 + dx
            newy = xi1 + dy
            newz = xi2 + dz
            if not _node_allowed(P, G, i, newx, newy, newz, guard, vf_off, vf_next, vf_prev,
                                 vf_ref):
                rejected[t] = 1
                continue
            P[i, 0] = newx
            P[i, 1] = newy
            P[i, 2] = newz
            moved[t] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def _common_shift(P, pa, pb, a1x, a1y, a1z, a2x, a2y, a2z, d1x, d1y, d1z, d2x, d2y, d2z):
    """
    The common shift ``h u`` that makes the pair moves d1, d2 of an edge with end
    area vectors A1, A2 and wings pa, pb keep the volume exactly (thesis Alg 5 in
    exact form): ``A = A1 + A2 + v x (d1 - d2)``, ``v = P[pa] - P[pb]``,
    ``u = A / |A|``, ``h = -(d1 . A1 + d2 . A2 + d2 . (v x d1)) / |A|``. Returns
    ``(ok, h, ux, uy, uz)``; not ok when ``|A| <= 1e-13 (|A1| + |A2|)``.
    """
    vx = P[pa, 0] - P[pb, 0]
    vy = P[pa, 1] - P[pb, 1]
    vz = P[pa, 2] - P[pb, 2]
    cx, cy, cz = _cross(vx, vy, vz, d1x - d2x, d1y - d2y, d1z - d2z)
    Ax = a1x + a2x + cx
    Ay = a1y + a2y + cy
    Az = a1z + a2z + cz
    norm_a = np.sqrt(Ax * Ax + Ay * Ay + Az * Az)
    scale = (np.sqrt(a1x * a1x + a1y * a1y + a1z * a1z)
             + np.sqrt(a2x * a2x + a2y * a2y + a2z * a2z))
    if norm_a <= TINY * scale or norm_a == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    wx, wy, wz = _cross(vx, vy, vz, d1x, d1y, d1z)
    h = -(d1x * a1x + d1y * a1y + d1z * a1z
          + d2x * a2x + d2y * a2y + d2z * a2z
          + d2x * wx + d2y * wy + d2z * wz) / norm_a
    return True, h, Ax / norm_a, Ay / norm_a, Az / norm_a


@njit(cache=True, inline="always")
def _apply_pair(P, G, i, j, d1x, d1y, d1z, d2x, d2y, d2z, guard, vf_off, vf_next, vf_prev,
                vf_ref, moved, rejected, t):
    """
    Apply the pair move (d1, d2) of operation t through the guard, recording
    ``moved`` and ``rejected``; a non-finite move is never written.
    """
    if not np.isfinite(d1x + d1y + d1z + d2x + d2y + d2z):
        return
    new1x = P[i, 0] + d1x
    new1y = P[i, 1] + d1y
    new1z = P[i, 2] + d1z
    new2x = P[j, 0] + d2x
    new2y = P[j, 1] + d2y
    new2z = P[j, 2] + d2z
    if not _pair_allowed(P, G, i, j, new1x, new1y, new1z, new2x, new2y, new2z, guard, vf_off,
                         vf_next, vf_prev, vf_ref):
        rejected[t] = 1
        return
    P[i, 0] = new1x
    P[i, 1] = new1y
    P[i, 2] = new1z
    P[j, 0] = new2x
    P[j, 1] = new2y
    P[j, 2] = new2z
    moved[t] = max(np.sqrt(d1x * d1x + d1y * d1y + d1z * d1z),
                   np.sqrt(d2x * d2x + d2y * d2y + d2z * d2z))


#: why `_joint_moves` gives no move: an almost collapsed edge has no target; an edge
#: whose constraint vanishes has no shift
_NO_TARGET, _NO_SHIFT = 1, 2


@njit(cache=True, inline="always")
def _joint_moves(P, i, j, pa, pb, vf_off, vf_next, vf_prev, relax, weighted):
    """
    The exact pair moves d1, d2 of the edge (i, j) of interior vertices with wings pa,
    pb (see ``sweep_volume_edge``): the under-relaxed joint Laplacian moves plus the
    common shift. Returns ``(status, d1, d2)``, status 0 when there is a move, else
    ``_NO_TARGET`` or ``_NO_SHIFT``.
    """
    deg1 = vf_off[i + 1] - vf_off[i]
    deg2 = vf_off[j + 1] - vf_off[j]
    a1x, a1y, a1z, s1x, s1y, s1z = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
    a2x, a2y, a2z, s2x, s2y, s2z = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
    if weighted:  # inverse-edge-length weights
        w1, s1x, s1y, s1z, w = _weighted_ring(P, i, vf_off, vf_next, j)
        w2, s2x, s2y, s2z, _ = _weighted_ring(P, j, vf_off, vf_next, i)
    else:  # umbrella: unit weights, sums of the other neighbours
        w1 = float(deg1)
        w2 = float(deg2)
        w = 1.0
        s1x -= P[j, 0]
        s1y -= P[j, 1]
        s1z -= P[j, 2]
        s2x -= P[i, 0]
        s2y -= P[i, 1]
        s2z -= P[i, 2]
    # joint targets X1 = (S1 + w X2) / W1, X2 = (S2 + w X1) / W2 (thesis eq.
    # 4.3-4.4 for unit weights: X1 = (n2 S1 + S2) / (n1 n2 - 1))
    den = w1 * w2 - w * w
    # a very short edge dominates both weight totals: the 2x2 system is then
    # singular to round-off, and its solution is noise (or not finite)
    if not den > TINY * w1 * w2:
        return _NO_TARGET, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    x1x = (w2 * s1x + w * s2x) / den
    x1y = (w2 * s1y + w * s2y) / den
    x1z = (w2 * s1z + w * s2z) / den
    x2x = (s2x + w * x1x) / w2
    x2y = (s2y + w * x1y) / w2
    x2z = (s2z + w * x1z) / w2
    # under-relaxed moves, thesis eq. 4.5
    d1x = relax * (x1x - P[i, 0])
    d1y = relax * (x1y - P[i, 1])
    d1z = relax * (x1z - P[i, 2])
    d2x = relax * (x2x - P[j, 0])
    d2y = relax * (x2y - P[j, 1])
    d2z = relax * (x2z - P[j, 2])
    ok, h, ux, uy, uz = _common_shift(P, pa, pb, a1x, a1y, a1z, a2x, a2y, a2z, d1x, d1y, d1z,
                                      d2x, d2y, d2z)
    if not ok:
        return _NO_SHIFT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return (0, d1x + h * ux, d1y + h * uy, d1z + h * uz, d2x + h * ux, d2y + h * uy,
            d2z + h * uz)


@njit(cache=True, parallel=True)
def sweep_volume_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref, G,
                      relax, weighted, guard, moved, rejected):
    """
    Edge volume-conserving relaxation (thesis Alg 5), in exact form.

    For edge e = (X1, X2) = (edges[e, 0], edges[e, 1]) with wing vertices
    Pa = wings[e, 0] (opposite in the face holding X1 -> X2) and Pb = wings[e, 1]:
    both ends move by their under-relaxed joint Laplacian moves d1, d2 plus a common
    shift h u. Moving X1 by a and X2 by b changes the volume by exactly
    ``(a . A1 + b . A2 + b . (v x a)) / 6`` with ``v = Pa - Pb``; the shift's square
    drops out, so ``A = A1 + A2 + v x (d1 - d2)``, ``u = A / |A|`` and
    ``h = -(d1 . A1 + d2 . A2 + d2 . (v x d1)) / |A|`` conserve it. Skipped when
    ``|A| <= 1e-13 (|A1| + |A2|)``.
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            e = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            i = edges[e, 0]
            j = edges[e, 1]
            status, d1x, d1y, d1z, d2x, d2y, d2z = _joint_moves(
                P, i, j, wings[e, 0], wings[e, 1], vf_off, vf_next, vf_prev, relax, weighted)
            if status:
                continue
            _apply_pair(P, G, i, j, d1x, d1y, d1z, d2x, d2y, d2z, guard, vf_off, vf_next,
                        vf_prev, vf_ref, moved, rejected, t)


@njit(cache=True, inline="always")
def _tsur_lift(P, i, j, a1x, a1y, a1z, a2x, a2y, a2z, relax):
    """
    TSUR undulation removal of edge (i, j) with end area vectors A1, A2 (thesis
    section 5.3): the common normal n = normalised(A1/|A1| + A2/|A2|) (eq. 5.2), the
    heights h_i above the midpoint plane, and the moves s_i along n to the common
    height ``h = (h1 g1 + h2 g2) / (g1 + g2)``, ``g_i = n . A_i``, which keeps the
    volume exactly (the two moves are parallel). Returns ``(ok, nx, ny, nz, s1, s2)``;
    ``ok`` is False for a degenerate edge or a non-finite move.
    """
    l1 = np.sqrt(a1x * a1x + a1y * a1y + a1z * a1z)
    l2 = np.sqrt(a2x * a2x + a2y * a2y + a2z * a2z)
    if l1 == 0.0 or l2 == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    nx = a1x / l1 + a2x / l2
    ny = a1y / l1 + a2y / l2
    nz = a1z / l1 + a2z / l2
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if ln <= TINY:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    nx /= ln
    ny /= ln
    nz /= ln
    h1 = (0.5 * (P[i, 0] - P[j, 0]) * nx + 0.5 * (P[i, 1] - P[j, 1]) * ny
          + 0.5 * (P[i, 2] - P[j, 2]) * nz)
    h2 = -h1
    g1 = nx * a1x + ny * a1y + nz * a1z
    g2 = nx * a2x + ny * a2y + nz * a2z
    den = g1 + g2
    if abs(den) <= TINY * (l1 + l2):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    h = (h1 * g1 + h2 * g2) / den
    s1 = relax * (h - h1)
    s2 = relax * (h - h2)
    if not np.isfinite(s1 + s2):  # never write a non-finite coordinate
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, nx, ny, nz, s1, s2


@njit(cache=True, inline="always")
def _end_areas(P, e, edges, vf_off, vf_next, vf_prev):
    """The end points i, j of edge e and their area vectors A1, A2."""
    i = edges[e, 0]
    j = edges[e, 1]
    a1x, a1y, a1z, _, _, _ = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
    a2x, a2y, a2z, _, _, _ = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
    return i, j, a1x, a1y, a1z, a2x, a2y, a2z


@njit(cache=True, parallel=True)
def sweep_tsur_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref, G,
                    relax, guard, moved, rejected):
    """
    TSUR undulation removal on edges (thesis section 5.3), in exact form.

    Both end points get the same height along n = normalised(n1 + n2) (the unit area
    vectors of the two ends, thesis eq. 5.2) above their projections onto the plane
    through the edge midpoint. With heights h_i above that plane and g_i = n . A_i,
    moving end i by (h - h_i) n changes the volume by (h - h_i) g_i / 6, so the
    common height ``h = (h1 g1 + h2 g2) / (g1 + g2)`` keeps it exactly.
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            e = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            i, j, a1x, a1y, a1z, a2x, a2y, a2z = _end_areas(P, e, edges, vf_off, vf_next,
                                                             vf_prev)
            ok, nx, ny, nz, s1, s2 = _tsur_lift(P, i, j, a1x, a1y, a1z, a2x, a2y, a2z, relax)
            if not ok:
                continue
            _apply_pair(P, G, i, j, s1 * nx, s1 * ny, s1 * nz, s2 * nx, s2 * ny, s2 * nz, guard,
                        vf_off, vf_next, vf_prev, vf_ref, moved, rejected, t)


@njit(cache=True, inline="always")
def _target_moves(P, T, i, j, pa, pb, vf_off, vf_next, vf_prev, relax):
    """
    The exact pair moves of the edge (i, j) of interior vertices with wings pa, pb
    toward the targets ``T``: ``d_k = relax (T_k - X_k)`` plus the common shift of
    ``_common_shift``. Returns ``(status, d1, d2)`` as ``_joint_moves``: ``_NO_SHIFT``
    also when the shift is longer than ``SHIFT_TRUST`` times the longer move (the
    pair's area vectors cancel; the shift would run away).
    """
    a1x, a1y, a1z, _, _, _ = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
    a2x, a2y, a2z, _, _, _ = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
    d1x = relax * (T[i, 0] - P[i, 0])
    d1y = relax * (T[i, 1] - P[i, 1])
    d1z = relax * (T[i, 2] - P[i, 2])
    d2x = relax * (T[j, 0] - P[j, 0])
    d2y = relax * (T[j, 1] - P[j, 1])
    d2z = relax * (T[j, 2] - P[j, 2])
    ok, h, ux, uy, uz = _common_shift(P, pa, pb, a1x, a1y, a1z, a2x, a2y, a2z, d1x, d1y, d1z,
                                      d2x, d2y, d2z)
    reach = max(np.sqrt(d1x * d1x + d1y * d1y + d1z * d1z),
                np.sqrt(d2x * d2x + d2y * d2y + d2z * d2z))
    if not ok or abs(h) > SHIFT_TRUST * reach:
        return _NO_SHIFT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return (0, d1x + h * ux, d1y + h * uy, d1z + h * uz, d2x + h * ux, d2y + h * uy,
            d2z + h * uz)


@njit(cache=True, parallel=True)
def sweep_target_edge(P, T, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                      G, relax, guard, moved, rejected):
    """
    Edge operations toward given targets ``T`` (n, 3), in exact form: the pair move
    of ``sweep_volume_edge`` with ``d_i = relax (T_i - X_i)`` in place of the joint
    Laplacian moves. The common shift ``h u`` removes what the pair would change of
    the volume (the pair's mean move along its area vector) and keeps the rest, so
    any target field (a better filter's output) is followed exactly conserving. An
    operation whose shift is longer than ``SHIFT_TRUST`` times its longer move is
    skipped (the pair's area vectors cancel; the shift would run away).
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            e = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            i = edges[e, 0]
            j = edges[e, 1]
            status, d1x, d1y, d1z, d2x, d2y, d2z = _target_moves(
                P, T, i, j, wings[e, 0], wings[e, 1], vf_off, vf_next, vf_prev, relax)
            if status:  # no shift, or a runaway one: skipped
                continue
            _apply_pair(P, G, i, j, d1x, d1y, d1z, d2x, d2y, d2z, guard, vf_off, vf_next,
                        vf_prev, vf_ref, moved, rejected, t)


@njit(cache=True, parallel=True)
def signed_volume(P, faces, ox, oy, oz):
    """Signed volume of the triangles as cones from (ox, oy, oz)."""
    total = 0.0
    for f in prange(len(faces)):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ax = P[a, 0] - ox
        ay = P[a, 1] - oy
        az = P[a, 2] - oz
        cx, cy, cz = _cross(P[b, 0] - ox, P[b, 1] - oy, P[b, 2] - oz,
                            P[c, 0] - ox, P[c, 1] - oy, P[c, 2] - oz)
        total += ax * cx + ay * cy + az * cz
    return total / 6.0


@njit(cache=True, parallel=True)
def mean_edge_length(P, edges):
    total = 0.0
    for e in prange(len(edges)):
        a = edges[e, 0]
        b = edges[e, 1]
        dx = P[a, 0] - P[b, 0]
        dy = P[a, 1] - P[b, 1]
        dz = P[a, 2] - P[b, 2]
        total += np.sqrt(dx * dx + dy * dy + dz * dz)
    return total / max(len(edges), 1)


@njit(cache=True)
def _unit_normal(P, faces, f):
    a = faces[f, 0]
    b = faces[f, 1]
    c = faces[f, 2]
    nx, ny, nz = _cross(P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2],
                        P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2])
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if ln > 0.0:
        return nx / ln, ny / ln, nz / ln
    return nx, ny, nz


@njit(cache=True, parallel=True)
def mean_dihedral(P, faces, f0, f1):
    """
    Mean angle in degrees between the normals of the face pairs ``(f0[k], f1[k])``
    (the two faces of every interior manifold edge); 0 for no pairs.
    """
    total = 0.0
    for k in prange(len(f0)):
        ax, ay, az = _unit_normal(P, faces, f0[k])
        bx, by, bz = _unit_normal(P, faces, f1[k])
        cos = min(max(ax * bx + ay * by + az * bz, -1.0), 1.0)
        total += np.arccos(cos)
    return np.degrees(total / len(f0)) if len(f0) else 0.0
