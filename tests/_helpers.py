"""Helpers that tests import (test meshes, the shared mesh folder, markers)."""

import os
import signal

import numpy as np
import pytest
import trimesh

import standins
from trimesh_conserve.kernels import have_numba

def sigint_as_a_terminal():
    """``preexec_fn`` of a child that a test sends SIGINT: the signal at its default,
    as in a user's terminal. A child of a shell's background job inherits SIGINT
    ignored (POSIX), and Python then installs no KeyboardInterrupt handler, so the
    child would run to its end (rc 0) whatever the code under test does."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: the one marker of tests that need the compiled kernels
needs_numba = pytest.mark.skipif(not have_numba(), reason="numba is not installed")

SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "meshes")
#: the project's own bundled samples (always present)
SAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "sample_meshes")


def shared_mesh_path(name):
    """
    Path of a mesh in ../shared/meshes; where that folder is absent (a user's
    clone), the path of its stand-in built in code (:mod:`standins`), or a skip for
    a mesh without one.
    """
    path = os.path.join(SHARED, name)
    if os.path.exists(path):
        return path
    if name in standins.NAMES:
        return standins.path(name)
    pytest.skip(f"{name} not available (../shared/meshes is absent)")


def load_shared(name, **kwargs):
    """A mesh from ../shared/meshes, or from sample_meshes/ for a bundled sample's name."""
    kwargs.setdefault("force", "mesh")
    own = os.path.join(SAMPLES, name)
    if os.path.exists(own):
        return trimesh.load(own, **kwargs)
    return trimesh.load(shared_mesh_path(name), **kwargs)


def noisy_sphere(subdivisions=3, noise=0.2, seed=0):
    """Icosphere with noise of `noise` times the mean edge length."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    scale = noise * m.edges_unique_length.mean()
    return trimesh.Trimesh(m.vertices + rng.normal(scale=scale, size=m.vertices.shape),
                           m.faces, process=False)


def open_hemisphere(subdivisions=3, noise=0.1, seed=0):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    keep = m.vertices[m.faces].mean(axis=1)[:, 2] > 0
    h = trimesh.Trimesh(m.vertices, m.faces[keep], process=True)
    h.remove_unreferenced_vertices()
    rng = np.random.default_rng(seed)
    v = h.vertices.copy()
    boundary = np.zeros(len(v), dtype=bool)
    edges = np.sort(h.edges, axis=1)
    u, c = np.unique(edges, axis=0, return_counts=True)
    boundary[u[c == 1].ravel()] = True
    scale = noise * h.edges_unique_length.mean()
    v[~boundary] += rng.normal(scale=scale, size=(int((~boundary).sum()), 3))
    return trimesh.Trimesh(v, h.faces, process=False)


def sheet_reference(vertices, faces, regions):
    """The local orientation of the sheet at every face (computed here, apart from
    the kernels): the sum over its corners of the area vectors of their faces with
    the same label pair, each turned to the face's orientation."""
    v = np.asarray(vertices)
    A = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    lo, hi = regions.min(axis=1), regions.max(axis=1)
    turn = np.where(regions[:, 0] == lo, 1.0, -1.0)  # to the (lo, hi) orientation
    corner = faces.ravel()
    f = np.repeat(np.arange(len(faces)), 3)
    _, group = np.unique(np.column_stack((corner, lo[f], hi[f])), axis=0,
                         return_inverse=True)
    group = group.reshape(-1)
    ring = np.zeros((group.max() + 1, 3))
    np.add.at(ring, group, turn[f, None] * A[f])
    ref = np.zeros_like(A)
    np.add.at(ref, f, ring[group] * turn[f, None])
    return ref


def noisy_copy(mesh, amount=0.25, seed=0):
    """Noise of ``amount`` mean edge lengths along the vertex normals (seeded)."""
    rng = np.random.default_rng(seed)
    el = mesh.edges_unique_length.mean()
    d = mesh.vertex_normals * rng.normal(0.0, amount * el, (len(mesh.vertices), 1))
    return trimesh.Trimesh(mesh.vertices + d, mesh.faces, process=False)


def surface_distance(a, clean):
    """Symmetric mean surface distance, in mean edge lengths of the clean mesh."""
    _, d1, _ = trimesh.proximity.closest_point(clean, a.vertices)
    _, d2, _ = trimesh.proximity.closest_point(a, clean.vertices)
    return 0.5 * (d1.mean() + d2.mean()) / clean.edges_unique_length.mean()


def taubin_best(noisy, clean, counts=range(1, 51)):
    """trimesh's Taubin filter at its best iteration count: the distance it reaches."""
    best = np.inf
    for n in counts:
        m = noisy.copy()
        trimesh.smoothing.filter_taubin(m, lamb=0.5, nu=0.53, iterations=n)
        best = min(best, surface_distance(m, clean))
    return best
