"""
The constraint rows of the multi-region operations (``regions_numba.py``) and their
small solves, compiled; the numpy twin is ``rows_numpy.py``.

The rows of an operation are unit vectors (the ``N_R`` of its regions, then its box
planes), taken in label order then box order, and orthonormalised one by one
(modified Gram-Schmidt, the right-hand sides carried along): a row whose remainder
is no longer than ``rtol`` depends on the rows before it and is dropped. The rank is
the number of rows kept. Moves and shifts are then built from the kept rows as they
are, by cross products, which are accurate in every component (also for nearly
parallel rows, as very anisotropic voxels give); every row, kept or not, is checked
afterwards. Nothing is allocated per operation: a batch is cut into ``_CHUNKS``
contiguous pieces run in parallel, each working in its own rows of a scratch array.

Labels are indices ``0 .. L - 1`` of the real regions and ``L`` for ``outside``;
``vr_off, vr_lab`` list every vertex's real regions in increasing order.
"""

import numpy as np
from numba import njit, prange

from .guard_numba import _area, _cross, _face_edges
from .tolerances import KMAX, TINY

__all__ = ["region_ranks", "sheet_references", "face_cones", "sheet_slots",
           "sheet_dihedral"]

#: scratch rows per piece: the rows of both ends of an edge, then its merged rows
#: (regions and six box rows), then three kept rows as they are and four orthonormal
#: rows
_ROWS = 4 * KMAX + 13
#: pieces of a batch run in parallel (each with its scratch rows): more than the
#: threads of any machine, so that they share the work evenly
_CHUNKS = 256


@njit(cache=True, inline="always")
def _piece(lo, hi, c):
    """The operations ``[start, stop)`` of piece c of the batch ``[lo, hi)``."""
    n = hi - lo
    return lo + (n * c) // _CHUNKS, lo + (n * (c + 1)) // _CHUNKS


@njit(cache=True, inline="always")
def _slot_of(vr_lab, lo, hi, lab):
    for k in range(lo, hi):
        if vr_lab[k] == lab:
            return k - lo
    return -1


@njit(cache=True)
def _normals(P, v, faces, ridx, L, vf_off, vf_faces, vr_off, vr_lab, S, base):
    """
    ``N_R`` of v's regions into rows ``base + k`` of S (k: the region's place among
    v's regions; columns 0-2) with the summed ``|A_f|`` of their faces (column 6);
    columns 3-5 and 7 set to zero.
    Returns the number of regions and the summed lengths of all of v's face area
    vectors.
    """
    lo, hi = vr_off[v], vr_off[v + 1]
    for k in range(hi - lo):
        for c in range(8):
            S[base + k, c] = 0.0
    asum = 0.0
    for s in range(vf_off[v], vf_off[v + 1]):
        f = vf_faces[s]
        ax, ay, az = _area(P, faces, f)
        alen = np.sqrt(ax * ax + ay * ay + az * az)
        asum += alen
        for side in range(2):
            lab = ridx[f, side]
            if lab == L:
                continue
            k = base + _slot_of(vr_lab, lo, hi, lab)
            sign = 1.0 if side == 1 else -1.0
            S[k, 0] += sign * ax
            S[k, 1] += sign * ay
            S[k, 2] += sign * az
            S[k, 6] += alen
    return hi - lo, asum


@njit(cache=True, inline="always")
def _orthonormalise(Q, q0, r, cx, cy, cz, g, rtol):
    """
    Remove from the row ``(c, g)`` its parts along the r orthonormal rows
    ``Q[q0:q0 + r]`` (modified Gram-Schmidt, the right-hand side carried along);
    keep the remainder as row r when it is longer than ``rtol``. Returns the new r.
    """
    for m in range(q0, q0 + r):
        p = cx * Q[m, 0] + cy * Q[m, 1] + cz * Q[m, 2]
        cx -= p * Q[m, 0]
        cy -= p * Q[m, 1]
        cz -= p * Q[m, 2]
        g -= p * Q[m, 3]
    nc = np.sqrt(cx * cx + cy * cy + cz * cz)
    if nc > rtol and r < 3:
        Q[q0 + r, 0] = cx / nc
        Q[q0 + r, 1] = cy / nc
        Q[q0 + r, 2] = cz / nc
        Q[q0 + r, 3] = g / nc
        return r + 1
    if nc > rtol:
        return r + 1  # a fourth independent row: round-off can give no more
    return r


