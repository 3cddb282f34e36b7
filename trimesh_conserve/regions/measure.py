"""
Measures of interface meshes with regions: the check of ``regions`` against the
faces, every region's volume (the sigma-sum), every region's closed mesh.
"""

import os

import numpy as np
import trimesh

from ..arrays import unique_rows
from ..kernels import layer
from .chunkfiles import chunked_volumes, load_chunked, run_outside

__all__ = ["check_regions", "region_volumes", "region_meshes"]


def check_regions(mesh, regions, closed=True):
    """
    ``regions`` as an (F, 2) int64 array for ``mesh``, checked.

    Parameters
    ----------
    closed : bool
      Also check that every region's faces close up with consistent orientation:
      each directed edge of a region's boundary is met once in each direction.

    Raises
    ------
    ValueError
      For a shape that does not match the faces, non-integer labels, a face with the
      same label on both sides, or regions whose faces do not close.
    """
    r = np.asarray(regions)
    n_faces = len(mesh.faces)
    if r.ndim != 2 or r.shape != (n_faces, 2):
        raise ValueError(f"`regions` must have shape ({n_faces}, 2), one (front, back) pair "
                         f"per face, got {r.shape}")
    if r.size and not np.issubdtype(r.dtype, np.integer):
        raise ValueError(f"`regions` must hold integer labels, got dtype {r.dtype}")
    r = r.astype(np.int64, copy=False)
    same = np.flatnonzero(r[:, 0] == r[:, 1])
    if len(same):
        raise ValueError(f"{len(same)} faces have the same region on both sides (e.g. face "
                         f"{int(same[0])}, region {int(r[same[0], 0])}): an interface face "
                         "separates two different regions")
    if closed and n_faces and not _closes(np.asarray(mesh.faces, dtype=np.int64), r):
        f = np.asarray(mesh.faces, dtype=np.int64)
        a = f.reshape(-1)
        b = np.roll(f, -1, axis=1).reshape(-1)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        sign = np.where(a < b, 1, -1)
        # back: the face's own orientation, front: reversed
        label = np.concatenate((np.repeat(r[:, 1], 3), np.repeat(r[:, 0], 3)))
        s = np.concatenate((sign, -sign))
        keys = np.column_stack((label, np.tile(lo, 2), np.tile(hi, 2)))
        _, inverse = unique_rows(keys, return_inverse=True)
        total = np.bincount(inverse.reshape(-1), weights=s)
        bad = keys[np.flatnonzero(total[inverse.reshape(-1)] != 0)[0]]
        raise ValueError(
            f"the regions disagree with the faces: region {int(bad[0])} is not closed "
            f"with consistent orientation at the edge {int(bad[1])}-{int(bad[2])} (a "
            "face's front and back swapped, or faces missing)")
    return r


_CHUNK = 1 << 20


def _closes(faces, regions, edge=None):
    """
    True when every region's faces close up with consistent orientation: at every
    edge, the directed half-edges of each region cancel. Checked as two checksums
    per edge (the signed sums of two 30-bit hashes of the labels, exact),
    which any region that does not close breaks but with a chance of about 2^-60;
    the exact check (:func:`check_regions`) runs only to name the edge that fails.
    """
    if edge is None:  # the edge of every half-edge 3 f + k (else as given)
        n = int(faces.max()) + 1
        a = faces.reshape(-1)
        b = faces[:, [1, 2, 0]].reshape(-1)
        _, edge = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_inverse=True)
    return not _open_edges(faces, regions, edge).any()


def _open_edges(faces, regions, edge):
    """Edges (by their index in ``edge``, the edge of every half-edge 3 f + k) where
    some region's half-edges do not cancel (the checksums of :func:`_closes`)."""
    edge = np.ascontiguousarray(edge.reshape(-1))
    bad = np.zeros(int(edge.max()) + 1 if len(edge) else 0, dtype=bool)
    layer("rows").open_edges(np.ascontiguousarray(faces), np.ascontiguousarray(regions),
                             edge, bad)
    return bad


