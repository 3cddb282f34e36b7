"""
Label volumes in chunks: the interfaces of one box of voxels with global vertex ids,
chunk files, and the stitched mesh (:func:`trimesh_conserve.smooth_labels` runs the
whole job on Dask).

**Faces belong to one chunk.** The interface quad in the grid plane ``t`` along axis
``a`` that covers ``[u, u+1] x [v, v+1]`` along the other two belongs to the voxel
``(clip(t, 0, n_a - 1), u, v)`` (in the axis order), and so to the chunk holding that
voxel: the chunks' faces partition the mesh, with no duplicate and no gap.

**Extraction is local.** A chunk is extracted from its voxels and a halo of two
voxels on every side (:func:`interfaces_from_labels` on that block): the triangles
of a quad and the copies of a corner where a region touches itself depend only on
the voxels around that quad or corner, and whether a neck gets a middle vertex also
on the quads beside it (a quad holds one at most), whose corners reach two voxels
out. The halo holds all of them; the faces its own border adds are not the chunk's.

**Global vertex ids** come from the lattice: a vertex at grid position ``x`` (whole
numbers, or halves for the middle of a neck) has the id ``8 * flat(2 x) + rank``,
``flat`` over the doubled grid and ``rank`` its place among the copies at that
position, ordered by the smallest key of the quads around each. Every chunk that
holds a vertex sees all its quads, so all give it the same id without talking.

**A chunk moves only its own vertices**: those whose every face is its own. Every
move of the region smoothers keeps the volume its faces enclose with every region,
so each region's volume, the sum over the chunks, cannot change.

The chunk files are in :mod:`.chunkfiles`.
"""

import numpy as np

from .extract import interfaces_from_labels

__all__ = ["HALO", "halo", "chunk_interfaces", "chunk_boxes"]


def chunk_boxes(shape, size, offset=0):
    """
    The boxes ``(lo, hi)`` (voxel index ranges, hi exclusive) of a decomposition of a
    grid into chunks of ``size`` voxels per axis, the first cut at ``offset`` (the
    chunks of a shifted decomposition start at ``offset - size``, clipped).
    """
    size = np.broadcast_to(np.asarray(size, dtype=np.int64), (3,))
    offset = np.broadcast_to(np.asarray(offset, dtype=np.int64), (3,))
    cuts = []
    for n, s, o in zip(shape, size, offset):
        c = np.arange(int(o % s) if o % s else int(s), int(n), int(s))
        cuts.append(np.r_[0, c, n].astype(np.int64))
    boxes = []
    for i in range(len(cuts[0]) - 1):
        for j in range(len(cuts[1]) - 1):
            for k in range(len(cuts[2]) - 1):
                lo = (cuts[0][i], cuts[1][j], cuts[2][k])
                hi = (cuts[0][i + 1], cuts[1][j + 1], cuts[2][k + 1])
                boxes.append((tuple(int(x) for x in lo), tuple(int(x) for x in hi)))
    return boxes


#: voxels read around a chunk's box: a neck's middle vertex depends on the corners of
#: the quads next to the neck's own, whose voxels reach two voxels out
HALO = 2


def halo(lo, hi, shape):
    """The block ``(start, stop)`` a chunk reads: its box and ``HALO`` voxels around."""
    start = tuple(max(int(a) - HALO, 0) for a in lo)
    stop = tuple(min(int(b) + HALO, int(n)) for b, n in zip(hi, shape))
    return start, stop


def chunk_interfaces(block, start, lo, hi, shape, spacing, origin, outside=-1):
    """
    The interface faces of one chunk, with global vertex ids.

    Parameters
    ----------
    block : (bx, by, bz) int
      The labels of the chunk's box and ``HALO`` voxels around it (:func:`halo`).
    start : (3,) int
      The grid index of ``block[0, 0, 0]``.
    lo, hi : (3,) int
      The chunk's box of voxels (``hi`` exclusive).
    shape : (3,) int
      The whole grid's shape.
    spacing, origin : (3,) float
      Voxel size and the corner of voxel (0, 0, 0).

    Returns
    -------
    vertices : (m, 3) float
      World coordinates of the vertices of the chunk's faces.
    gid : (m,) int64
      Their global ids.
    faces : (f, 3) int
    regions : (f, 2) int64
      ``(front, back)``.
    own : (m,) bool
      The vertices whose every face is the chunk's: the ones it may move.
    """
    start = np.asarray(start, dtype=np.int64)
    lo, hi = np.asarray(lo, dtype=np.int64), np.asarray(hi, dtype=np.int64)
    shape = np.asarray(shape, dtype=np.int64)
    mesh, regions = interfaces_from_labels(block, outside=outside)
    if len(mesh.faces) == 0:
        return (np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3), np.int64),
                np.zeros((0, 2), np.int64), np.zeros(0, bool))
    f = np.asarray(mesh.faces, dtype=np.int64)
    x2 = np.rint(2.0 * np.asarray(mesh.vertices)).astype(np.int64) + 2 * start  # doubled
    t = x2[f]  # (F, 3 corners, 3 axes), doubled grid positions
    flat = (t[:, 0] == t[:, 1]) & (t[:, 0] == t[:, 2])  # the face's normal axis
    axis = np.argmax(flat, axis=1)
    lower = t.min(axis=1) // 2  # the quad's lower corner (grid)
    plane = t[np.arange(len(f)), 0, axis] // 2
    owner = lower.copy()
    owner[np.arange(len(f)), axis] = np.clip(plane, 0, shape[axis] - 1)
    mine = ((owner >= lo) & (owner < hi)).all(axis=1)
    # quad key: its axis and lower corner on the grid of corners
    cs = shape + 1
    qkey = 3 * ((lower[:, 0] * cs[1] + lower[:, 1]) * cs[2] + lower[:, 2]) + axis
    nv = len(x2)
    least = np.full(nv, np.iinfo(np.int64).max)
    for c in range(3):
        np.minimum.at(least, f[:, c], qkey)
    # rank of each vertex among those at its position, by the least key of its quads
    d2 = 2 * shape + 1
    pos = (x2[:, 0] * d2[1] + x2[:, 1]) * d2[2] + x2[:, 2]
    order = np.lexsort((least, pos))
    first = np.r_[True, pos[order][1:] != pos[order][:-1]]
    group_start = np.maximum.accumulate(np.where(first, np.arange(nv), 0))
    rank = np.zeros(nv, dtype=np.int64)
    rank[order] = np.arange(nv) - group_start
    if nv and rank.max() >= 8:
        raise ValueError("more than 8 vertices at one grid position: not a voxel mesh")
    gid_all = 8 * pos + rank
    # own vertices: no face of another chunk around them, and no copy at their
    # position (coincident copies are held in chunks: the faces of their other side
    # may lie in another chunk, where the faces kept apart are not checked)
    foreign = np.zeros(nv, dtype=bool)
    foreign[f[~mine].reshape(-1)] = True
    group_size = np.diff(np.r_[np.flatnonzero(first), nv])  # copies at each position
    foreign[order] |= np.repeat(group_size, group_size) > 1
    f, regions = f[mine], np.asarray(regions)[mine]
    used, inverse = np.unique(f, return_inverse=True)
    vertices = np.asarray(origin, dtype=np.float64) + 0.5 * x2[used] * np.asarray(
        spacing, dtype=np.float64)
    return (vertices, gid_all[used], inverse.reshape(-1, 3), regions.astype(np.int64),
            ~foreign[used])
