"""
Independent batches of local operations.

A sweep visits every local operation once, "in some order" (thesis section 3.1):
any order conserves. To vectorise without losing exactness, operations are grouped
into batches whose members touch disjoint neighbourhoods, so that running a batch
at once (numpy) or in parallel (numba ``prange``) gives exactly what running its
members one after another would. Batches then run one after another
(Gauss-Seidel style). Both backends use the same batches.

* Node batches: no two vertices of a batch are equal or adjacent.
* Edge batches: no end point of one edge is equal or adjacent to an end point of
  another edge of the batch.

Surfaces are coloured greedily: every operation takes the smallest colour that no
conflicting operation coloured before it has. With numba this is one compiled pass
in index order (cache-friendly). Without numba the colours come from vectorised
Jones-Plassmann rounds with fixed pseudo-random priorities (every round, the
operations whose priority beats that of every uncoloured conflicting operation take
the smallest free colour, found with 64-bit masks), which equal greedy colouring in
decreasing-priority order. Either way the schedule is fixed for a given mesh and
environment, and both kernel backends use the same one; the two colourings differ,
so an environment without numba visits the operations in another (equally
conserving) order. Curves use arithmetic phases
along each loop, with the remainder of a closed loop in phases of its own.
"""

import numpy as np

from .arrays import edge_color_words as _edge_words
from .kernels import layer
from .tables import GUARD_REACH

__all__ = ["Schedule", "node_schedule", "edge_schedule", "curve_node_schedule",
           "curve_edge_schedule", "edge_color_words"]


class Schedule:
    """
    Operations grouped into independent batches.

    Attributes
    ----------
    order : (k,) int32 (int64 beyond 2**31 operations)
      Operation indices sorted by batch.
    offsets : (b + 1,) int64
      Batch ``j`` is ``order[offsets[j]:offsets[j + 1]]``.
    colors : (k_all,) int32
      Batch of every operation (colours renumbered 0..b-1 in order), -1 for
      operations that are not scheduled.
    """

    def __init__(self, colors):
        colors = np.asarray(colors)
        active = np.flatnonzero(colors >= 0)
        # renumber the colours in use 0..b-1, keeping their order
        c = colors[active]
        present = np.bincount(c, minlength=1) > 0 if len(c) else np.zeros(0, bool)
        small = np.int16 if int(present.sum()) < 2 ** 15 else np.int64
        rank = (np.cumsum(present) - 1).astype(small)
        dense = rank[c] if len(c) else np.zeros(0, small)  # small: a big mesh's temporaries
        del c
        # a stable sort of small integers is a radix sort in numpy
        # 32-bit operation indices where they fit (they are read once per operation)
        wide = np.int32 if len(colors) < 2 ** 31 - 1 else np.int64
        order = active[np.argsort(dense, kind="stable")].astype(wide)
        del active
        counts = (np.bincount(dense, minlength=int(present.sum())) if len(dense)
                  else np.zeros(0, np.int64))
        offsets = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        self._n = len(colors)
        self.order = order
        self.offsets = offsets
        for a in (self.order, self.offsets):
            a.flags.writeable = False

    @property
    def colors(self):
        """(k_all,) int32: the batch of every operation, -1 where none (made when
        asked for, from ``order`` and ``offsets``: a sweep does not read it)."""
        out = np.full(self._n, -1, dtype=np.int32)
        out[self.order] = np.repeat(np.arange(self.n_batches, dtype=np.int32),
                                    np.diff(self.offsets))
        out.flags.writeable = False
        return out

    @property
    def n_batches(self):
        return len(self.offsets) - 1

    def batches(self):
        """Iterate over the batches as arrays of operation indices."""
        for j in range(self.n_batches):
            yield self.order[self.offsets[j]:self.offsets[j + 1]]

    def __len__(self):
        return len(self.order)


def node_schedule(table, movable, backend="auto"):
    """
    Batches of vertices, no two of a batch equal or adjacent.

    Colours are those of greedy colouring: in index order when compiled (numba),
    in a fixed pseudo-random priority order by vectorised Jones-Plassmann rounds
    otherwise.

    Parameters
    ----------
    table : SurfaceTable
    movable : (n,) bool
      Vertices that get an operation.
    backend : {"auto", "numba", "numpy"}

    Returns
    -------
    schedule : Schedule
      Operations are vertex indices.
    """
    active = np.ascontiguousarray(movable, dtype=bool)
    k = layer("colour", backend)
    return Schedule(k.color_nodes(active, table.vv_offsets, table.vv_indices))


def edge_schedule(table, active, backend="auto"):
    """
    Batches of edges; no end point of one edge of a batch is equal or adjacent to
    an end point of another.

    Parameters
    ----------
    table : SurfaceTable
    active : (e,) bool
      Edges that get an operation.
    backend : {"auto", "numba", "numpy"}

    Returns
    -------
    schedule : Schedule
      Operations are edge indices into ``table.edges``.
    """
    edges = table.edges
    active = np.ascontiguousarray(active, dtype=bool)
    e0 = np.ascontiguousarray(edges[:, 0])
    e1 = np.ascontiguousarray(edges[:, 1])
    k = layer("colour", backend)
    colors = k.color_edges(active, e0, e1, table.vv_offsets, table.vv_indices)
    del e0, e1, active
    return Schedule(colors)


def edge_color_words(table):
    """64-bit words enough for every greedy edge colour (bound: conflicting edges)."""
    e = table.edges
    return _edge_words(e[:, 0], e[:, 1], table.vv_offsets, table.vv_indices)


def _curve_phases(curves, active, stride):
    """
    Arithmetic phases of windows along curves.

    Window ``k`` of a curve starts at the point of local index ``k``; windows whose
    start differs by at least ``stride`` around the loop are independent. For a closed
    loop of ``n`` points with ``n >= 2 * stride``, phase = ``k mod stride`` for
    ``k < stride * (n // stride)``, and each remaining window gets a phase of its own
    (``stride``, ``stride + 1``, ...). Shorter closed loops get one phase per window.
    """
    local = curves.local_index
    size = curves.sizes[curves.curve_of_point]
    closed = curves.closed[curves.curve_of_point]
    q = size // stride
    regular = (~closed) | ((q >= 2) & (local < q * stride))
    phase = np.where(regular, local % stride, np.where(q >= 2, stride + local - q * stride, local))
    return Schedule(np.where(active, phase, -1))


def curve_node_schedule(curves, active):
    """
    Phases for single-node windows ``(prev, k, next)``, keyed by the moved point.

    The guard reads ``GUARD_REACH + 1`` points on either side, so points in one
    phase are ``GUARD_REACH + 2`` apart: nothing an operation reads moves in its batch.

    Returns
    -------
    schedule : Schedule
      Operations are point indices.
    """
    return _curve_phases(curves, active, GUARD_REACH + 2)


def curve_edge_schedule(curves, active):
    """
    Phases for edge windows ``(k - 1, k, k + 1, k + 2)``, keyed by the first moved
    point ``k``.

    An operation writes ``k, k + 1`` and (with the guard) reads ``GUARD_REACH + 1``
    points on either side, so windows in one phase start ``GUARD_REACH + 3`` apart.

    Returns
    -------
    schedule : Schedule
      Operations are point indices of the first moved point.
    """
    return _curve_phases(curves, active, GUARD_REACH + 3)
