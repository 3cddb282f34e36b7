"""
Small sample geometries, made deterministically (seeded), for the demo, the tests
and ``sample_meshes/``.

* ``noisy_icosphere``: unit icosphere (642 vertices) with Gaussian noise.
* ``voxel_ball``: the stair-stepped boundary of a digital ball, as a segmentation or
  Potts simulation gives it.
* ``voxel_torus``: the same for a digital torus (genus 1).
* ``noisy_box``: a subdivided cube with noise off its creases.
* ``pixel_disk``: the stair-stepped pixel outline of a digital disk, a Path2D.
* ``noisy_polyline``: an open noisy polyline, a Path2D.
* ``seam_sphere``: a noisy icosphere with texture coordinates, split at its UV seam
  (vertices on the seam are duplicated, as OBJ/PLY exporters write them).
* ``two_bodies``: two closed bodies in one mesh, a noisy icosphere and a noisy box.

Label volumes (``LABEL_SAMPLES``, saved as ``.npy``), for multi-region interfaces:

* ``potts_grains``: a 32^3 Potts grain-growth structure with 24 grains.
* ``label_ball``: a two-label segmentation-like ball (label 1) in a background (0).
* ``t_junction``: three slabs meeting along a T (one triple line across the volume).
* ``checkerboard``: the 2 x 2 x 2 checkerboard of two labels (regions touching
  themselves across edges and a corner).
"""

import os

import numpy as np
import trimesh
from trimesh.path import Path2D
from trimesh.path.entities import Line

from .potts import potts_grains

__all__ = ["LABEL_SAMPLES", "potts_sample", "label_ball", "t_junction", "checkerboard",
           "voxel_surface", "pixel_outline", "noisy_icosphere", "voxel_ball",
           "voxel_torus", "noisy_box", "pixel_disk", "noisy_polyline", "SAMPLES",
           "seam_sphere", "two_bodies", "write_samples", "load_sample"]


def voxel_surface(mask, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0)):
    """
    The boundary between filled and empty voxels as a closed triangle mesh.

    Every voxel face between a filled voxel and an empty one (or the outside) becomes
    two triangles, wound so that normals point out of the filled region. Vertices are
    the voxel corners, shared between faces.

    Parameters
    ----------
    mask : (nx, ny, nz) bool
    spacing : (3,) float
    origin : (3,) float
      Position of the corner of voxel (0, 0, 0).

    Returns
    -------
    mesh : trimesh.Trimesh
      Stair-stepped and watertight; where voxels touch only along an edge or at a
      corner the surface is non-manifold there.
    """
    m = np.pad(np.asarray(mask, dtype=bool), 1)
    shape = np.array(m.shape)
    quads = []
    for axis in range(3):
        # faces between voxel i and i+1 along axis
        a = np.take(m, np.arange(shape[axis] - 1), axis=axis)
        b = np.take(m, np.arange(1, shape[axis]), axis=axis)
        for sign, where in ((1, a & ~b), (-1, b & ~a)):
            idx = np.argwhere(where)
            if len(idx) == 0:
                continue
            base = idx.copy()
            base[:, axis] += 1  # the face lies at the far side of voxel idx
            u = np.zeros(3, dtype=np.int64)
            v = np.zeros(3, dtype=np.int64)
            u[(axis + 1) % 3] = 1
            v[(axis + 2) % 3] = 1
            c = np.stack((base, base + u, base + u + v, base + v), axis=1)
            if sign < 0:
                c = c[:, ::-1]
            quads.append(c)
    corners = np.concatenate(quads)  # (q, 4, 3) integer corner coordinates
    flat = corners.reshape(-1, 3)
    key = (flat[:, 0] * (shape[1] + 1) + flat[:, 1]) * (shape[2] + 1) + flat[:, 2]
    unique, inverse = np.unique(key, return_inverse=True)
    q = inverse.reshape(-1, 4)
    faces = np.concatenate((q[:, [0, 1, 2]], q[:, [0, 2, 3]]))
    first = np.zeros(len(unique), dtype=np.int64)
    first[inverse] = np.arange(len(flat))
    verts = (flat[first] - 1) * np.asarray(spacing, dtype=np.float64) + np.asarray(origin)
    return trimesh.Trimesh(verts.astype(np.float64), faces, process=False)


def _f32(v):
    """Round to float32 values, so that a PLY file (float32) holds them exactly."""
    return np.asarray(v, dtype=np.float32).astype(np.float64)


