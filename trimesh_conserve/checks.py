"""
Measures of quality and of conserved quantities.

The conserved quantities are measured with trimesh itself where it has them
(``Trimesh.volume``, ``Path2D.area``); the helpers here add per-body and per-loop
values, dihedral-angle roughness and inverted faces. Option checks live in
:mod:`trimesh_conserve.options`.
"""

import numbers

import numpy as np
from scipy.spatial import cKDTree

from .tables import SurfaceTable

__all__ = [
    "signed_volume", "roughness", "inverted_faces", "body_volumes",
    "mean_edge_length", "turning_angles", "crossing_faces",
]


def signed_volume(vertices, faces, origin=None):
    """
    Signed volume enclosed by triangles, as cones from ``origin``.

    For a closed surface it does not depend on ``origin``; for an open surface with
    fixed boundary it changes only when interior vertices move.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if origin is None:
        origin = np.zeros(3)
    a = v[faces[:, 0]] - origin
    b = v[faces[:, 1]] - origin
    c = v[faces[:, 2]] - origin
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def body_volumes(mesh):
    """Volume of every connected body of a mesh, with trimesh's ``volume``."""
    return np.array([b.volume for b in mesh.split(only_watertight=False)])


def roughness(mesh_or_table, vertices=None):
    """
    Mean dihedral angle (degrees) between the normals of adjacent faces.

    0 for a flat surface; smaller is smoother.
    """
    if isinstance(mesh_or_table, SurfaceTable):
        angles = mesh_or_table.dihedral_angles(vertices)
        return float(np.nanmean(angles))
    mesh = mesh_or_table
    angles = np.degrees(mesh.face_adjacency_angles)
    return float(angles.mean()) if len(angles) else 0.0


def inverted_faces(before, after):
    """Number of faces whose normal turned by more than 90 degrees."""
    a = np.asarray(before.face_normals)
    b = np.asarray(after.face_normals)
    return int(np.count_nonzero(np.einsum("ij,ij->i", a, b) <= 0.0))


def mean_edge_length(vertices, edges):
    v = np.asarray(vertices, dtype=np.float64)
    return float(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1).mean())


def turning_angles(points, closed=True):
    """Absolute turning angle (radians) at every point of one polyline."""
    x = np.asarray(points, dtype=np.float64)
    if closed:
        d0 = x - np.roll(x, 1, axis=0)
        d1 = np.roll(x, -1, axis=0) - x
    else:
        d0 = x[1:-1] - x[:-2]
        d1 = x[2:] - x[1:-1]
    cross = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
    dot = np.einsum("ij,ij->i", d0, d1)
    return np.abs(np.arctan2(cross, dot))


def _edges_through(X, s, t, eps, faces=None):
    """True where an edge of face ``s[k]`` passes through the inside of face ``t[k]``
    (a segment-triangle test, strict in every parameter; ``X`` the face corners).
    With ``faces``, an edge with an end at a corner of the other face is not tested:
    it meets that face at the corner, and on a sliver (a face whose corners are
    nearly in a line) round-off would put the corner inside."""
    out = np.zeros(len(s), dtype=bool)
    A, B, C = X[t, 0], X[t, 1], X[t, 2]
    e1, e2 = B - A, C - A
    for k in range(3):
        p, q = X[s, k], X[s, (k + 1) % 3]
        if faces is not None:
            ends = np.column_stack([faces[s, k], faces[s, (k + 1) % 3]])
            free = ~(ends[:, :, None] == faces[t][:, None, :]).any(axis=(1, 2))
        else:
            free = True
        d = q - p
        h = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-14 * (np.einsum("ij,ij->i", e1, e1) * np.einsum(
            "ij,ij->i", d, d) * np.einsum("ij,ij->i", e2, e2)) ** 0.5
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        w = p - A
        u = np.einsum("ij,ij->i", w, h) * inv
        qv = np.cross(w, e1)
        v = np.einsum("ij,ij->i", d, qv) * inv
        r = np.einsum("ij,ij->i", e2, qv) * inv
        out |= free & ok & (u > eps) & (v > eps) & (u + v < 1 - eps) & (r > eps) & (
            r < 1 - eps)
    return out


def crossing_faces(mesh, eps=1e-9, chunk=20000):
    """
    Pairs of faces that pass through each other: an edge of one crosses the inside
    of the other. Faces that share an edge are not compared (they meet along it);
    faces that share one vertex are (the edge opposite it may pierce the other; an
    edge that ends at a corner of the other face meets it there and is not tested),
    and faces whose bounding spheres are apart are not. Faces that overlap in one
    plane are not reported.

    A check for smoothed interface meshes before they go to a tetrahedral mesher or
    to booleans. The region smoothers' guard undoes, after every sweep, the crossings
    of faces that share a vertex; faces farther apart it does not check.
    Faces are searched in groups of similar size (one large face does not make every
    pair a candidate), vectorised in pieces of ``chunk`` faces: about 20 seconds for
    half a million faces.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    eps : float
      Margin on the barycentric and segment parameters: touching is not crossing.
    chunk : int
      Faces per piece (memory: a few hundred bytes per candidate pair).

    Returns
    -------
    pairs : (k, 2) int64
      Face indices, ``pairs[:, 0] < pairs[:, 1]``, sorted.
    """
    if isinstance(chunk, bool) or not isinstance(chunk, numbers.Integral) or chunk < 1:
        raise ValueError(f"`chunk` must be a whole number >= 1 (faces per piece), "
                         f"got {chunk!r}")
    f = np.asarray(mesh.faces, dtype=np.int64)
    X = np.asarray(mesh.vertices, dtype=np.float64)[f]
    empty = np.zeros((0, 2), dtype=np.int64)
    if len(f) < 2:
        return empty
    centre = X.mean(axis=1)
    radius = np.linalg.norm(X - centre[:, None, :], axis=2).max(axis=1)
    # groups of faces within a factor 2 in size; each pair of groups is searched with
    # the sum of their largest radii
    positive = radius[radius > 0]
    small = positive.min() if len(positive) else 1.0
    group = np.floor(np.log2(np.maximum(radius, small) / small)).astype(np.int64)
    members = [np.flatnonzero(group == g) for g in np.unique(group)]
    trees = [cKDTree(centre[m]) for m in members]
    top = [float(radius[m].max()) for m in members]
    found = []
    for gi, mi in enumerate(members):
        for gj in range(gi, len(members)):
            mj, reach = members[gj], top[gi] + top[gj]
            for lo in range(0, len(mi), chunk):
                mine = mi[lo:lo + chunk]
                hits = trees[gj].query_ball_point(centre[mine], reach)
                a = np.repeat(mine, [len(h) for h in hits])
                b = mj[np.concatenate([np.asarray(h, dtype=np.int64) for h in hits])]
                a, b = np.minimum(a, b), np.maximum(a, b)
                keep = a < b
                a, b = a[keep], b[keep]
                # bounding spheres that meet, and no shared edge
                gap = np.linalg.norm(centre[a] - centre[b], axis=1)
                shared = (f[a][:, :, None] == f[b][:, None, :]).sum(axis=(1, 2))
                keep = (gap <= radius[a] + radius[b]) & (shared < 2)
                a, b = a[keep], b[keep]
                cross = (_edges_through(X, a, b, eps, f)
                         | _edges_through(X, b, a, eps, f))
                found.append(np.column_stack([a[cross], b[cross]]))
    pairs = np.unique(np.concatenate(found), axis=0) if found else empty
    return pairs.astype(np.int64).reshape(-1, 2)
