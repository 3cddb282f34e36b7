"""
Compiled sweeps of the multi-region smoothers (:mod:`trimesh_conserve.smoothers.regions`),
one operation per thread within a batch. The numpy twin is ``regions_numpy.py``:
both take the same batches and solve the same small systems (singular value
decompositions of the constraint rows), so they agree to round-off.

Labels are indices ``0 .. L - 1`` of the real regions and ``L`` for ``outside``
(``ridx[f] = (front, back)``). Every function writes ``moved``, ``rejected`` and
``skipped`` per operation.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _cross, _face_edges
from .surface_numba import _weighted_ring, _tsur_lift
from .tolerances import EXACT_RTOL, KMAX, RESIDUAL_RTOL, TINY

__all__ = ["region_node_sweep", "region_edge_sweep", "region_tsur_sweep",
           "region_laplacian_sweep", "region_ranks"]


@njit(cache=True, inline="always")
def _area(P, faces, f):
    ux, uy, uz, vx, vy, vz = _face_edges(P, faces, f)
    return _cross(ux, uy, uz, vx, vy, vz)


@njit(cache=True)
def _slot(labs, count, lab):
    for k in range(count):
        if labs[k] == lab:
            return k, count
    labs[count] = lab
    return count, count + 1


@njit(cache=True, inline="always")
def _at(P, w, i, ni, j, nj):
    if w == i:
        return ni[0], ni[1], ni[2]
    if w == j:
        return nj[0], nj[1], nj[2]
    return P[w, 0], P[w, 1], P[w, 2]


@njit(cache=True)
def _turns(P, faces, vf_off, vf_faces, face_ref, v, i, ni, j, nj):
    """True if a face around v turns past its reference once i -> ni and j -> nj."""
    for s in range(vf_off[v], vf_off[v + 1]):
        f = vf_faces[s]
        ox, oy, oz = _area(P, faces, f)
        rx, ry, rz = face_ref[f, 0], face_ref[f, 1], face_ref[f, 2]
        if ox * rx + oy * ry + oz * rz <= 0.0:
            continue  # already turned: may unfold
        x0, y0, z0 = _at(P, faces[f, 0], i, ni, j, nj)
        x1, y1, z1 = _at(P, faces[f, 1], i, ni, j, nj)
        x2, y2, z2 = _at(P, faces[f, 2], i, ni, j, nj)
        ux, uy, uz = x1 - x0, y1 - y0, z1 - z0
        vx, vy, vz = x2 - x0, y2 - y0, z2 - z0
        ax = uy * vz - uz * vy
        ay = uz * vx - ux * vz
        az = ux * vy - uy * vx
        norm = np.sqrt(ox * ox + oy * oy + oz * oz)
        if ax * rx + ay * ry + az * rz <= TINY * norm:
            return True
    return False


@njit(cache=True)
def _move_pair(P, faces, vf_off, vf_faces, face_ref, guard, i, j, d1, d2, t, moved, rejected):
    """Move i by d1 and j by d2 unless the guard refuses; record the operation t."""
    n1v = P[i] + d1
    n2v = P[j] + d2
    if guard and (_turns(P, faces, vf_off, vf_faces, face_ref, i, i, n1v, j, n2v)
                  or _turns(P, faces, vf_off, vf_faces, face_ref, j, i, n1v, j, n2v)):
        rejected[t] = 1
        return
    P[i] = n1v
    P[j] = n2v
    moved[t] = max(np.sqrt((d1 * d1).sum()), np.sqrt((d2 * d2).sum()))


@njit(cache=True, inline="always")
def _constraints(P, v, faces, ridx, L, vf_off, vf_faces, box):
    """
    (count + 3, 3) unit constraint rows of vertex v: its regions' N_R (in order of
    first appearance), then its box planes. A region normal no larger than ``TINY``
    times the summed lengths of the vertex's face area vectors is round-off of terms
    that cancel: no constraint, a zero row (as in the numpy twin).
    """
    labs = np.full(KMAX, -1, dtype=np.int64)
    N = np.zeros((KMAX, 3))
    count = 0
    asum = 0.0
    for s in range(vf_off[v], vf_off[v + 1]):
        f = vf_faces[s]
        ax, ay, az = _area(P, faces, f)
        asum += np.sqrt(ax * ax + ay * ay + az * az)
        for side in range(2):
            lab = ridx[f, side]
            if lab == L:
                continue
            k, count = _slot(labs, count, lab)
            sign = 1.0 if side == 1 else -1.0
            N[k, 0] += sign * ax
            N[k, 1] += sign * ay
            N[k, 2] += sign * az
    M = np.zeros((count + 3, 3))
    for k in range(count):
        nk = np.sqrt(N[k, 0] ** 2 + N[k, 1] ** 2 + N[k, 2] ** 2)
        if nk > TINY * asum:
            M[k] = N[k] / nk
    for a in range(3):
        if box[v, a]:
            M[count + a, a] = 1.0
    return M


@njit(cache=True, parallel=True)
def region_ranks(P, faces, ridx, L, vf_off, vf_faces, box, rtol, rank):
    """The numerical rank of every vertex's constraints (``rank``, written)."""
    for v in prange(len(P)):
        M = _constraints(P, v, faces, ridx, L, vf_off, vf_faces, box)
        sv = np.linalg.svd(M, compute_uv=False)
        r = 0
        for k in range(len(sv)):
            if sv[k] > rtol * max(sv[0], 1e-300):
                r += 1
        rank[v] = r