@njit(cache=True)
def _vertex_rows(P, v, faces, ridx, L, vf_off, vf_faces, box, vr_off, vr_lab, S, rtol):
    """
    Vertex v's unit constraint rows in S (regions in label order, a row that is
    round-off of its terms set to zero; columns 0-2), their orthonormal basis in
    rows ``_ROWS - 4 ..`` of S and the rows it kept, as they are, in rows
    ``_ROWS - 7 ..``. Returns (number of region rows, rank), rank -1 when v has more
    regions than the scratch holds.
    """
    q0 = _ROWS - 4
    if vr_off[v + 1] - vr_off[v] > KMAX:
        return 0, -1
    count, asum = _normals(P, v, faces, ridx, L, vf_off, vf_faces, vr_off, vr_lab, S, 0)
    r = 0
    k0 = _ROWS - 7
    for k in range(count):
        nk = np.sqrt(S[k, 0] ** 2 + S[k, 1] ** 2 + S[k, 2] ** 2)
        if nk > TINY * asum:
            S[k, 0] /= nk
            S[k, 1] /= nk
            S[k, 2] /= nk
            before = r
            r = _orthonormalise(S, q0, r, S[k, 0], S[k, 1], S[k, 2], 0.0, rtol)
            if r > before and before < 3:  # keep the row itself too
                S[k0 + before, 0], S[k0 + before, 1] = S[k, 0], S[k, 1]
                S[k0 + before, 2] = S[k, 2]
        else:
            S[k, 0] = S[k, 1] = S[k, 2] = 0.0
    for a in range(3):
        if box[v, a]:
            ex, ey, ez = 1.0 if a == 0 else 0.0, 1.0 if a == 1 else 0.0, 1.0 if a == 2 else 0.0
            before = r
            r = _orthonormalise(S, q0, r, ex, ey, ez, 0.0, rtol)
            if r > before and before < 3:
                S[k0 + before, 0], S[k0 + before, 1], S[k0 + before, 2] = ex, ey, ez
    return count, r


@njit(cache=True, parallel=True)
def region_ranks(P, faces, ridx, L, vf_off, vf_faces, box, vr_off, vr_lab, rtol, rank):
    """The numerical rank of every vertex's constraints (``rank``, written; 3 for a
    vertex with more regions than the kernels hold)."""
    scratch = np.zeros((_CHUNKS, _ROWS, 8))
    for c in prange(_CHUNKS):
        start, stop = _piece(0, len(P), c)
        for v in range(start, stop):
            _, r = _vertex_rows(P, v, faces, ridx, L, vf_off, vf_faces, box, vr_off, vr_lab,
                                scratch[c], rtol)
            rank[v] = 3 if r < 0 else min(r, 3)


@njit(cache=True, parallel=True)
def sheet_references(A, faces, ridx, vf_off, vf_faces, out):
    """
    The guard's reference of every face (``out``, unit, written): the sum over its
    three corners of their ring area vectors within its sheet, the faces there of
    its label pair, each turned to its orientation (``A``: the area vectors). A
    local orientation of the sheet that a single folded face does not spoil, as
    the single surfaces take; zero where the sum vanishes.
    """
    for f in prange(len(faces)):
        a, b = ridx[f, 0], ridx[f, 1]
        rx = ry = rz = 0.0
        for c in range(3):
            v = faces[f, c]
            for s in range(vf_off[v], vf_off[v + 1]):
                g = vf_faces[s]
                if ridx[g, 0] == a and ridx[g, 1] == b:
                    rx += A[g, 0]
                    ry += A[g, 1]
                    rz += A[g, 2]
                elif ridx[g, 0] == b and ridx[g, 1] == a:
                    rx -= A[g, 0]
                    ry -= A[g, 1]
                    rz -= A[g, 2]
        r = np.sqrt(rx * rx + ry * ry + rz * rz)
        if r > 0.0:
            out[f, 0] = rx / r
            out[f, 1] = ry / r
            out[f, 2] = rz / r
        else:
            out[f, 0] = out[f, 1] = out[f, 2] = 0.0


@njit(cache=True, parallel=True)
def face_cones(P, faces, out):
    """Six times the signed volume of every face's cone from the origin (``out``)."""
    for f in prange(len(faces)):
        ux, uy, uz, vx, vy, vz = _face_edges(P, faces, f)
        cx, cy, cz = _cross(ux, uy, uz, vx, vy, vz)
        a = faces[f, 0]
        out[f] = P[a, 0] * cx + P[a, 1] * cy + P[a, 2] * cz


