"""
Stand-ins, built in code, for the real meshes of ``../shared/meshes`` that the tests
read, so that a clone without that folder runs the same tests (the real files are
not ours to copy). Each has what its original is used for:

* ``fandisk.obj``: a CAD part with sharp creases (an extruded plate with a round
  notch, subdivided): flat faces, a curved face, 90 degree creases and corners;
* ``featuretype.STL``: a flat-faced part with holes and long thin triangles (a plate
  with two round holes, extruded, not subdivided), float32 in STL;
* ``torus.STL``: a closed surface of genus 1, float32 in STL;
* ``bunny.ply``: a scan-like open surface: a noisy sphere with holes, loose debris,
  and duplicated faces (edges with three faces, run twice in one direction);
* ``suzanne.ply``: an open surface split at a UV seam (duplicated vertices);
* ``quadknot.obj``: a closed genus-1 surface split at its UV seams, quads
  triangulated on load;
* ``rabbit.obj``: nine closed bodies in one file;
* ``2D/wrench.dxf``: a drawing of two closed loops made of arcs and lines.

Files are written once per test session to a temporary folder and read back with
trimesh, as the originals are.
"""

import atexit
import os
import shutil
import tempfile

import numpy as np
import trimesh
from trimesh.path.entities import Arc, Line

_FOLDER = None


def _folder():
    global _FOLDER
    if _FOLDER is None:
        _FOLDER = tempfile.mkdtemp(prefix="tc-standins-")
        atexit.register(shutil.rmtree, _FOLDER, True)
        os.makedirs(os.path.join(_FOLDER, "2D"))
    return _FOLDER


def _slab(profile, height):
    """A prism over a convex 2-D profile (counter-clockwise): flat caps as fans."""
    k = len(profile)
    v = np.concatenate((np.column_stack((profile, np.zeros(k))),
                        np.column_stack((profile, np.full(k, height)))))
    i = np.arange(1, k - 1)
    bottom = np.column_stack((np.zeros(k - 2, int), i + 1, i))
    top = np.column_stack((np.full(k - 2, k), k + i, k + i + 1))
    j = np.arange(k)
    n = (j + 1) % k
    sides = np.concatenate((np.column_stack((j, n, k + n)), np.column_stack((j, k + n, k + j))))
    return trimesh.Trimesh(v, np.concatenate((bottom, top, sides)))


def _fandisk():
    """A slab with two sharp corners and one round end, subdivided."""
    t = np.linspace(-np.pi / 2, np.pi / 2, 25)
    profile = np.concatenate(([[-2.0, 1.0], [-2.0, -1.0]],
                              np.column_stack((np.cos(t), np.sin(t)))))
    m = _slab(profile, 1.2)
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=0.25)
    return trimesh.Trimesh(v, f)


def _featuretype():
    """A thick ring: flat faces with long thin triangles, a hole, creased rims."""
    return trimesh.creation.annulus(0.6, 1.5, 0.5, sections=40)


def _torus():
    return trimesh.creation.torus(1.0, 0.3, major_sections=96, minor_sections=44)


def _bunny():
    rng = np.random.default_rng(7)
    m = trimesh.creation.icosphere(5)
    m.vertices += rng.normal(scale=0.002, size=m.vertices.shape)
    centers = m.triangles_center
    keep = np.ones(len(m.faces), dtype=bool)
    for c in ((0, 0, -1), (0.6, 0.0, 0.8), (-0.7, 0.7, 0.0)):
        c = np.asarray(c, dtype=float) / np.linalg.norm(c)
        keep &= np.linalg.norm(centers - c, axis=1) > 0.18
    body = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
    body.remove_unreferenced_vertices()
    parts = [body]
    for _ in range(5):  # loose debris: single triangles and small patches
        tri = rng.normal(scale=0.02, size=(3, 3)) + rng.uniform(-1.4, 1.4, size=3)
        parts.append(trimesh.Trimesh(tri, [[0, 1, 2]], process=False))
    scan = trimesh.util.concatenate(parts)
    dup = rng.choice(len(body.faces), size=12, replace=False)
    faces = np.concatenate((scan.faces, body.faces[dup]))
    return trimesh.Trimesh(scan.vertices, faces, process=False)


