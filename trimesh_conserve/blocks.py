"""
Schedules laid out in blocks of space for the compiled sweeps.

A sweep runs its batches one after another (:mod:`trimesh_conserve.schedule`), and
every batch spans the whole mesh: on a mesh larger than the caches, every batch
reads the tables from memory again. A blocked layout cuts space into the cells of
a grid, in up to eight phases by the parity of their coordinates. Every batch is
split by phase, so that a batch of the layout holds the operations of one colour
whose first vertex lies in a cell of one phase, ordered by cell. A compiled sweep
takes the cells of a phase in parallel, each running its part of the phase's
batches one after another while the cell's tables stay in the cache.

That gives what running the layout's batches one after another gives (what the
numpy twins do), because no two cells of one phase are near: every vertex an
operation reads or writes is within one edge of its ends, so within two of its
first vertex, and a layout is taken only if the vertices within two edges of any
vertex lie in cells at most one apart along every axis (two cells of one phase
are two apart along some axis). Otherwise the cells are made larger, and below
``CELL_POINTS`` vertices in all no blocks are made.

A layout has ``order`` and ``offsets`` as a :class:`~trimesh_conserve.schedule.Schedule`
(batch ``k`` is ``order[offsets[k]:offsets[k + 1]]``), ``stages`` (stage ``s`` is the
batches ``stages[s]`` to ``stages[s + 1]``) and ``pieces`` ((batches, m + 1)): the
operations of block ``j`` in batch ``k`` are ``order[pieces[k, j]:pieces[k, j + 1]]``.
An unblocked layout has one stage per batch, cut into ``PIECES`` pieces.
"""

import numpy as np

from .arrays import segment_reduce
from .kernels import layer

__all__ = ["Layout", "unblocked", "cell_grid", "blocked", "without", "PIECES", "CELL_POINTS",
           "MIN_POINTS"]

#: pieces of a batch in an unblocked layout, run in parallel: more than the threads
#: of any machine, so that they share the work evenly
PIECES = 256
#: vertices per cell of a blocked layout, about (their tables stay in the caches:
#: on a 128^3 Voronoi volume the sheet pair operations took 2.5x less time on one
#: thread in cells of 15-30k vertices than unblocked)
CELL_POINTS = 1 << 11
#: meshes of fewer vertices are not blocked (their tables fit in the caches)
MIN_POINTS = 1 << 16


class Layout:
    """A schedule's batches as the compiled sweeps walk them (see the module notes)."""

    def __init__(self, order, offsets, stages, pieces, cells=0):
        self.order = order
        self.offsets = offsets
        self.stages = stages
        self.pieces = pieces
        #: the cells of a blocked layout (0: unblocked)
        self.cells = cells
        for a in (order, offsets, stages, pieces):
            a.flags.writeable = False

    @property
    def n_batches(self):
        return len(self.offsets) - 1

    def __len__(self):
        return len(self.order)


def _pieces(offsets, m):
    """Every batch cut into m pieces of (nearly) equal size: (batches, m + 1)."""
    lo = offsets[:-1, None]
    size = np.diff(offsets)[:, None]
    return lo + (size * np.arange(m + 1)[None, :]) // m


def unblocked(sch, pieces=PIECES):
    """The layout of the schedule ``sch`` as it is: one stage per batch, each cut into
    ``pieces`` pieces."""
    offsets = np.asarray(sch.offsets, dtype=np.int64)
    stages = np.arange(len(offsets), dtype=np.int64)
    return Layout(sch.order, offsets, stages, _pieces(offsets, pieces))


def _spread(c, vv_offsets, vv_indices, rounds):
    """The least and largest of ``c`` within ``rounds`` edges of every vertex."""
    lo = c.copy()
    hi = c.copy()
    for _ in range(rounds):
        lo = np.minimum(lo, segment_reduce(np.minimum, lo[vv_indices], vv_offsets, lo))
        hi = np.maximum(hi, segment_reduce(np.maximum, hi[vv_indices], vv_offsets, hi))
    return lo, hi