@njit(cache=True, parallel=True)
def sheet_slots(faces, ridx, vf_off, vf_faces, corner, vr_off, vr_lab, candidate,
                halfedge_edge, edges, s_next, s_prev, sheet, wings):
    """
    The turned slots of every vertex (``s_next``, ``s_prev``: the face of each slot
    turned so that the vertex's smallest region is its back), which candidates are
    sheet vertices (``sheet``: every neighbour once as a next and once as a prev
    corner) and the wings of their edges (``wings``; see
    ``RegionGeometry._sheet_tables``). All outputs written, ``wings`` only where a
    sheet vertex has an edge.
    """
    n = len(vf_off) - 1
    for v in prange(n):
        lo = vr_lab[vr_off[v]] if vr_off[v + 1] > vr_off[v] else -1
        for s in range(vf_off[v], vf_off[v + 1]):
            f = vf_faces[s]
            p = corner[s] % 3
            a = faces[f, (p + 1) % 3]
            b = faces[f, (p + 2) % 3]
            if ridx[f, 1] != lo:
                a, b = b, a
            s_next[s] = a
            s_prev[s] = b
        ok = candidate[v]
        if ok:
            for s in range(vf_off[v], vf_off[v + 1]):
                x = s_next[s]
                as_next = 0
                as_prev = 0
                for s2 in range(vf_off[v], vf_off[v + 1]):
                    if s_next[s2] == x:
                        as_next += 1
                    if s_prev[s2] == x:
                        as_prev += 1
                if as_next != 1 or as_prev != 1:
                    ok = False
                    break
        sheet[v] = ok
    for v in prange(n):
        if not sheet[v]:
            continue
        for s in range(vf_off[v], vf_off[v + 1]):
            f = vf_faces[s]
            p = corner[s] % 3
            k = p if s_next[s] == faces[f, (p + 1) % 3] else (p + 2) % 3
            e = halfedge_edge[3 * f + k]
            wings[e, 0 if edges[e, 0] == v else 1] = s_prev[s]


@njit(cache=True, inline="always")
def _unit(P, faces, f):
    ax, ay, az = _area(P, faces, f)
    n = np.sqrt(ax * ax + ay * ay + az * az)
    if n > 0.0:
        return ax / n, ay / n, az / n
    return ax, ay, az


@njit(cache=True, parallel=True)
def sheet_dihedral(P, faces, f0, f1, sign):
    """Mean angle in degrees between the normals of the face pairs ``(f0[k], f1[k])``,
    the second turned by ``sign[k]``; a face of no area counts as 90 degrees."""
    total = 0.0
    for k in prange(len(f0)):
        ax, ay, az = _unit(P, faces, f0[k])
        bx, by, bz = _unit(P, faces, f1[k])
        c = sign[k] * (ax * bx + ay * by + az * bz)
        total += np.arccos(min(max(c, -1.0), 1.0))
    return np.degrees(total / len(f0)) if len(f0) else 0.0


@njit(cache=True)
def _edge_terms(P, i, j, faces, ridx, L, vf_off, vf_faces, vr_off, vr_lab, S):
    """
    ``N_R(x1)`` (rows ``0 ..`` of S) and ``N_R(x2)`` (rows ``KMAX ..``) of edge (i, j),
    and ``w_R`` with the summed ``|y_f|`` of its terms (columns 3-5 and 7 of x1's
    rows): the regions of the faces holding both ends are regions of both.
    """
    ci, _ = _normals(P, i, faces, ridx, L, vf_off, vf_faces, vr_off, vr_lab, S, 0)
    cj, _ = _normals(P, j, faces, ridx, L, vf_off, vf_faces, vr_off, vr_lab, S, KMAX)
    lo, hi = vr_off[i], vr_off[i + 1]
    for s in range(vf_off[i], vf_off[i + 1]):
        f = vf_faces[s]
        sf = 0.0
        y = -1
        for c in range(3):
            if faces[f, c] == i:
                sf = 1.0 if faces[f, (c + 1) % 3] == j else -1.0
            elif faces[f, c] != j:
                y = faces[f, c]
        if not (faces[f, 0] == j or faces[f, 1] == j or faces[f, 2] == j):
            continue
        ylen = np.sqrt(P[y, 0] ** 2 + P[y, 1] ** 2 + P[y, 2] ** 2)
        for side in range(2):
            lab = ridx[f, side]
            if lab == L:
                continue
            k = _slot_of(vr_lab, lo, hi, lab)
            sign = sf if side == 1 else -sf
            S[k, 3] += sign * P[y, 0]
            S[k, 4] += sign * P[y, 1]
            S[k, 5] += sign * P[y, 2]
            S[k, 7] += ylen
    return ci, cj
