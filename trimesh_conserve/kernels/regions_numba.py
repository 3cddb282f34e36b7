"""
Compiled sweeps of the multi-region smoothers (:mod:`trimesh_conserve.smoothers.regions`),
one operation per thread within a batch; the numpy twin is ``regions_numpy.py``. The
constraint rows and their solves are in ``rows_numba.py``: both twins take the same
batches and solve the same small systems the same way, so they agree to round-off.

Labels are indices ``0 .. L - 1`` of the real regions and ``L`` for ``outside``
(``ridx[f] = (front, back)``); ``vr_off, vr_lab`` list every vertex's real regions
in increasing order. Every function writes ``moved``, ``rejected`` and ``skipped``
per operation.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _allowed, _area, _area_and_ring, _cross, _move_pair
from .rows_numba import _ROWS, _edge_terms, _orthonormalise, _vertex_rows
from .surface_numba import _NO_SHIFT, _joint_moves, _target_moves, _tsur_lift, _weighted_ring
from .tolerances import EXACT_RTOL, KMAX, RESIDUAL_RTOL, ROUNDOFF, SHIFT_TRUST, TINY

__all__ = ["region_node_sweep", "region_edge_sweep", "region_tsur_sweep",
           "region_laplacian_sweep", "region_laplacian_pass"]

@njit(cache=True, inline="always")
def _ring(P, v, vv_off, vv_idx, weighted, skip):
    """Total weight, weighted sums without ``skip``, and the weight of ``skip``: the
    inverse-edge-length ring of the surface kernels, or unit weights. Inlined, as is
    ``_targets``: called out of line, the Jacobi passes of the targets took 3x longer
    (20 passes at 128³: 296 against 98 ms)."""
    if weighted:
        return _weighted_ring(P, v, vv_off, vv_idx, skip)
    sx = sy = sz = wskip = 0.0
    for s in range(vv_off[v], vv_off[v + 1]):
        u = vv_idx[s]
        if u == skip:
            wskip = 1.0
        else:
            sx += P[u, 0]
            sy += P[u, 1]
            sz += P[u, 2]
    return float(vv_off[v + 1] - vv_off[v]), sx, sy, sz, wskip


@njit(cache=True, inline="always")
def _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted):
    if rank[v] == 2:
        a, b = line_nb[v, 0], line_nb[v, 1]
        return (0.5 * (P[a, 0] + P[b, 0]), 0.5 * (P[a, 1] + P[b, 1]),
                0.5 * (P[a, 2] + P[b, 2]))
    total, sx, sy, sz, _ = _ring(P, v, vv_off, vv_idx, weighted, -1)
    total = max(total, 1e-300)
    return sx / total, sy / total, sz / total


@njit(cache=True, inline="always")
def _take_node(P, G, t, v, dx, dy, dz, dn, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx,
               guard, moved, rejected, skipped):
    """Move v by d (of length dn) unless it is not finite (skipped) or the guard
    refuses (rejected); record the operation t."""
    if not np.isfinite(dx + dy + dz):
        skipped[t] = 1
        return
    nx, ny, nz = P[v, 0] + dx, P[v, 1] + dy, P[v, 2] + dz
    if guard and not _allowed(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, v, nx,
                              ny, nz, -1, nx, ny, nz):
        rejected[t] = 1
        return
    P[v, 0], P[v, 1], P[v, 2] = nx, ny, nz
    moved[t] = dn


@njit(cache=True, inline="always")
def _sheet_node_op(P, G, t, v, vf_off, vf_faces, vv_off, vv_idx, box, s_next, s_prev, codes,
                   slot_ref, relax, weighted, guard, moved, rejected, skipped):
    """The node operation of a sheet vertex (one constraint, ``N_A`` from its turned
    slots): the single-surface node move, checked as every other."""
    ax, ay, az, sx, sy, sz = _area_and_ring(P, v, vf_off, s_next, s_prev)
    aa = ax * ax + ay * ay + az * az
    if not aa > 0.0:
        skipped[t] = 1
        return
    if weighted:
        deg, sx, sy, sz, _ = _weighted_ring(P, v, vf_off, s_next, -1)
    else:
        deg = float(vf_off[v + 1] - vf_off[v])
    dx = relax * (sx / deg - P[v, 0])
    dy = relax * (sy / deg - P[v, 1])
    dz = relax * (sz / deg - P[v, 2])
    sn = np.sqrt(dx * dx + dy * dy + dz * dz)
    p = (dx * ax + dy * ay + dz * az) / aa
    dx -= p * ax
    dy -= p * ay
    dz -= p * az
    dx = 0.0 if box[v, 0] else dx  # inside a face of the box: in its plane
    dy = 0.0 if box[v, 1] else dy
    dz = 0.0 if box[v, 2] else dz
    dn = np.sqrt(dx * dx + dy * dy + dz * dz)
    if dn <= TINY * sn:
        return
    if abs(dx * ax + dy * ay + dz * az) > (EXACT_RTOL * dn + ROUNDOFF * sn) * np.sqrt(aa):
        skipped[t] = 1
        return
    _take_node(P, G, t, v, dx, dy, dz, dn, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx,
               guard, moved, rejected, skipped)


@njit(cache=True)
def _node_op(P, G, t, v, vf_off, vf_faces, vv_off, vv_idx, box, rank, line_nb,
             slot_ref, vr_off, s_next, s_prev, codes, relax, weighted, rtol, guard, moved,
             rejected, skipped, S):
    """The node operation t of vertex v: a move in the null space of its constraints."""
    q0 = _ROWS - 4
    moved[t] = 0.0
    rejected[t] = 0
    skipped[t] = 0
    count, r = _vertex_rows(P, v, vf_off, s_next, s_prev, codes, box, vr_off, S, rtol)
    # the rank must be the set-up's: what the move keeps is what it was planned for
    if r != rank[v] or r >= 3:
        skipped[t] = 1
        return
    tx, ty, tz = _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted)
    dx = relax * (tx - P[v, 0])
    dy = relax * (ty - P[v, 1])
    dz = relax * (tz - P[v, 2])
    sn = np.sqrt(dx * dx + dy * dy + dz * dz)
    if r == 1:  # the plane orthogonal to the kept row
        p = dx * S[q0, 0] + dy * S[q0, 1] + dz * S[q0, 2]
        dx -= p * S[q0, 0]
        dy -= p * S[q0, 1]
        dz -= p * S[q0, 2]
    elif r == 2:  # the line along the cross product of the kept rows (accurate in every
        k0 = _ROWS - 7  # component, also where the rows are nearly parallel)
        tx, ty, tz = _cross(S[k0, 0], S[k0, 1], S[k0, 2], S[k0 + 1, 0], S[k0 + 1, 1],
                            S[k0 + 1, 2])
        tn = np.sqrt(tx * tx + ty * ty + tz * tz)
        tx, ty, tz = tx / tn, ty / tn, tz / tn
        p = dx * tx + dy * ty + dz * tz
        dx, dy, dz = p * tx, p * ty, p * tz
    dx = 0.0 if box[v, 0] else dx
    dy = 0.0 if box[v, 1] else dy
    dz = 0.0 if box[v, 2] else dz
    # exact for every constraint, whatever the rank cut kept: a row that the move does
    # not keep (a nearly dependent constraint) skips it; allowed is the round-off of
    # the projection of the step s
    dn = np.sqrt(dx * dx + dy * dy + dz * dz)
    if dn <= TINY * sn:
        return  # the target is where the constraints allow no move: nothing to do
    allowed = EXACT_RTOL * dn + ROUNDOFF * sn
    for k in range(count):
        if abs(S[k, 0] * dx + S[k, 1] * dy + S[k, 2] * dz) > allowed:
            skipped[t] = 1
            return
    _take_node(P, G, t, v, dx, dy, dz, dn, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx,
               guard, moved, rejected, skipped)


@njit(cache=True, parallel=True)
def region_node_sweep(P, order, offsets, stages, pieces, faces, ridx, L, vf_off, vf_faces,
                      vv_off, vv_idx, box, rank, line_nb, slot_ref, vr_off, vr_lab, sheet,
                      s_next, s_prev, codes, relax, weighted, rtol, guard, G, moved, rejected,
                      skipped):
    """Node operations: every move in the null space of the vertex's constraints."""
    scratch = np.zeros((pieces.shape[1] - 1, _ROWS, 8))
    for st in range(len(stages) - 1):
        for c in prange(pieces.shape[1] - 1):
            for bt in range(stages[st], stages[st + 1]):
                for t in range(pieces[bt, c], pieces[bt, c + 1]):
                    v = order[t]
                    if sheet[v]:  # one constraint: the single-surface node move
                        moved[t] = 0.0
                        rejected[t] = 0
                        skipped[t] = 0
                        _sheet_node_op(P, G, t, v, vf_off, vf_faces, vv_off, vv_idx, box,
                                       s_next, s_prev, codes, slot_ref, relax, weighted, guard,
                                       moved, rejected, skipped)
                        continue
                    _node_op(P, G, t, v, vf_off, vf_faces, vv_off, vv_idx, box, rank,
                             line_nb, slot_ref, vr_off, s_next, s_prev, codes, relax, weighted,
                             rtol, guard, moved, rejected, skipped, scratch[c])


