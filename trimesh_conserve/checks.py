"""
Measures of quality and of conserved quantities.

The conserved quantities are measured with trimesh itself where it has them
(``Trimesh.volume``, ``Path2D.area``); the helpers here add per-body and per-loop
values, dihedral-angle roughness and inverted faces. Option checks live in
:mod:`trimesh_conserve.options`.
"""

import numpy as np

from .tables import SurfaceTable

__all__ = [
    "signed_volume", "roughness", "inverted_faces", "body_volumes",
    "mean_edge_length", "turning_angles",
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
