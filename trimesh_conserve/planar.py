"""
Planar polygons in 3-D and their plane (thesis section 3.3): an orthonormal basis
(n, u, v) from the points, the map to 2-D coordinates in it, and back.
"""

import numpy as np

from .options import check_finite

__all__ = ["plane_basis", "to_plane", "from_plane"]


def plane_basis(points, rtol=1e-9):
    """
    Orthonormal basis (n, u, v) of the plane of a polygon in 3-D (thesis section 3.3).

    ``n`` is the polygon's (Newell) normal, so the polygon runs counter-clockwise in
    (u, v); ``u`` points from the first point to the second, ``v = n x u``.

    Parameters
    ----------
    points : (p, 3) float
    rtol : float
      Largest distance from the plane allowed, relative to the polygon's size.

    Returns
    -------
    origin : (3,) float64
    basis : (3, 3) float64
      Rows n, u, v.

    Raises
    ------
    ValueError
      If the points are not planar, or are collinear.
    """
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"`points` must have shape (p, 3), got {x.shape}")
    if len(x) < 3:
        raise ValueError(f"a polygon needs at least 3 points, got {len(x)}")
    check_finite(x, "polygon points")
    origin = x.mean(axis=0)
    r = x - origin
    normal = np.cross(r, np.roll(r, -1, axis=0)).sum(axis=0)  # Newell's normal
    size = np.ptp(x, axis=0).max()
    if np.linalg.norm(normal) <= 1e-14 * max(size, 1e-300) ** 2:
        raise ValueError("the polygon's points are collinear or enclose no area: it has no plane")
    n = normal / np.linalg.norm(normal)
    off = np.abs(r @ n).max()
    if off > rtol * size:
        raise ValueError(
            f"the polygon is not planar: a point lies {off:.3g} from its best plane "
            f"(size {size:.3g}); project it onto a plane first"
        )
    u = x[1] - x[0]
    u = u - (u @ n) * n
    if np.linalg.norm(u) == 0:
        u = np.cross(n, [1.0, 0.0, 0.0])
        if np.linalg.norm(u) < 1e-6:
            u = np.cross(n, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return origin, np.vstack((n, u, v))


def to_plane(points, origin, basis):
    """2-D coordinates ``((X - origin) . u, (X - origin) . v)`` of points in the plane."""
    r = np.asarray(points, dtype=np.float64) - origin
    return np.column_stack((r @ basis[1], r @ basis[2]))


def from_plane(uv, origin, basis, height=0.0):
    """Points ``origin + height n + x u + y v`` back in 3-D."""
    uv = np.asarray(uv, dtype=np.float64)
    return origin + height * basis[0] + uv[:, :1] * basis[1] + uv[:, 1:2] * basis[2]