@njit(cache=True, parallel=True)
def region_laplacian_sweep(P, order, offsets, stages, pieces, vv_off, vv_idx, box, rank,
                           line_nb, lamb, lamb_line, weighted, moved):
    """Laplacian steps (conserving nothing): interface vertices toward the centroid of
    their neighbours by ``lamb`` (weighted by inverse edge lengths when ``weighted``),
    line vertices toward the midpoint of their line neighbours by ``lamb_line``, box
    vertices within their box planes."""
    for st in range(len(stages) - 1):
        for c in prange(pieces.shape[1] - 1):
            for bt in range(stages[st], stages[st + 1]):
                for t in range(pieces[bt, c], pieces[bt, c + 1]):
                    v = order[t]
                    moved[t] = 0.0
                    tx, ty, tz = _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted)
                    w = lamb_line if rank[v] == 2 else lamb
                    dx = 0.0 if box[v, 0] else w * (tx - P[v, 0])
                    dy = 0.0 if box[v, 1] else w * (ty - P[v, 1])
                    dz = 0.0 if box[v, 2] else w * (tz - P[v, 2])
                    if not np.isfinite(dx + dy + dz):
                        continue
                    P[v, 0] += dx
                    P[v, 1] += dy
                    P[v, 2] += dz
                    moved[t] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, parallel=True)