@njit(cache=True)
def _ring(P, v, vv_off, vv_idx, weighted, skip):
    """Total weight, weighted sums without ``skip``, and the weight of ``skip``: the
    inverse-edge-length ring of the surface kernels, or unit weights."""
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


@njit(cache=True)
def _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted):
    if rank[v] == 2:
        a, b = line_nb[v, 0], line_nb[v, 1]
        return (0.5 * (P[a, 0] + P[b, 0]), 0.5 * (P[a, 1] + P[b, 1]),
                0.5 * (P[a, 2] + P[b, 2]))
    total, sx, sy, sz, _ = _ring(P, v, vv_off, vv_idx, weighted, -1)
    total = max(total, 1e-300)
    return sx / total, sy / total, sz / total


@njit(cache=True, parallel=True)
def region_node_sweep(P, order, offsets, faces, ridx, L, vf_off, vf_faces, vv_off, vv_idx,
                      box, rank, line_nb, face_ref, relax, weighted, rtol, guard, moved,
                      rejected, skipped):
    """Node operations: every move in the null space of the vertex's constraints."""
    for bt in range(len(offsets) - 1):
        for t in prange(offsets[bt], offsets[bt + 1]):
            v = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            skipped[t] = 0
            M = _constraints(P, v, faces, ridx, L, vf_off, vf_faces, box)
            _, sv, vt = np.linalg.svd(M, full_matrices=False)
            r = rank[v]
            if r >= 3 or sv[min(r, 2)] > rtol * max(sv[0], 1e-300):
                skipped[t] = 1
                continue
            tx, ty, tz = _targets(P, v, vv_off, vv_idx, rank, line_nb, weighted)
            sx = relax * (tx - P[v, 0])
            sy = relax * (ty - P[v, 1])
            sz = relax * (tz - P[v, 2])
            dx = dy = dz = 0.0
            for j in range(r, 3):
                dot = sx * vt[j, 0] + sy * vt[j, 1] + sz * vt[j, 2]
                dx += dot * vt[j, 0]
                dy += dot * vt[j, 1]
                dz += dot * vt[j, 2]
            if box[v, 0]:
                dx = 0.0
            if box[v, 1]:
                dy = 0.0
            if box[v, 2]:
                dz = 0.0
            # exact for every constraint, whatever the rank cut kept: a row that the
            # move does not keep (a nearly dependent constraint) skips it
            dn = np.sqrt(dx * dx + dy * dy + dz * dz)
            kept = True
            for k in range(M.shape[0]):
                if abs(M[k, 0] * dx + M[k, 1] * dy + M[k, 2] * dz) > EXACT_RTOL * dn:
                    kept = False
            if not kept or not np.isfinite(dx + dy + dz):
                skipped[t] = 1
                continue
            new = np.array([P[v, 0] + dx, P[v, 1] + dy, P[v, 2] + dz])
            if guard and _turns(P, faces, vf_off, vf_faces, face_ref, v, v, new, -1, new):
                rejected[t] = 1
                continue
            P[v, 0] = new[0]
            P[v, 1] = new[1]
            P[v, 2] = new[2]
            moved[t] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, parallel=True)