def cell_grid(positions, edges, vv_offsets, vv_indices, cell_points=None):
    """
    The cells of a blocked layout: ``(phase, block, m, cells)``, the phase (the parity
    of the cell coordinates, 0-7) and the place among the cells of its phase (``0 ..
    m - 1``) of every vertex's cell, and the number of cells, on the finest grid of cells of about
    ``cell_points`` vertices (``CELL_POINTS`` when None) whose cells of one phase are
    apart: the vertices within two edges of any vertex lie in cells at most one apart
    along every axis. That holds where the cells are more than four times as wide as
    the longest edge along each axis; else it is checked vertex by vertex, and the
    cells are made larger until it holds. None for fewer than ``MIN_POINTS``
    vertices, or when no grid of four cells or more is safe.
    """
    cell_points = CELL_POINTS if cell_points is None else cell_points
    n = len(positions)
    if n < max(MIN_POINTS, 4 * cell_points) or not len(edges):
        return None
    # axis by axis: contiguous columns reduce many times faster than (n, 3) rows
    cols = [np.ascontiguousarray(positions[:, a], dtype=np.float64) for a in range(3)]
    lo = np.array([x.min() for x in cols])
    span = np.array([x.max() for x in cols]) - lo
    if not np.isfinite(span).all():
        return None
    reach = layer("tables").edge_reach(np.ascontiguousarray(positions, dtype=np.float64),
                                        np.ascontiguousarray(edges))
    volume = float(np.prod(np.maximum(span, 1e-300)))
    side = (volume * cell_points / n) ** (1.0 / 3.0)
    while True:
        dims = np.maximum(1, np.floor(span / side)).astype(np.int64)
        if dims.prod() < 4:
            return None
        width = np.where(span > 0, span / dims, 1.0)
        c = np.stack([np.minimum(((cols[a] - lo[a]) / width[a]).astype(np.int64), dims[a] - 1)
                      for a in range(3)], axis=1)
        if all(dims[a] < 3 or width[a] > 4.0 * reach[a]
               or _near(c[:, a], vv_offsets, vv_indices) for a in range(3)):
            break
        side *= 2.0
    half = (dims + 1) // 2
    phase = ((c[:, 0] % 2) * 4 + (c[:, 1] % 2) * 2 + c[:, 2] % 2).astype(np.int8)
    block = (((c[:, 0] // 2) * half[1] + c[:, 1] // 2) * half[2] + c[:, 2] // 2)
    return phase, block.astype(np.int32), int(half.prod()), int(dims.prod())


def _near(c, vv_offsets, vv_indices):
    """True if the values ``c`` within two edges of every vertex differ by at most one."""
    low, high = _spread(c, vv_offsets, vv_indices, 2)
    return bool((high - low).max(initial=0) <= 1)


def blocked(sch, anchor, grid):
    """
    The layout of the schedule ``sch`` in the blocks of ``grid`` (:func:`cell_grid`;
    see the module notes), or :func:`unblocked` when it is None.

    Parameters
    ----------
    sch : Schedule
    anchor : (k_all,) int
      The first vertex of every operation (its vertex, or an edge's first end).
    grid : tuple or None
    """
    if grid is None or not len(sch.order):
        return unblocked(sch)
    phase_of, block_of, m, cells = grid
    order = np.asarray(sch.order)
    nb = sch.n_batches
    colour = np.repeat(np.arange(nb, dtype=np.int64), np.diff(sch.offsets))
    v = np.asarray(anchor)[order]
    # the layout's batch (phase, then colour) and the place of the cell, as one key
    key = (phase_of[v].astype(np.int64) * nb + colour) * m + block_of[v]
    del colour, v
    # the operations of every batch in every cell, counted: the offsets and blocks
    # come from the counts, not from the sorted keys (two gathers of every operation)
    hist = np.bincount(key, minlength=8 * nb * m).reshape(8 * nb, m)
    # sorted by batch, then cell, then place: stable sorts of small integers (radix
    # sorts in numpy), one where the key fits in 16 bits (at 256³, 8.7M pair
    # operations: 110 ms, against 610 ms for two and the gather between them)
    if 8 * nb * m <= 2 ** 16:
        perm = np.argsort(key.astype(np.uint16), kind="stable")
    elif m < 2 ** 15 and 8 * nb < 2 ** 15:
        perm = np.argsort((key % m).astype(np.int16), kind="stable")
        perm = perm[np.argsort((key[perm] // m).astype(np.int16), kind="stable")]
    else:
        perm = np.argsort(key, kind="stable")
    del key
    new_order = order[perm]
    del perm
    sizes = hist.sum(axis=1)
    used = np.flatnonzero(sizes)
    k = len(used)
    offsets = np.zeros(k + 1, dtype=np.int64)
    np.cumsum(sizes[used], out=offsets[1:])
    pieces = np.zeros((k, m + 1), dtype=np.int64)
    np.cumsum(hist[used], axis=1, out=pieces[:, 1:])
    pieces += offsets[:-1, None]
    # a stage per phase: the batches of the layout whose phase is the same
    phase = used // nb
    stages = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1], True]).astype(np.int64)
    return Layout(new_order, offsets, stages, pieces, cells=cells)


def without(lay, out):
    """The layout ``lay`` without the operations where ``out`` (per operation) is
    true: the same batches, stages and blocks, in the same order."""
    keep = ~out[lay.order]
    before = np.zeros(len(keep) + 1, dtype=np.int64)
    np.cumsum(keep, out=before[1:])
    return Layout(np.ascontiguousarray(lay.order[keep]), before[lay.offsets], lay.stages,
                  before[lay.pieces], lay.cells)