def region_laplacian_pass(P, out, order, vv_off, vv_idx, box, rank, line_nb, lamb, weighted):
    """One Jacobi pass of the region Laplacian from ``P`` into ``out`` at the vertices
    ``order`` (the steps of ``region_laplacian_sweep``, ``lamb`` for every class): all
    at once, in parallel and in memory order; a step that is not finite is not taken."""
    for t in prange(len(order)):
        v = order[t]
        tx, ty, tz = _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted)
        dx = 0.0 if box[v, 0] else lamb * (tx - P[v, 0])
        dy = 0.0 if box[v, 1] else lamb * (ty - P[v, 1])
        dz = 0.0 if box[v, 2] else lamb * (tz - P[v, 2])
        ok = np.isfinite(dx + dy + dz)
        out[v, 0] = P[v, 0] + dx if ok else P[v, 0]
        out[v, 1] = P[v, 1] + dy if ok else P[v, 1]
        out[v, 2] = P[v, 2] + dz if ok else P[v, 2]


@njit(cache=True)
def _edge_move(P, T, i, j, kind, e, L, vf_off, vv_off, vv_idx, box, rank, line_nb, vr_off,
               vr_lab, s_next, s_prev, codes, relax, weighted, rtol, S):
    """The moves d1, d2 of edge e = (i, j): targets (given in ``T`` when it has rows),
    then the least-norm common shift that keeps every region and box plane. Returns
    (ok, d1, d2)."""
    s1x = s1y = s1z = s2x = s2y = s2z = 0.0
    mixed = kind[e] == 2
    if len(T):  # the targets given
        s1x, s1y, s1z = T[i, 0] - P[i, 0], T[i, 1] - P[i, 1], T[i, 2] - P[i, 2]
        s2x, s2y, s2z = T[j, 0] - P[j, 0], T[j, 1] - P[j, 1], T[j, 2] - P[j, 2]
    elif mixed:  # two classes: each end toward its node target (ring or line midpoint)
        tx, ty, tz = _targets(P, i, vv_off, vv_idx, rank, line_nb, False)
        s1x, s1y, s1z = tx - P[i, 0], ty - P[i, 1], tz - P[i, 2]
        tx, ty, tz = _targets(P, j, vv_off, vv_idx, rank, line_nb, False)
        s2x, s2y, s2z = tx - P[j, 0], ty - P[j, 1], tz - P[j, 2]
    elif kind[e] == 1:  # Kuprat Alg 6: 1/3 and 2/3 along x0 x3
        x0 = line_nb[i, 1] if line_nb[i, 0] == j else line_nb[i, 0]
        x3 = line_nb[j, 1] if line_nb[j, 0] == i else line_nb[j, 0]
        s1x = (2.0 * P[x0, 0] + P[x3, 0]) / 3.0 - P[i, 0]
        s1y = (2.0 * P[x0, 1] + P[x3, 1]) / 3.0 - P[i, 1]
        s1z = (2.0 * P[x0, 2] + P[x3, 2]) / 3.0 - P[i, 2]
        s2x = (P[x0, 0] + 2.0 * P[x3, 0]) / 3.0 - P[j, 0]
        s2y = (P[x0, 1] + 2.0 * P[x3, 1]) / 3.0 - P[j, 1]
        s2z = (P[x0, 2] + 2.0 * P[x3, 2]) / 3.0 - P[j, 2]
    else:  # joint Laplacian targets (thesis eq. 4.3-4.4)
        W1, a1, b1, c1, w = _ring(P, i, vv_off, vv_idx, weighted, j)
        W2, a2, b2, c2, _ = _ring(P, j, vv_off, vv_idx, weighted, i)
        den = W1 * W2 - w * w
        if den > TINY * W1 * W2:  # else an almost collapsed edge: no target
            x1x = (W2 * a1 + w * a2) / den
            x1y = (W2 * b1 + w * b2) / den
            x1z = (W2 * c1 + w * c2) / den
            s1x, s1y, s1z = x1x - P[i, 0], x1y - P[i, 1], x1z - P[i, 2]
            s2x = (a2 + w * x1x) / W2 - P[j, 0]
            s2y = (b2 + w * x1y) / W2 - P[j, 1]
            s2z = (c2 + w * x1z) / W2 - P[j, 2]
    s1x = 0.0 if box[i, 0] else relax * s1x
    s1y = 0.0 if box[i, 1] else relax * s1y
    s1z = 0.0 if box[i, 2] else relax * s1z
    s2x = 0.0 if box[j, 0] else relax * s2x
    s2y = 0.0 if box[j, 1] else relax * s2y
    s2z = 0.0 if box[j, 2] else relax * s2z
    ci, cj = _edge_terms(P, i, j, vf_off, s_next, s_prev, codes, vr_off, S)
    dsx, dsy, dsz = s1x - s2x, s1y - s2y, s1z - s2z
    crx, cry, crz = _cross(s1x, s1y, s1z, s2x, s2y, s2z)
    dsn = np.sqrt(dsx * dsx + dsy * dsy + dsz * dsz)
    s1n = np.sqrt(s1x * s1x + s1y * s1y + s1z * s1z)
    s2n = np.sqrt(s2x * s2x + s2y * s2y + s2z * s2z)
    crn = np.sqrt(crx * crx + cry * cry + crz * crz)
    # the rows c . A_R = g_R of the regions of both ends, in label order (a merge of
    # the two sorted lists), into rows R0 .. of S (A in 0-2, g in 3)
    R0 = 2 * KMAX
    q0 = _ROWS - 4
    li, lj = vr_off[i], vr_off[j]
    a = b = 0
    n = 0
    lost = False
    while a < ci or b < cj:
        la = vr_lab[li + a] if a < ci else L + 1
        lb = vr_lab[lj + b] if b < cj else L + 1
        ax = ay = az = g = 0.0
        asum = ysum = 0.0
        ka = kb = -1  # the rows of x1 and x2 in this merged row
        if la <= lb:
            ka = a
            wx, wy, wz = S[a, 3], S[a, 4], S[a, 5]
            ux, uy, uz = _cross(wx, wy, wz, dsx, dsy, dsz)
            ax += S[a, 0] + ux
            ay += S[a, 1] + uy
            az += S[a, 2] + uz
            g -= (s1x * S[a, 0] + s1y * S[a, 1] + s1z * S[a, 2]
                  + crx * wx + cry * wy + crz * wz)
            asum += S[a, 6]
            ysum += S[a, 7]
            a += 1
        if lb <= la:
            kb = KMAX + b
            ax += S[kb, 0]
            ay += S[kb, 1]
            az += S[kb, 2]
            g -= s2x * S[kb, 0] + s2y * S[kb, 1] + s2z * S[kb, 2]
            asum += S[kb, 6]
            b += 1
        # scale-free rows (unit, like the box rows); a row that is round-off of its
        # terms is no constraint, if its g is round-off too
        na = np.sqrt(ax * ax + ay * ay + az * az)
        if na > TINY * (asum + ysum * dsn):
            S[R0 + n, 0] = ax / na
            S[R0 + n, 1] = ay / na
            S[R0 + n, 2] = az / na
            S[R0 + n, 3] = g / na
        else:
            S[R0 + n, 0] = S[R0 + n, 1] = S[R0 + n, 2] = S[R0 + n, 3] = 0.0
            # the sizes of its terms (taken only here: rare)
            n1 = n2 = nw = 0.0
            if ka >= 0:
                n1 = np.sqrt(S[ka, 0] ** 2 + S[ka, 1] ** 2 + S[ka, 2] ** 2)
                nw = np.sqrt(S[ka, 3] ** 2 + S[ka, 4] ** 2 + S[ka, 5] ** 2)
            if kb >= 0:
                n2 = np.sqrt(S[kb, 0] ** 2 + S[kb, 1] ** 2 + S[kb, 2] ** 2)
            if abs(g) > RESIDUAL_RTOL * (s1n * n1 + s2n * n2 + crn * nw):
                lost = True
        n += 1
    for end in range(2):
        v = i if end == 0 else j
        for c in range(3):
            if box[v, c]:
                S[R0 + n, 0] = 1.0 if c == 0 else 0.0
                S[R0 + n, 1] = 1.0 if c == 1 else 0.0
                S[R0 + n, 2] = 1.0 if c == 2 else 0.0
                S[R0 + n, 3] = 0.0
                n += 1
    r = 0
    k0 = _ROWS - 7
    for m in range(R0, R0 + n):
        before = r
        r = _orthonormalise(S, q0, r, S[m, 0], S[m, 1], S[m, 2], S[m, 3], rtol)
        if r > before and before < 3:  # keep the row itself too
            for c in range(4):
                S[k0 + before, c] = S[m, c]
    cx = cy = cz = 0.0
    if r == 3 and mixed:  # with a junction, the unique shift:
        # c = sum_k g_k (a_k+1 x a_k+2) / det
        det = 0.0
        for k in range(3):
            a, b = k0 + (k + 1) % 3, k0 + (k + 2) % 3
            ux, uy, uz = _cross(S[a, 0], S[a, 1], S[a, 2], S[b, 0], S[b, 1], S[b, 2])
            cx += S[k0 + k, 3] * ux
            cy += S[k0 + k, 3] * uy
            cz += S[k0 + k, 3] * uz
            if k == 0:
                det = S[k0, 0] * ux + S[k0, 1] * uy + S[k0, 2] * uz
        cx, cy, cz = cx / det, cy / det, cz / det
    elif r == 1:
        cx, cy, cz = S[k0, 3] * S[k0, 0], S[k0, 3] * S[k0, 1], S[k0, 3] * S[k0, 2]
    elif r == 2:
        # the least-norm solution of a . c = ga, b . c = gb by cross products:
        # c = (ga b x t + gb t x a) / |t|^2, t = a x b (accurate in every component)
        ax, ay, az, ga = S[k0, 0], S[k0, 1], S[k0, 2], S[k0, 3]
        bx, by, bz, gb = S[k0 + 1, 0], S[k0 + 1, 1], S[k0 + 1, 2], S[k0 + 1, 3]
        tx, ty, tz = _cross(ax, ay, az, bx, by, bz)
        t2 = tx * tx + ty * ty + tz * tz
        ux, uy, uz = _cross(bx, by, bz, tx, ty, tz)
        wx, wy, wz = _cross(tx, ty, tz, ax, ay, az)
        cx = (ga * ux + gb * wx) / t2
        cy = (ga * uy + gb * wy) / t2
        cz = (ga * uz + gb * wz) / t2
    resid = gmax = cmax = 0.0
    for m in range(R0, R0 + n):
        res = S[m, 0] * cx + S[m, 1] * cy + S[m, 2] * cz - S[m, 3]
        resid = max(resid, abs(res))
        gmax = max(gmax, abs(S[m, 3]))
        cmax = max(cmax, S[m, 0] ** 2 + S[m, 1] ** 2 + S[m, 2] ** 2)
    cmax = np.sqrt(cmax)
    # the size of the constraints' terms (g_R may cancel to round-off)
    size = s1n + s2n + np.sqrt(cx * cx + cy * cy + cz * cz)
    scale = gmax + cmax * size
    d1x = 0.0 if box[i, 0] else s1x + cx
    d1y = 0.0 if box[i, 1] else s1y + cy
    d1z = 0.0 if box[i, 2] else s1z + cz
    d2x = 0.0 if box[j, 0] else s2x + cx
    d2y = 0.0 if box[j, 1] else s2y + cy
    d2z = 0.0 if box[j, 2] else s2z + cz
    ok = not (lost or r > (3 if mixed else 2)
              or resid > RESIDUAL_RTOL * max(scale, 1e-300))
    # a pair of two classes, or any pair toward given targets, is taken only when its
    # shift (unique with a junction) is not much longer than its moves (SHIFT_TRUST)
    ok = ok and not ((mixed or len(T) > 0) and np.sqrt(cx * cx + cy * cy + cz * cz)
                     > SHIFT_TRUST * max(s1n, s2n))
    ok = ok and np.isfinite(d1x + d1y + d1z + d2x + d2y + d2z)
    return ok, d1x, d1y, d1z, d2x, d2y, d2z


