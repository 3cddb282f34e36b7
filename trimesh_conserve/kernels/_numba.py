"""
numba kernels. Every sweep kernel (and the set-up helpers ``slot_references``,
``mean_edge_length``, ``curve_signed_areas``) has a twin of the same name and signature
in ``_numpy.py``; the sweep kernels run the batches of a
:class:`~trimesh_conserve.schedule.Schedule` one after another and the operations of a
batch in parallel (``prange``). The table builder and the greedy colourings have their
numpy counterparts in ``tables.py`` and ``schedule.py``.

Arguments shared by the sweep kernels
-------------------------------------
P : (n, d) float64
  Positions, updated in place.
order, offsets : int64
  Operations sorted by batch; batch ``j`` is ``order[offsets[j]:offsets[j + 1]]``.
relax : float
  Under-relaxation factor in (0, 1].
guard : bool
  Reject a move that would flip or collapse a well-oriented incident face (surfaces;
  ``vf_ref`` holds the reference orientation of every vertex-face slot) or make a
  moved segment cross a neighbouring one (curves).
moved : (len(order),) float64
  Output: length of the applied move of each operation (0 when skipped).
rejected : (len(order),) int8
  Output: 1 where the guard rejected the move.
"""

import numpy as np
from numba import njit, prange

_TINY = 1e-13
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
def _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j, nix, niy, niz, njx, njy, njz):
    """
    True if moving vertex i to (nix, niy, niz), and vertex j (or -1) to
    (njx, njy, njz), would flip or collapse the face of vertex-face slot s.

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
        bx = njx
        by = njy
        bz = njz
    if c == j:
        cx = njx
        cy = njy
        cz = njz
    mx, my, mz = _cross(bx - nix, by - niy, bz - niz, cx - nix, cy - niy, cz - niz)
    return mx * ox + my * oy + mz * oz <= 0.0 or mx * rx + my * ry + mz * rz <= 0.0


@njit(cache=True)
def _faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j, nix, niy, niz, njx, njy, njz):
    """True if the move of i (and j) would flip or collapse any face around i."""
    for s in range(vf_off[i], vf_off[i + 1]):
        if _slot_flips(P, i, s, vf_next, vf_prev, vf_ref, j, nix, niy, niz, njx, njy, njz):
            return True
    return False


@njit(cache=True)
def _move_pair(P, i, j, n1x, n1y, n1z, n2x, n2y, n2z, shared, ia, ib, ja, jb, guard,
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
                                          n1x, n1y, n1z, n2x, n2y, n2z):
                    return False
            for s in (ja, jb):
                if s >= 0 and _slot_flips(P, j, s, vf_next, vf_prev, vf_ref, i,
                                          n2x, n2y, n2z, n1x, n1y, n1z):
                    return False
        elif (_faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref, j,
                          n1x, n1y, n1z, n2x, n2y, n2z)
              or _faces_flip(P, j, vf_off, vf_next, vf_prev, vf_ref, i,
                             n2x, n2y, n2z, n1x, n1y, n1z)):
            return False
    P[i, 0] = n1x
    P[i, 1] = n1y
    P[i, 2] = n1z
    P[j, 0] = n2x
    P[j, 1] = n2y
    P[j, 2] = n2z
    return True


@njit(cache=True, parallel=True)
def sweep_volume_node(P, order, offsets, vf_off, vf_next, vf_prev, vf_ref, cn0, cn1, relax,
                      weighted, guard, moved, rejected):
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
            if guard:
                ax, ay, az, sx, sy, sz, r2, _, _ = _area_ring_radius(
                    P, i, vf_off, vf_next, vf_prev, vf_ref, -1)
            else:
                ax, ay, az, sx, sy, sz = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
                r2 = np.inf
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
            nx = xi0 + dx
            ny = xi1 + dy
            nz = xi2 + dz
            safe = dx * dx + dy * dy + dz * dz < _SAFE * r2
            if guard and not safe and _faces_flip(P, i, vf_off, vf_next, vf_prev, vf_ref,
                                                  -1, nx, ny, nz, 0.0, 0.0, 0.0):
                rejected[t] = 1
                continue
            P[i, 0] = nx
            P[i, 1] = ny
            P[i, 2] = nz
            moved[t] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, parallel=True)
def sweep_volume_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                      relax, weighted, guard, moved, rejected):
    """
    Edge volume-conserving relaxation (thesis Alg 5, exact form of DESIGN.md).

    For edge e = (edges[e, 0], edges[e, 1]) with wings[e, 0] (opposite in the face
    holding edges[e, 0] -> edges[e, 1]) and wings[e, 1].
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
            n1 = vf_off[i + 1] - vf_off[i]
            n2 = vf_off[j + 1] - vf_off[j]
            ia = ib = ja = jb = -1
            if guard:
                a1x, a1y, a1z, s1x, s1y, s1z, r1, ia, ib = _area_ring_radius(
                    P, i, vf_off, vf_next, vf_prev, vf_ref, j)
                a2x, a2y, a2z, s2x, s2y, s2z, r2, ja, jb = _area_ring_radius(
                    P, j, vf_off, vf_next, vf_prev, vf_ref, i)
            else:  # vf_ref is a placeholder then: do not read it
                a1x, a1y, a1z, s1x, s1y, s1z = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
                a2x, a2y, a2z, s2x, s2y, s2z = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
                r1 = np.inf
                r2 = np.inf
            if weighted:  # inverse-edge-length weights
                w1, s1x, s1y, s1z, w = _weighted_ring(P, i, vf_off, vf_next, j)
                w2, s2x, s2y, s2z, _ = _weighted_ring(P, j, vf_off, vf_next, i)
            else:  # umbrella: unit weights, sums of the other neighbours
                w1 = float(n1)
                w2 = float(n2)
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
            pa = wings[e, 0]
            pb = wings[e, 1]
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
            if norm_a <= _TINY * scale or norm_a == 0.0:
                continue
            wx, wy, wz = _cross(vx, vy, vz, d1x, d1y, d1z)
            h = -(d1x * a1x + d1y * a1y + d1z * a1z
                  + d2x * a2x + d2y * a2y + d2z * a2z
                  + d2x * wx + d2y * wy + d2z * wz) / norm_a
            ux = Ax / norm_a
            uy = Ay / norm_a
            uz = Az / norm_a
            d1x += h * ux
            d1y += h * uy
            d1z += h * uz
            d2x += h * ux
            d2y += h * uy
            d2z += h * uz
            n1x = P[i, 0] + d1x
            n1y = P[i, 1] + d1y
            n1z = P[i, 2] + d1z
            n2x = P[j, 0] + d2x
            n2y = P[j, 1] + d2y
            n2z = P[j, 2] + d2z
            # moves inside both safe radii need only the two shared faces checked
            shared = (d1x * d1x + d1y * d1y + d1z * d1z < _SAFE * r1
                      and d2x * d2x + d2y * d2y + d2z * d2z < _SAFE * r2)
            if not _move_pair(P, i, j, n1x, n1y, n1z, n2x, n2y, n2z, shared, ia, ib, ja, jb,
                              guard, vf_off, vf_next, vf_prev, vf_ref):
                rejected[t] = 1
                continue
            moved[t] = max(np.sqrt(d1x * d1x + d1y * d1y + d1z * d1z),
                           np.sqrt(d2x * d2x + d2y * d2y + d2z * d2z))


