"""
Input checks and measures of quality and of conserved quantities.

The conserved quantities are measured with trimesh itself where it has them
(``Trimesh.volume``, ``Path2D.area``); the helpers here add per-body and per-loop
values, dihedral-angle roughness, inverted faces and parameter checks.
"""

import numbers

import numpy as np

__all__ = [
    "not_a_geometry", "check_indices", "check_relax", "check_sweeps", "check_tol", "check_backend", "check_feature_angle",
    "check_positive", "signed_volume", "roughness", "inverted_faces", "body_volumes",
    "mean_edge_length", "turning_angles",
]


def not_a_geometry(obj):
    """The ValueError for an object that is neither a Trimesh nor a Path2D."""
    return ValueError(
        f"cannot smooth a {type(obj).__name__}: pass a trimesh.Trimesh or a "
        "trimesh.path.Path2D (a trimesh.Scene: `scene.dump(concatenate=True)`; a planar "
        "Path3D: `path.to_planar()[0]`; a polygon in space: `smooth_polygon_3d`)")


def check_relax(relax):
    r = float(relax)
    if not (0.0 < r <= 1.0) or not np.isfinite(r):
        raise ValueError(f"`relax` must lie in (0, 1], got {relax!r}")
    return r


def check_sweeps(sweeps):
    if isinstance(sweeps, bool) or not isinstance(sweeps, numbers.Integral) or sweeps < 0:
        raise ValueError(f"`sweeps` must be a whole number >= 0, got {sweeps!r}")
    return int(sweeps)


def check_tol(tol):
    if tol is None:
        return None
    t = float(tol)
    if not (t > 0.0) or not np.isfinite(t):
        raise ValueError(f"`tol` must be a positive number or None, got {tol!r}")
    return t


def check_positive(value, name):
    v = float(value)
    if not (v > 0.0) or not np.isfinite(v):
        raise ValueError(f"`{name}` must be a positive number, got {value!r}")
    return v


def check_backend(backend):
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"`backend` must be 'auto', 'numba' or 'numpy', got {backend!r}")
    return backend


def check_feature_angle(angle):
    if angle is None:
        return None
    a = float(angle)
    if not (0.0 < a < 180.0):
        raise ValueError(f"`feature_angle` must lie in (0, 180) degrees or be None, got {angle!r}")
    return a


def check_indices(indices, n, what="fixed"):
    """
    Indices (or a boolean mask of length ``n``) as unique int64 indices in [0, n).

    Raises
    ------
    ValueError
      For a mask of the wrong length or an index out of range.
    """
    idx = np.asarray(indices)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"`{what}` as a mask must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    if idx.size and not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"`{what}` must hold integer indices or be a boolean mask")
    idx = idx.astype(np.int64, copy=False).ravel()
    if len(idx) and (idx.min() < 0 or idx.max() >= n):
        raise ValueError(
            f"`{what}` vertex indices must lie in [0, {n}), got [{idx.min()}, {idx.max()}]")
    return np.unique(idx)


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
    from .tables import SurfaceTable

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