@njit(cache=True, parallel=True)
def region_edge_sweep(P, T, order, offsets, stages, pieces, edges, kind, faces, ridx, L,
                      vf_off, vf_faces, vv_off, vv_idx, box, rank, line_nb, slot_ref, vr_off,
                      vr_lab, sheet_edges, wings, s_next, s_prev, codes, relax, weighted, rtol,
                      guard, G, moved, rejected, skipped):
    """Pair operations on interface, triple-line and two-class edges (``kind`` 0, 1, 2
    per edge), every region exact; toward the targets ``T`` (n, 3) when it has rows,
    else toward each class's own."""
    scratch = np.zeros((pieces.shape[1] - 1, _ROWS, 8))
    given = len(T) > 0
    for st in range(len(stages) - 1):
        for c in prange(pieces.shape[1] - 1):
            for bt in range(stages[st], stages[st + 1]):
                for t in range(pieces[bt, c], pieces[bt, c + 1]):
                    e = order[t]
                    moved[t] = 0.0
                    rejected[t] = 0
                    skipped[t] = 0
                    i, j = edges[e, 0], edges[e, 1]
                    if sheet_edges[e]:  # one constraint: the single-surface pair move
                        if given:
                            status, d1x, d1y, d1z, d2x, d2y, d2z = _target_moves(
                                P, T, i, j, wings[e, 0], wings[e, 1], vf_off, s_next, s_prev,
                                relax)
                        else:
                            status, d1x, d1y, d1z, d2x, d2y, d2z = _joint_moves(
                                P, i, j, wings[e, 0], wings[e, 1], vf_off, s_next, s_prev,
                                relax, weighted)
                        if status == _NO_SHIFT:
                            skipped[t] = 1
                        elif status == 0:
                            # inside a face of the box: in its plane (the shift is round-off)
                            d1x, d2x = (0.0, 0.0) if box[i, 0] else (d1x, d2x)
                            d1y, d2y = (0.0, 0.0) if box[i, 1] else (d1y, d2y)
                            d1z, d2z = (0.0, 0.0) if box[i, 2] else (d1z, d2z)
                            _move_pair(P, G, vf_off, s_next, s_prev, slot_ref, vv_off,
                                       vv_idx, guard, i, j, d1x, d1y, d1z, d2x, d2y, d2z, t,
                                       moved, rejected)
                        continue
                    if vr_off[i + 1] - vr_off[i] > KMAX or vr_off[j + 1] - vr_off[j] > KMAX:
                        skipped[t] = 1
                        continue
                    ok, d1x, d1y, d1z, d2x, d2y, d2z = _edge_move(
                        P, T, i, j, kind, e, L, vf_off, vv_off, vv_idx, box, rank, line_nb,
                        vr_off, vr_lab, s_next, s_prev, codes, relax, weighted, rtol, scratch[c])
                    if not ok:
                        skipped[t] = 1
                        continue
                    _move_pair(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, guard,
                               i, j, d1x, d1y, d1z, d2x, d2y, d2z, t, moved, rejected)