def region_volumes(mesh, regions=None, outside=-1):
    """
    The volume of every region, by the sigma-sum (see the module notes).

    ``mesh`` may also be the folder of a chunked run (:func:`smooth_labels`): its
    chunk files are then read one at a time and their sums added, so that the whole
    mesh is never loaded; ``outside`` is then the run's own unless another is given.

    Each region's cones are taken from its own apex (one of its vertices), which
    changes nothing for a closed region and keeps a small grain's volume exact in a
    large volume; each cone is ``p . ((q - p) x (r - p)) / 6`` with p relative to the
    apex. Faces are summed in pieces, to bound the memory.

    Returns
    -------
    volumes : dict
      ``{label: volume}`` for every label but ``outside``, in increasing order.
    """
    if isinstance(mesh, (str, os.PathLike)):  # the run's own outside, unless another
        return chunked_volumes(mesh, outside=None if outside == -1 else outside)
    r = check_regions(mesh, regions, closed=False)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    labels, inverse = np.unique(r, return_inverse=True)
    inverse = inverse.reshape(r.shape)
    # apex of every region: the first vertex of one of its faces
    apex = np.zeros((len(labels), 3))
    for side in (0, 1):
        apex[inverse[:, side]] = v[f[:, 0]]
    vol = np.zeros(len(labels))
    for lo in range(0, len(f), _CHUNK):
        ff = f[lo:lo + _CHUNK]
        p, q, s = v[ff[:, 0]], v[ff[:, 1]], v[ff[:, 2]]
        area = np.cross(q - p, s - p)
        for side, sign in ((1, 1.0), (0, -1.0)):  # back: +, front: -
            lab = inverse[lo:lo + _CHUNK, side]
            cone6 = np.einsum("ij,ij->i", p - apex[lab], area)  # 6 x the cone
            vol += sign * np.bincount(lab, weights=cone6, minlength=len(labels))
    # divided once: sums of grid-exact terms stay exact (a staircase on a unit grid)
    vol /= 6.0
    return {int(k): float(x) for k, x in zip(labels, vol) if k != outside}


def region_meshes(mesh, regions=None, outside=-1, labels=None):
    """
    Every region's closed boundary as its own mesh, normals pointing out of it.

    Parameters
    ----------
    mesh : trimesh.Trimesh, or the folder of a chunked run
      From a folder (:func:`smooth_labels`), the regions' faces are gathered from
      every chunk file and merged by their global vertex ids, so that a grain that
      spans chunks comes out whole; with ``labels``, only those faces are kept.
    labels : sequence of int, optional
      Only these regions.

    Returns
    -------
    meshes : dict
      ``{label: trimesh.Trimesh}``. Meshes from :func:`interfaces_from_labels` (and
      smoothed from them) are watertight also where a region touches itself across a
      voxel edge or at a corner: the vertices there are split per side.
    """
    if isinstance(mesh, (str, os.PathLike)):  # the run's own outside, unless another
        outside = run_outside(mesh) if outside == -1 else outside
        mesh, regions = load_chunked(mesh, labels=labels)
    r = check_regions(mesh, regions, closed=False)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        return {}
    # a face belongs to its back region as it is, to its front region reversed
    label = np.concatenate((r[:, 1], r[:, 0]))
    tri = np.concatenate((f, f[:, ::-1]))
    keep = label != outside
    if labels is not None:
        keep &= np.isin(label, np.asarray(list(labels), dtype=np.int64))
    label, tri = label[keep], tri[keep]
    order = np.argsort(label, kind="stable")
    label, tri = label[order], tri[order]
    cuts = np.flatnonzero(np.diff(label)) + 1
    starts = np.concatenate(([0], cuts))
    out = {}
    v = np.asarray(mesh.vertices)
    for lab, faces in zip(label[starts], np.split(tri, cuts)):
        used, inverse = np.unique(faces, return_inverse=True)
        out[int(lab)] = trimesh.Trimesh(v[used], inverse.reshape(-1, 3), process=False)
    return out