def _digital_ball(radius):
    r = int(np.ceil(radius))
    g = np.arange(-r, r) + 0.5
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    return x * x + y * y + z * z <= radius * radius


def noisy_icosphere(subdivisions=3, noise=0.02, seed=0):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    v = m.vertices + rng.normal(scale=noise, size=m.vertices.shape)
    return trimesh.Trimesh(_f32(v), m.faces, process=False)


def voxel_ball(radius=6.3):
    return voxel_surface(_digital_ball(radius), origin=(-np.ceil(radius),) * 3)


def voxel_torus(major=7.0, minor=3.2):
    r = int(np.ceil(major + minor)) + 1
    g = np.arange(-r, r) + 0.5
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    mask = (np.sqrt(x * x + y * y) - major) ** 2 + z * z <= minor * minor
    return voxel_surface(mask, origin=(-r, -r, -r))


def noisy_box(subdivisions=3, noise=0.02, seed=0):
    m = trimesh.creation.box()
    for _ in range(subdivisions):
        m = m.subdivide()
    m.merge_vertices()
    rng = np.random.default_rng(seed)
    v = m.vertices.copy()
    # noise only on the face interiors, so the creases stay straight
    interior = np.abs(np.abs(v) - 0.5) > 1e-9
    flat = interior.sum(axis=1) == 2  # on one face, not on an edge
    normal_axis = np.argmin(interior, axis=1)
    bump = rng.normal(scale=noise, size=len(v))
    v[flat, normal_axis[flat]] += bump[flat]
    return trimesh.Trimesh(_f32(v), m.faces, process=False)


def seam_sphere(subdivisions=2, noise=0.03, seed=1):
    """
    A noisy icosphere split at the seam of a longitude/latitude UV map: every face
    that straddles longitude 180 degrees gets its own copies of the vertices on the
    far side, with u shifted by 1, so the mesh has duplicated vertices along a
    closed seam and is watertight only after welding.
    """
    m = noisy_icosphere(subdivisions, noise, seed)
    v = m.vertices
    u = np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi) + 0.5
    w = np.arccos(np.clip(v[:, 2] / np.linalg.norm(v, axis=1), -1, 1)) / np.pi
    faces = np.array(m.faces)
    fu = u[faces]
    straddle = fu.max(axis=1) - fu.min(axis=1) > 0.5
    low = straddle[:, None] & (fu < 0.5)
    dup = np.unique(faces[low])
    new_index = np.full(len(v), -1, dtype=np.int64)
    new_index[dup] = len(v) + np.arange(len(dup))
    faces[low] = new_index[faces[low]]
    vertices = np.vstack((v, v[dup]))
    uv = np.column_stack((np.concatenate((u, u[dup] + 1.0)), np.concatenate((w, w[dup]))))
    visual = trimesh.visual.TextureVisuals(uv=_f32(uv))
    return trimesh.Trimesh(vertices, faces, visual=visual, process=False)


def two_bodies():
    """A noisy icosphere and a noisy box beside it: two closed bodies in one mesh."""
    a = noisy_icosphere(2, 0.02, seed=3)
    b = noisy_box(2, 0.02, seed=4)
    b = trimesh.Trimesh(_f32(b.vertices + [2.0, 0.0, 0.0]), b.faces, process=False)
    return trimesh.Trimesh(np.vstack((a.vertices, b.vertices)),
                           np.vstack((a.faces, b.faces + len(a.vertices))), process=False)


def pixel_outline(mask):
    """
    Closed stair-stepped outline of a row- and column-convex pixel mask.

    Points are the pixel corners along the outline, one per pixel edge, in
    counter-clockwise order; pixel (i, j) spans [j, j+1] x [i, i+1].

    Returns
    -------
    points : (p, 2) float64
    """
    mask = np.asarray(mask, dtype=bool)
    rows = np.flatnonzero(mask.any(axis=1))
    x0 = np.argmax(mask[rows], axis=1)
    x1 = mask.shape[1] - np.argmax(mask[rows, ::-1], axis=1)
    # right side going up, then left side going down: corners of the staircase
    right = np.stack((np.column_stack((x1, rows)), np.column_stack((x1, rows + 1))), axis=1)
    left = np.stack((np.column_stack((x0, rows + 1)), np.column_stack((x0, rows))), axis=1)
    corners = np.concatenate((right.reshape(-1, 2), left[::-1].reshape(-1, 2)))
    # drop repeats, then put a point on every unit step
    keep = np.any(corners != np.roll(corners, 1, axis=0), axis=1)
    corners = corners[keep]
    nxt = np.roll(corners, -1, axis=0)
    steps = np.abs(nxt - corners).sum(axis=1)
    t = np.concatenate([np.arange(s) / s for s in steps]) if len(steps) else np.zeros(0)
    start = np.repeat(corners, steps, axis=0)
    delta = np.repeat(nxt - corners, steps, axis=0)
    return (start + t[:, None] * delta).astype(np.float64)


