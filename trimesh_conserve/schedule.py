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

Surfaces are coloured with a vectorised Jones-Plassmann scheme: every round, the
operations whose fixed pseudo-random priority beats that of every uncoloured
conflicting operation take the smallest colour that no coloured conflicting
operation has (a 64-bit mask per vertex). Curves use arithmetic phases along each
loop, with the remainder of a closed loop in phases of its own.
"""

import numpy as np

__all__ = ["Schedule", "node_schedule", "edge_schedule", "curve_node_schedule",
           "curve_edge_schedule"]

_SEED = 20010301


class Schedule:
    """
    Operations grouped into independent batches.

    Attributes
    ----------
    order : (k,) int64
      Operation indices sorted by batch.
    offsets : (b + 1,) int64
      Batch ``j`` is ``order[offsets[j]:offsets[j + 1]]``.
    colors : (k_all,) int64
      Batch of every operation, -1 for operations that are not scheduled.
    """

    def __init__(self, colors):
        colors = np.asarray(colors, dtype=np.int64)
        active = np.flatnonzero(colors >= 0)
        # renumber colours 0..b-1 in order of first appearance of the sorted values
        used, dense = np.unique(colors[active], return_inverse=True)
        order = active[np.argsort(dense, kind="stable")]
        counts = np.bincount(dense, minlength=len(used)) if len(active) else np.zeros(0, np.int64)
        offsets = np.zeros(len(used) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        out = np.full(len(colors), -1, dtype=np.int64)
        out[active] = dense
        self.colors = out
        self.order = order
        self.offsets = offsets
        for a in (self.colors, self.order, self.offsets):
            a.flags.writeable = False

    @property
    def n_batches(self):
        return len(self.offsets) - 1

    def batches(self):
        """Iterate over the batches as arrays of operation indices."""
        for j in range(self.n_batches):
            yield self.order[self.offsets[j]:self.offsets[j + 1]]

    def __len__(self):
        return len(self.order)


def _segment_reduce(ufunc, values, offsets, empty):
    """``ufunc.reduceat`` over CSR segments, with ``empty`` for empty segments."""
    n = len(offsets) - 1
    out = np.full(n, empty, dtype=values.dtype)
    if len(values) == 0:
        return out
    nonempty = offsets[1:] > offsets[:-1]
    starts = offsets[:-1][nonempty]
    out[nonempty] = ufunc.reduceat(values, starts)
    return out


def _lowest_zero_bit(mask):
    """Index of the lowest zero bit of every uint64, 64 where there is none."""
    free = ~mask
    low = free & (~free + np.uint64(1))
    out = np.full(len(mask), 64, dtype=np.int64)
    nz = low != 0
    # exact for powers of two
    out[nz] = np.frexp(low[nz].astype(np.float64))[1] - 1
    return out


def _jones_plassmann(n_ops, incident, conflict_max, conflict_or, active):
    """
    Generic vectorised Jones-Plassmann colouring.

    ``incident(values)`` reduces per-operation values to per-vertex values,
    ``conflict_max(vertex_values)`` returns for each operation the maximum over the
    vertices it conflicts through, and ``conflict_or`` the bitwise or.
    """
    rng = np.random.default_rng(_SEED)
    priority = rng.permutation(n_ops).astype(np.int64)
    colors = np.full(n_ops, -1, dtype=np.int64)
    remaining = active.copy()
    overflow = 64
    while remaining.any():
        pr = np.where(remaining, priority, -1)
        best = conflict_max(incident(pr, np.maximum, -1))
        chosen = remaining & (pr >= best)
        if not chosen.any():  # cannot happen with distinct priorities
            raise RuntimeError("colouring made no progress")
        bits = np.zeros(n_ops, dtype=np.uint64)
        done = colors >= 0
        bits[done & (colors < 64)] = np.left_shift(
            np.uint64(1), colors[done & (colors < 64)].astype(np.uint64))
        forbidden = conflict_or(incident(bits, np.bitwise_or, np.uint64(0)))
        c = _lowest_zero_bit(forbidden[chosen])
        full = c >= 64
        if full.any():
            c[full] = overflow
            overflow += 1
        colors[chosen] = c
        remaining &= ~chosen
    return colors


def node_schedule(table, movable):
    """
    Batches of vertices, no two of a batch equal or adjacent.

    Parameters
    ----------
    table : SurfaceTable
    movable : (n,) bool
      Vertices that get an operation.

    Returns
    -------
    schedule : Schedule
      Operations are vertex indices.
    """
    off, idx = table.vv_offsets, table.vv_indices

    def incident(values, ufunc, empty):
        return values  # one operation per vertex

    def conflict(vertex_values, ufunc, empty):
        return ufunc(vertex_values, _segment_reduce(ufunc, vertex_values[idx], off, empty))

    colors = _jones_plassmann(
        table.n_vertices,
        incident,
        lambda v: conflict(v, np.maximum, -1),
        lambda v: conflict(v, np.bitwise_or, np.uint64(0)),
        np.asarray(movable, dtype=bool),
    )
    return Schedule(colors)


def edge_schedule(table, active):
    """
    Batches of edges; no end point of one edge of a batch is equal or adjacent to
    an end point of another.

    Parameters
    ----------
    table : SurfaceTable
    active : (e,) bool
      Edges that get an operation.

    Returns
    -------
    schedule : Schedule
      Operations are edge indices into ``table.edges``.
    """
    n = table.n_vertices
    edges = table.edges
    # vertex -> incident edges CSR
    ends = edges.ravel()
    ve_order = np.argsort(ends, kind="stable")
    ve_edges = ve_order // 2
    ve_off = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(ends, minlength=n), out=ve_off[1:])
    off, idx = table.vv_offsets, table.vv_indices

    def incident(values, ufunc, empty):
        return _segment_reduce(ufunc, values[ve_edges], ve_off, empty)

    def conflict(vertex_values, ufunc, empty):
        # reduce over the closed neighbourhood, then over both end points
        closed = ufunc(vertex_values, _segment_reduce(ufunc, vertex_values[idx], off, empty))
        return ufunc(closed[edges[:, 0]], closed[edges[:, 1]])

    colors = _jones_plassmann(
        len(edges),
        incident,
        lambda v: conflict(v, np.maximum, -1),
        lambda v: conflict(v, np.bitwise_or, np.uint64(0)),
        np.asarray(active, dtype=bool),
    )
    return Schedule(colors)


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

    Returns
    -------
    schedule : Schedule
      Operations are point indices.
    """
    return _curve_phases(curves, active, 2)


def curve_edge_schedule(curves, active):
    """
    Phases for edge windows ``(k - 1, k, k + 1, k + 2)``, keyed by the first moved
    point ``k``.

    Returns
    -------
    schedule : Schedule
      Operations are point indices of the first moved point.
    """
    return _curve_phases(curves, active, 3)