@njit(cache=True, parallel=True)
def sweep_tsur_edge(P, order, offsets, edges, wings, vf_off, vf_next, vf_prev, vf_ref,
                    relax, guard, moved, rejected):
    """
    TSUR undulation removal on edges (thesis section 5.3, exact form of DESIGN.md).

    Both end points get the same height along n = normalised(n1 + n2) above their
    projections onto the plane through the edge midpoint; the common height is the
    one that keeps the volume, which is linear in it.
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
            ia = ib = ja = jb = -1
            if guard:
                a1x, a1y, a1z, _, _, _, r1, ia, ib = _area_ring_radius(
                    P, i, vf_off, vf_next, vf_prev, vf_ref, j)
                a2x, a2y, a2z, _, _, _, r2, ja, jb = _area_ring_radius(
                    P, j, vf_off, vf_next, vf_prev, vf_ref, i)
            else:  # vf_ref is a placeholder then: do not read it
                a1x, a1y, a1z, _, _, _ = _area_and_ring(P, i, vf_off, vf_next, vf_prev)
                a2x, a2y, a2z, _, _, _ = _area_and_ring(P, j, vf_off, vf_next, vf_prev)
                r1 = np.inf
                r2 = np.inf
            l1 = np.sqrt(a1x * a1x + a1y * a1y + a1z * a1z)
            l2 = np.sqrt(a2x * a2x + a2y * a2y + a2z * a2z)
            if l1 == 0.0 or l2 == 0.0:
                continue
            # thesis eq. 5.2: the star normal equals the area vector direction
            nx = a1x / l1 + a2x / l2
            ny = a1y / l1 + a2y / l2
            nz = a1z / l1 + a2z / l2
            ln = np.sqrt(nx * nx + ny * ny + nz * nz)
            if ln <= _TINY:
                continue
            nx /= ln
            ny /= ln
            nz /= ln
            # heights above the midpoint plane
            hx = 0.5 * (P[i, 0] - P[j, 0])
            hy = 0.5 * (P[i, 1] - P[j, 1])
            hz = 0.5 * (P[i, 2] - P[j, 2])
            h1 = hx * nx + hy * ny + hz * nz
            h2 = -h1
            g1 = nx * a1x + ny * a1y + nz * a1z
            g2 = nx * a2x + ny * a2y + nz * a2z
            den = g1 + g2
            if abs(den) <= _TINY * (l1 + l2):
                continue
            h = (h1 * g1 + h2 * g2) / den
            s1 = relax * (h - h1)
            s2 = relax * (h - h2)
            n1x = P[i, 0] + s1 * nx
            n1y = P[i, 1] + s1 * ny
            n1z = P[i, 2] + s1 * nz
            n2x = P[j, 0] + s2 * nx
            n2y = P[j, 1] + s2 * ny
            n2z = P[j, 2] + s2 * nz
            shared = s1 * s1 < _SAFE * r1 and s2 * s2 < _SAFE * r2
            if not _move_pair(P, i, j, n1x, n1y, n1z, n2x, n2y, n2z, shared, ia, ib, ja, jb,
                              guard, vf_off, vf_next, vf_prev, vf_ref):
                rejected[t] = 1
                continue
            moved[t] = max(abs(s1), abs(s2))


@njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _cross_segments(p1x, p1y, p2x, p2y, p3x, p3y, p4x, p4y):
    """True if the segments p1p2 and p3p4 cross properly."""
    d1 = _orient(p3x, p3y, p4x, p4y, p1x, p1y)
    d2 = _orient(p3x, p3y, p4x, p4y, p2x, p2y)
    d3 = _orient(p1x, p1y, p2x, p2y, p3x, p3y)
    d4 = _orient(p1x, p1y, p2x, p2y, p4x, p4y)
    return d1 * d2 < 0.0 and d3 * d4 < 0.0


@njit(cache=True, parallel=True)
def sweep_area_node(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    """Single-node area-conserving relaxation of curve points (thesis Alg 2)."""
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            k = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            p = prev[k]
            q = nxt[k]
            x0 = P[p, 0]
            y0 = P[p, 1]
            x2 = P[q, 0]
            y2 = P[q, 1]
            cx = x2 - x0
            cy = y2 - y0
            ll = cx * cx + cy * cy
            if ll == 0.0:
                continue
            # (X2 - X0)^perp . (X1 - X0) = 2 A, thesis Alg 2
            px = -cy
            py = cx
            a2 = px * (P[k, 0] - x0) + py * (P[k, 1] - y0)
            tx = 0.5 * (x0 + x2) + a2 / ll * px
            ty = 0.5 * (y0 + y2) + a2 / ll * py
            dx = relax * (tx - P[k, 0])
            dy = relax * (ty - P[k, 1])
            nx = P[k, 0] + dx
            ny = P[k, 1] + dy
            if guard:
                pp = prev[p]
                qq = nxt[q]
                bad = False
                if pp >= 0 and pp != q:
                    bad = _cross_segments(nx, ny, x2, y2, P[pp, 0], P[pp, 1], x0, y0)
                if not bad and qq >= 0 and qq != p:
                    bad = _cross_segments(x0, y0, nx, ny, x2, y2, P[qq, 0], P[qq, 1])
                if bad:
                    rejected[t] = 1
                    continue
            P[k, 0] = nx
            P[k, 1] = ny
            moved[t] = np.sqrt(dx * dx + dy * dy)


@njit(cache=True, parallel=True)
def sweep_area_edge(P, order, offsets, prev, nxt, relax, guard, moved, rejected):
    """
    Edge area-conserving relaxation of curve points (thesis Alg 3 = TSUR 2-D, Alg 6).

    Window (X0, X1, X2, X3) with X1 = point k: X1 and X2 go to 1/3 and 2/3 along
    X0X3 at the common height that keeps the signed area of X0 X1 X2 X3; with
    ``relax`` < 1 they go part of the way and a common shift along the normal of
    X0X3 (the area is linear in it) restores the area.
    """
    for bt in range(len(offsets) - 1):
        lo = offsets[bt]
        hi = offsets[bt + 1]
        for t in prange(lo, hi):
            k = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            k2 = nxt[k]
            p = prev[k]
            q = nxt[k2]
            x0 = P[p, 0]
            y0 = P[p, 1]
            x3 = P[q, 0] - x0
            y3 = P[q, 1] - y0
            x1 = P[k, 0] - x0
            y1 = P[k, 1] - y0
            x2 = P[k2, 0] - x0
            y2 = P[k2, 1] - y0
            ll = np.sqrt(x3 * x3 + y3 * y3)
            if ll == 0.0:
                continue
            nx = -y3 / ll
            ny = x3 / ll
            # twice the signed area of X0 X1 X2 X3
            d0 = (x1 * y2 - y1 * x2) + (x2 * y3 - y2 * x3)
            h = -0.75 * d0 / ll  # thesis Alg 3: h = 3 A / (2 l)
            t1x = x3 / 3.0 + h * nx
            t1y = y3 / 3.0 + h * ny
            t2x = 2.0 * x3 / 3.0 + h * nx
            t2y = 2.0 * y3 / 3.0 + h * ny
            q1x = x1 + relax * (t1x - x1)
            q1y = y1 + relax * (t1y - y1)
            q2x = x2 + relax * (t2x - x2)
            q2y = y2 + relax * (t2y - y2)
            # common normal shift c restoring the area exactly (linear in c)
            dq = (q1x * q2y - q1y * q2x) + (q2x * y3 - q2y * x3)
            slope = (q1x - q2x - x3) * ny - (q1y - q2y - y3) * nx
            if abs(slope) <= _TINY * ll:
                continue
            c = (d0 - dq) / slope
            q1x += c * nx
            q1y += c * ny
            q2x += c * nx
            q2y += c * ny
            if guard:
                pp = prev[p]
                qq = nxt[q]
                bad = _cross_segments(0.0, 0.0, q1x, q1y, q2x, q2y, x3, y3)
                if not bad and pp >= 0 and pp != q:
                    ax = P[pp, 0] - x0
                    ay = P[pp, 1] - y0
                    bad = (_cross_segments(q1x, q1y, q2x, q2y, ax, ay, 0.0, 0.0)
                           or _cross_segments(q2x, q2y, x3, y3, ax, ay, 0.0, 0.0))
                if not bad and qq >= 0 and qq != p:
                    bx = P[qq, 0] - x0
                    by = P[qq, 1] - y0
                    bad = (_cross_segments(0.0, 0.0, q1x, q1y, x3, y3, bx, by)
                           or _cross_segments(q1x, q1y, q2x, q2y, x3, y3, bx, by))
                if bad:
                    rejected[t] = 1
                    continue
            dx1 = x0 + q1x - P[k, 0]
            dy1 = y0 + q1y - P[k, 1]
            dx2 = x0 + q2x - P[k2, 0]
            dy2 = y0 + q2y - P[k2, 1]
            P[k, 0] = x0 + q1x
            P[k, 1] = y0 + q1y
            P[k2, 0] = x0 + q2x
            P[k2, 1] = y0 + q2y
            moved[t] = max(np.sqrt(dx1 * dx1 + dy1 * dy1), np.sqrt(dx2 * dx2 + dy2 * dy2))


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


# ----------------------------------------------------------------- schedules

@njit(cache=True)
def greedy_color_nodes(order, active, vv_off, vv_idx):
    """
    Greedy colouring of vertices, visited in ``order``: each takes the smallest colour
    that no already coloured neighbour has. Equals Jones-Plassmann with the mex rule
    when ``order`` is by decreasing priority.
    """
    n = len(vv_off) - 1
    colors = np.full(n, -1, dtype=np.int64)
    maxdeg = 0
    for i in range(n):
        maxdeg = max(maxdeg, vv_off[i + 1] - vv_off[i])
    stamp = np.full(maxdeg + 2, -1, dtype=np.int64)
    for v in order:
        if not active[v]:
            continue
        for s in range(vv_off[v], vv_off[v + 1]):
            c = colors[vv_idx[s]]
            if c >= 0 and c < len(stamp):
                stamp[c] = v
        c = 0
        while stamp[c] == v:
            c += 1
        colors[v] = c
    return colors


@njit(cache=True)
def greedy_color_edges(order, active, E0, E1, vv_off, vv_idx, words):
    """
    Greedy colouring of edges, visited in ``order``: an edge conflicts with every
    edge that has an end point equal or adjacent to one of its end points. Each
    vertex keeps a mask (``words`` 64-bit words) of the colours of its edges.
    """
    m = len(E0)
    n = len(vv_off) - 1
    colors = np.full(m, -1, dtype=np.int64)
    vmask = np.zeros((n, words), dtype=np.uint64)
    forb = np.zeros(words, dtype=np.uint64)
    full = np.uint64(0xFFFFFFFFFFFFFFFF)
    one = np.uint64(1)
    for e in order:
        if not active[e]:
            continue
        forb[:] = 0
        for end in range(2):
            a = E0[e] if end == 0 else E1[e]
            for w in range(words):
                forb[w] |= vmask[a, w]
            for k in range(vv_off[a], vv_off[a + 1]):
                v = vv_idx[k]
                for w in range(words):
                    forb[w] |= vmask[v, w]
        c = -1
        for w in range(words):
            if forb[w] != full:
                x = ~forb[w]
                b = 0
                while (x >> np.uint64(b)) & one == 0:
                    b += 1
                c = 64 * w + b
                break
        colors[e] = c
        bit = one << np.uint64(c % 64)
        vmask[E0[e], c // 64] |= bit
        vmask[E1[e], c // 64] |= bit
    return colors


# ----------------------------------------------------------------- set-up helpers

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
def _sorted_unique(buf, k):
    """Sort buf[:k] in place (insertion sort, short lists) and return the unique count."""
    for a in range(1, k):
        x = buf[a]
        b = a - 1
        while b >= 0 and buf[b] > x:
            buf[b + 1] = buf[b]
            b -= 1
        buf[b + 1] = x
    u = 0
    for a in range(k):
        if a == 0 or buf[a] != buf[u - 1]:
            buf[u] = buf[a]
            u += 1
    return u


@njit(cache=True)
def _find(arr, lo, hi, x):
    """Index of x in the sorted arr[lo:hi] (binary search), -1 if absent."""
    while lo < hi:
        mid = (lo + hi) // 2
        if arr[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def build_surface_tables(faces, n):
    """
    The arrays of a SurfaceTable in one compiled pass (counting sorts and per-vertex
    lists), equal to the numpy construction. ``status`` is 0 when the surface is a
    consistently wound manifold, 1 when an edge has more than two faces, 2 when two
    faces traverse an edge in the same direction.
    """
    m = faces.shape[0]
    it = faces.dtype
    vf_off = np.zeros(n + 1, dtype=it)
    for f in range(m):
        for k in range(3):
            vf_off[faces[f, k] + 1] += 1
    for i in range(n):
        vf_off[i + 1] += vf_off[i]
    pos = vf_off[:-1].copy()
    vf_faces = np.zeros(3 * m, dtype=it)
    vf_next = np.zeros(3 * m, dtype=it)
    vf_prev = np.zeros(3 * m, dtype=it)
    for f in range(m):
        for k in range(3):
            v = faces[f, k]
            s = pos[v]
            pos[v] += 1
            vf_faces[s] = f
            vf_next[s] = faces[f, (k + 1) % 3]
            vf_prev[s] = faces[f, (k + 2) % 3]
    maxslots = 0
    for i in range(n):
        maxslots = max(maxslots, vf_off[i + 1] - vf_off[i])
    buf = np.zeros(2 * maxslots + 1, dtype=it)
    vv_off = np.zeros(n + 1, dtype=it)
    for i in range(n):
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            buf[k] = vf_next[s]
            buf[k + 1] = vf_prev[s]
            k += 2
        vv_off[i + 1] = vv_off[i] + _sorted_unique(buf, k)
    vv_idx = np.zeros(vv_off[n], dtype=it)
    for i in range(n):
        k = 0
        for s in range(vf_off[i], vf_off[i + 1]):
            buf[k] = vf_next[s]
            buf[k + 1] = vf_prev[s]
            k += 2
        u = _sorted_unique(buf, k)
        for a in range(u):
            vv_idx[vv_off[i] + a] = buf[a]
    n_edges = vv_off[n] // 2
    edges = np.zeros((n_edges, 2), dtype=it)
    vv_edge = np.full(vv_off[n], -1, dtype=it)
    e = 0
    for i in range(n):
        for s in range(vv_off[i], vv_off[i + 1]):
            j = vv_idx[s]
            if j > i:
                edges[e, 0] = i
                edges[e, 1] = j
                vv_edge[s] = e
                e += 1
    for i in range(n):
        for s in range(vv_off[i], vv_off[i + 1]):
            j = vv_idx[s]
            if j < i:
                vv_edge[s] = vv_edge[_find(vv_idx, vv_off[j], vv_off[j + 1], i)]
    halfedge_edge = np.zeros(3 * m, dtype=it)
    count = np.zeros(n_edges, dtype=np.int64)
    forward = np.zeros(n_edges, dtype=np.int64)
    first = np.full(n_edges, -1, dtype=np.int64)
    twin = np.full(3 * m, -1, dtype=it)
    wings = np.full((n_edges, 2), -1, dtype=it)
    edge_faces = np.full((n_edges, 2), -1, dtype=it)
    for f in range(m):
        for k in range(3):
            a = faces[f, k]
            b = faces[f, (k + 1) % 3]
            h = 3 * f + k
            eid = vv_edge[_find(vv_idx, vv_off[a], vv_off[a + 1], b)]
            halfedge_edge[h] = eid
            count[eid] += 1
            slot = 0 if a < b else 1
            forward[eid] += 1 - slot
            wings[eid, slot] = faces[f, (k + 2) % 3]
            edge_faces[eid, slot] = f
            if first[eid] < 0:
                first[eid] = h
            else:
                twin[h] = first[eid]
                twin[first[eid]] = h
    status = 0
    for eid in range(n_edges):
        if count[eid] > 2:
            status = 1
            wings[eid, 0] = -1
            wings[eid, 1] = -1
            edge_faces[eid, 0] = -1
            edge_faces[eid, 1] = -1
        elif count[eid] == 2 and forward[eid] != 1 and status == 0:
            status = 2
    if status == 1:
        # twins only on manifold edges
        for h in range(3 * m):
            if count[halfedge_edge[h]] > 2:
                twin[h] = -1
    return (status, vf_off, vf_faces, vf_next, vf_prev, vv_off, vv_idx, edges,
            halfedge_edge, twin, wings, edge_faces, count)


@njit(cache=True, parallel=True)
def curve_signed_areas(P, offsets):
    """Shoelace signed area of every curve, closed back to its first point."""
    nc = len(offsets) - 1
    out = np.zeros(nc)
    for c in prange(nc):
        lo = offsets[c]
        hi = offsets[c + 1]
        ox = P[lo, 0]
        oy = P[lo, 1]
        total = 0.0
        for k in range(lo, hi):
            m = k + 1 if k + 1 < hi else lo
            ax = P[k, 0] - ox
            ay = P[k, 1] - oy
            bx = P[m, 0] - ox
            by = P[m, 1] - oy
            total += ax * by - ay * bx
        out[c] = 0.5 * total
    return out