def _path_from_loops(loops, closed):
    vertices, entities, start = [], [], 0
    for pts, c in zip(loops, closed):
        idx = np.arange(start, start + len(pts))
        if c:
            idx = np.append(idx, start)
        entities.append(Line(points=idx))
        vertices.append(np.asarray(pts, dtype=np.float64))
        start += len(pts)
    return Path2D(entities=entities, vertices=np.vstack(vertices), process=False)


def pixel_disk(radius=9.5):
    r = int(np.ceil(radius))
    g = np.arange(-r, r) + 0.5
    x, y = np.meshgrid(g, g)
    pts = pixel_outline(x * x + y * y <= radius * radius) - r
    return _path_from_loops([pts], [True])


def noisy_polyline(n=200, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, np.pi, n)
    y = np.sin(x)
    y[1:-1] += rng.normal(scale=noise, size=n - 2)
    return _path_from_loops([_f32(np.column_stack((x, y)))], [False])


#: name -> (factory, file name)
SAMPLES = {
    "noisy_icosphere": (noisy_icosphere, "noisy_icosphere.ply"),
    "voxel_ball": (voxel_ball, "voxel_ball.ply"),
    "voxel_torus": (voxel_torus, "voxel_torus.ply"),
    "noisy_box": (noisy_box, "noisy_box.ply"),
    "pixel_disk": (pixel_disk, "pixel_disk.dxf"),
    "noisy_polyline": (noisy_polyline, "noisy_polyline.dxf"),
    "seam_sphere": (seam_sphere, "seam_sphere.obj"),
    "two_bodies": (two_bodies, "two_bodies.ply"),
}


def potts_sample():
    return potts_grains((32, 32, 32), seeds=24, sweeps=40, seed=0, backend="numpy")


def label_ball(radius=6.5, size=16):
    c = (size - 1) / 2
    i, j, k = np.indices((size, size, size))
    return ((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2 <= radius ** 2).astype(np.int32)


def t_junction(size=12):
    lab = np.zeros((size, size, size), dtype=np.int32)
    lab[:, size // 2:, :] = 1
    lab[size // 2:, size // 2:, :] = 2
    return lab


def checkerboard():
    return (np.indices((2, 2, 2)).sum(axis=0) % 2).astype(np.int32)


#: label volumes: name -> (factory, file name)
LABEL_SAMPLES = {
    "potts_grains": (potts_sample, "potts_grains.npy"),
    "label_ball": (label_ball, "label_ball.npy"),
    "t_junction": (t_junction, "t_junction.npy"),
    "checkerboard": (checkerboard, "checkerboard.npy"),
}


def load_sample(name):
    """A sample geometry by name (made in memory, the same as the bundled file)."""
    if name in LABEL_SAMPLES:
        return LABEL_SAMPLES[name][0]()
    if name not in SAMPLES:
        raise ValueError(f"unknown sample {name!r}: choose one of "
                         f"{', '.join(list(SAMPLES) + list(LABEL_SAMPLES))}")
    return SAMPLES[name][0]()


def write_samples(folder):
    """Write every sample into ``folder``; returns {name: path}."""
    os.makedirs(folder, exist_ok=True)
    out = {}
    for name, (factory, filename) in SAMPLES.items():
        path = os.path.join(folder, filename)
        if filename.endswith(".obj"):
            _write_obj_with_uv(factory(), path)
        else:
            factory().export(path)
        out[name] = path
    for name, (factory, filename) in LABEL_SAMPLES.items():
        path = os.path.join(folder, filename)
        np.save(path, factory())
        out[name] = path
    return out


def _write_obj_with_uv(mesh, path):
    """OBJ with positions and UVs (17 digits, exact) and no material file."""
    v = np.asarray(mesh.vertices)
    uv = np.asarray(mesh.visual.uv)
    f = np.asarray(mesh.faces) + 1
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]
    lines += [f"vt {a!r} {b!r}" for a, b in uv.tolist()]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in f.tolist()]
    with open(path, "w") as fh:
        fh.write("# seam-split sample written by trimesh_conserve.samples\n")
        fh.write("\n".join(lines) + "\n")