def _seam(vertices, faces, seam):
    """Duplicate the vertices ``seam`` for the faces whose centre has x > 0."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces).copy()
    remap = np.arange(len(v))
    remap[seam] = len(v) + np.arange(len(seam))
    side = v[f].mean(axis=1)[:, 0] > 0
    f[side] = remap[f[side]]
    return np.concatenate((v, v[seam])), f


def _uv(v):
    """Spherical UVs, the seam at x = 0, y > 0 (duplicated vertices get their own)."""
    u = (np.arctan2(v[:, 0], v[:, 1]) / (2 * np.pi)) % 1.0
    w = np.arccos(np.clip(v[:, 2] / np.linalg.norm(v, axis=1), -1, 1)) / np.pi
    return np.column_stack((u, w))


def _suzanne():
    m = trimesh.creation.icosphere(3)
    keep = m.triangles_center[:, 2] > -0.2
    h = trimesh.Trimesh(m.vertices, m.faces[keep])
    h.remove_unreferenced_vertices()
    seam = np.flatnonzero((np.abs(h.vertices[:, 0]) < 1e-9) & (h.vertices[:, 1] > 0))
    v, f = _seam(h.vertices, h.faces, seam)
    uv = _uv(v)
    uv[len(h.vertices):, 0] = 1.0  # the duplicates: the other side of the seam
    return trimesh.Trimesh(v, f, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))


def _quadknot_obj(path):
    """A torus as a UV grid with its seam vertices duplicated, written as quads."""
    nu, nv, R, r = 48, 16, 1.0, 0.35
    u = np.linspace(0, 2 * np.pi, nu + 1)
    w = np.linspace(0, 2 * np.pi, nv + 1)
    U, W = np.meshgrid(u, w, indexing="ij")
    xyz = np.stack(((R + r * np.cos(W)) * np.cos(U), (R + r * np.cos(W)) * np.sin(U),
                    r * np.sin(W)), axis=-1).reshape(-1, 3)
    xyz[np.abs(xyz) < 1e-12] = 0.0
    uv = np.column_stack((U.ravel() / (2 * np.pi), W.ravel() / (2 * np.pi)))
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1) + 1
    q = np.stack((idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]), axis=-1)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in xyz]
    lines += [f"vt {a:.17g} {b:.17g}" for a, b in uv]
    lines += ["f " + " ".join(f"{i}/{i}" for i in quad) for quad in q.reshape(-1, 4)]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def _rabbit():
    parts = []
    for k in range(9):
        b = trimesh.creation.icosphere(2, radius=0.3 + 0.03 * k)
        b.apply_translation([(k % 3) * 1.0, (k // 3) * 1.0, 0.1 * k])
        parts.append(b)
    return trimesh.util.concatenate(parts)


def _wrench():
    """Two closed loops: a slot outline of two arcs and two lines, and a round hole."""
    vertices = np.array([[0.0, 0.0], [4.0, 0.0], [5.0, 1.0], [4.0, 2.0], [0.0, 2.0],
                         [-1.0, 1.0], [3.6, 1.0], [4.0, 1.4], [4.4, 1.0]])
    entities = [Line([0, 1]), Arc([1, 2, 3]), Line([3, 4]), Arc([4, 5, 0]),
                Arc([6, 7, 8], closed=True)]
    return trimesh.path.Path2D(entities=entities, vertices=vertices)


_WRITERS = {
    "fandisk.obj": lambda p: _fandisk().export(p),
    "featuretype.STL": lambda p: _featuretype().export(p),
    "torus.STL": lambda p: _torus().export(p),
    "bunny.ply": lambda p: _bunny().export(p),
    "suzanne.ply": lambda p: _suzanne().export(p),
    "quadknot.obj": _quadknot_obj,
    "rabbit.obj": lambda p: _rabbit().export(p),
    "2D/wrench.dxf": lambda p: _wrench().export(p),
}

#: the names a stand-in exists for
NAMES = tuple(_WRITERS)


def path(name):
    """The file of the stand-in for ``name``, written on first use."""
    out = os.path.join(_folder(), name)
    if not os.path.exists(out):
        _WRITERS[name](out)
    return out