@njit(cache=True, inline="always")
def _side_normal(P, faces, ridx, vf_off, vf_faces, v, lab):
    nx = ny = nz = 0.0
    for s in range(vf_off[v], vf_off[v + 1]):
        f = vf_faces[s]
        ax, ay, az = _area(P, faces, f)
        sign = 1.0 if ridx[f, 1] == lab else -1.0
        nx += sign * ax
        ny += sign * ay
        nz += sign * az
    return nx, ny, nz


@njit(cache=True, parallel=True)
def region_tsur_sweep(P, order, offsets, stages, pieces, edges, tsur_label, faces, ridx,
                      vf_off, vf_faces, vv_off, vv_idx, sheet, s_next, s_prev, codes, slot_ref,
                      relax, guard, G, moved, rejected, skipped):
    """TSUR undulation removal on interface edges between two regions."""
    for st in range(len(stages) - 1):
        for c in prange(pieces.shape[1] - 1):
            for bt in range(stages[st], stages[st + 1]):
                for t in range(pieces[bt, c], pieces[bt, c + 1]):
                    e = order[t]
                    moved[t] = 0.0
                    rejected[t] = 0
                    skipped[t] = 0
                    i, j = edges[e, 0], edges[e, 1]
                    lab = tsur_label[e]
                    if sheet[i] and sheet[j]:  # N of the smaller region from the turned slots
                        a1x, a1y, a1z, _, _, _ = _area_and_ring(P, i, vf_off, s_next, s_prev)
                        a2x, a2y, a2z, _, _, _ = _area_and_ring(P, j, vf_off, s_next, s_prev)
                    else:
                        a1x, a1y, a1z = _side_normal(P, faces, ridx, vf_off, vf_faces, i, lab)
                        a2x, a2y, a2z = _side_normal(P, faces, ridx, vf_off, vf_faces, j, lab)
                    ok, nx, ny, nz, s1, s2 = _tsur_lift(P, i, j, a1x, a1y, a1z, a2x, a2y, a2z,
                                                       relax)
                    if not ok:
                        skipped[t] = 1
                        continue
                    _move_pair(P, G, vf_off, s_next, s_prev, slot_ref, vv_off, vv_idx, guard,
                               i, j, s1 * nx, s1 * ny, s1 * nz, s2 * nx, s2 * ny, s2 * nz, t,
                               moved, rejected)