def region_laplacian_sweep(P, order, offsets, vv_off, vv_idx, box, rank, line_nb, lamb,
                           lamb_line, moved):
    """Laplacian steps (conserving nothing): interface vertices toward the centroid of
    their neighbours by ``lamb``, line vertices toward the midpoint of their line
    neighbours by ``lamb_line``, box vertices within their box planes."""
    for bt in range(len(offsets) - 1):
        for t in prange(offsets[bt], offsets[bt + 1]):
            v = order[t]
            moved[t] = 0.0
            tx, ty, tz = _targets(P, v, vv_off, vv_idx, rank, line_nb, False)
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
def region_edge_sweep(P, order, offsets, edges, triple, faces, ridx, L, vf_off, vf_faces,
                      vv_off, vv_idx, box, line_nb, face_ref, relax, weighted, rtol, guard,
                      moved, rejected, skipped):
    """Pair operations on interface and triple-line edges, every region exact."""
    for bt in range(len(offsets) - 1):
        for t in prange(offsets[bt], offsets[bt + 1]):
            e = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            skipped[t] = 0
            i, j = edges[e, 0], edges[e, 1]
            s1 = np.zeros(3)
            s2 = np.zeros(3)
            if triple[e]:  # Kuprat Alg 6: 1/3 and 2/3 along x0 x3
                x0 = line_nb[i, 1] if line_nb[i, 0] == j else line_nb[i, 0]
                x3 = line_nb[j, 1] if line_nb[j, 0] == i else line_nb[j, 0]
                for c in range(3):
                    s1[c] = (2.0 * P[x0, c] + P[x3, c]) / 3.0 - P[i, c]
                    s2[c] = (P[x0, c] + 2.0 * P[x3, c]) / 3.0 - P[j, c]
            else:  # joint Laplacian targets (thesis eq. 4.3-4.4)
                W1, a1, b1, c1, w = _ring(P, i, vv_off, vv_idx, weighted, j)
                W2, a2, b2, c2, _ = _ring(P, j, vv_off, vv_idx, weighted, i)
                S1 = np.array([a1, b1, c1])
                S2 = np.array([a2, b2, c2])
                den = W1 * W2 - w * w
                if den > TINY * W1 * W2:  # else an almost collapsed edge: no target
                    for c in range(3):
                        x1 = (W2 * S1[c] + w * S2[c]) / den
                        x2 = (S2[c] + w * x1) / W2
                        s1[c] = x1 - P[i, c]
                        s2[c] = x2 - P[j, c]
            for c in range(3):
                s1[c] = 0.0 if box[i, c] else relax * s1[c]
                s2[c] = 0.0 if box[j, c] else relax * s2[c]
            labs = np.full(KMAX, -1, dtype=np.int64)
            N1 = np.zeros((KMAX, 3))
            N2 = np.zeros((KMAX, 3))
            W = np.zeros((KMAX, 3))
            asum = np.zeros(KMAX)  # summed |A_f| of the faces of each row
            ysum = np.zeros(KMAX)  # summed |y_f| of its terms of w
            count = 0
            for end in range(2):
                v = i if end == 0 else j
                other = j if end == 0 else i
                for s in range(vf_off[v], vf_off[v + 1]):
                    f = vf_faces[s]
                    ax, ay, az = _area(P, faces, f)
                    alen = np.sqrt(ax * ax + ay * ay + az * az)
                    has = faces[f, 0] == other or faces[f, 1] == other or faces[f, 2] == other
                    sf = 0.0
                    y = -1
                    if end == 0 and has:
                        for c in range(3):
                            if faces[f, c] == i:
                                sf = 1.0 if faces[f, (c + 1) % 3] == j else -1.0
                            elif faces[f, c] != j:
                                y = faces[f, c]
                    for side in range(2):
                        lab = ridx[f, side]
                        if lab == L:
                            continue
                        k, count = _slot(labs, count, lab)
                        sign = 1.0 if side == 1 else -1.0
                        asum[k] += alen
                        if end == 0:
                            N1[k, 0] += sign * ax
                            N1[k, 1] += sign * ay
                            N1[k, 2] += sign * az
                            if y >= 0:
                                W[k] += sign * sf * P[y]
                                ysum[k] += np.sqrt((P[y] * P[y]).sum())
                        else:
                            N2[k, 0] += sign * ax
                            N2[k, 1] += sign * ay
                            N2[k, 2] += sign * az
            C = np.zeros((count + 6, 3))
            G = np.zeros(count + 6)
            ds = s1 - s2
            cr = np.cross(s1, s2)
            lost = False
            dsn = np.sqrt((ds * ds).sum())
            s1n = np.sqrt((s1 * s1).sum())
            s2n = np.sqrt((s2 * s2).sum())
            crn = np.sqrt((cr * cr).sum())
            for k in range(count):
                ck = N1[k] + N2[k] + np.cross(W[k], ds)
                gk = -(s1[0] * N1[k, 0] + s1[1] * N1[k, 1] + s1[2] * N1[k, 2]
                       + s2[0] * N2[k, 0] + s2[1] * N2[k, 1] + s2[2] * N2[k, 2]
                       + cr[0] * W[k, 0] + cr[1] * W[k, 1] + cr[2] * W[k, 2])
                # scale-free rows (unit, like the box rows); a row that is round-off
                # of its terms is no constraint, if its g is round-off too
                na = np.sqrt((ck * ck).sum())
                if na > TINY * (asum[k] + ysum[k] * dsn):
                    C[k] = ck / na
                    G[k] = gk / na
                else:
                    scale_g = (s1n * np.sqrt((N1[k] * N1[k]).sum())
                               + s2n * np.sqrt((N2[k] * N2[k]).sum())
                               + crn * np.sqrt((W[k] * W[k]).sum()))
                    if abs(gk) > RESIDUAL_RTOL * scale_g:
                        lost = True
            for a in range(3):
                if box[i, a]:
                    C[count + a, a] = 1.0
                if box[j, a]:
                    C[count + 3 + a, a] = 1.0
            U, sv, vt = np.linalg.svd(C, full_matrices=False)
            cvec = np.zeros(3)
            r = 0
            for k in range(3):
                if sv[k] > rtol * max(sv[0], 1e-300):
                    r += 1
                    coef = 0.0
                    for m in range(len(G)):
                        coef += U[m, k] * G[m]
                    cvec += (coef / sv[k]) * vt[k]
            resid = 0.0
            gmax = 0.0
            cmax = 0.0
            for m in range(len(G)):
                res = C[m, 0] * cvec[0] + C[m, 1] * cvec[1] + C[m, 2] * cvec[2] - G[m]
                resid = max(resid, abs(res))
                gmax = max(gmax, abs(G[m]))
                cmax = max(cmax, np.sqrt(C[m, 0] ** 2 + C[m, 1] ** 2 + C[m, 2] ** 2))
            # the size of the constraints' terms (g_R may cancel to round-off)
            size = (np.sqrt((s1 * s1).sum()) + np.sqrt((s2 * s2).sum())
                    + np.sqrt(cvec[0] ** 2 + cvec[1] ** 2 + cvec[2] ** 2))
            scale = gmax + cmax * size
            if lost or r > 2 or resid > RESIDUAL_RTOL * max(scale, 1e-300):
                skipped[t] = 1
                continue
            d1 = s1 + cvec
            d2 = s2 + cvec
            for c in range(3):
                if box[i, c]:
                    d1[c] = 0.0
                if box[j, c]:
                    d2[c] = 0.0
            if not np.isfinite(d1.sum() + d2.sum()):
                skipped[t] = 1
                continue
            _move_pair(P, faces, vf_off, vf_faces, face_ref, guard, i, j, d1, d2, t, moved,
                       rejected)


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
def region_tsur_sweep(P, order, offsets, edges, tsur_label, faces, ridx, vf_off, vf_faces,
                      face_ref, relax, guard, moved, rejected, skipped):
    """TSUR undulation removal on interface edges between two regions."""
    for bt in range(len(offsets) - 1):
        for t in prange(offsets[bt], offsets[bt + 1]):
            e = order[t]
            moved[t] = 0.0
            rejected[t] = 0
            skipped[t] = 0
            i, j = edges[e, 0], edges[e, 1]
            lab = tsur_label[e]
            a1x, a1y, a1z = _side_normal(P, faces, ridx, vf_off, vf_faces, i, lab)
            a2x, a2y, a2z = _side_normal(P, faces, ridx, vf_off, vf_faces, j, lab)
            ok, nx, ny, nz, s1, s2 = _tsur_lift(P, i, j, a1x, a1y, a1z, a2x, a2y, a2z,
                                               relax)
            if not ok:
                skipped[t] = 1
                continue
            d1 = np.array([s1 * nx, s1 * ny, s1 * nz])
            d2 = np.array([s2 * nx, s2 * ny, s2 * nz])
            _move_pair(P, faces, vf_off, vf_faces, face_ref, guard, i, j, d1, d2, t, moved,
                       rejected)
