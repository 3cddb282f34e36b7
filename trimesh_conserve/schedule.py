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
        colors = np.asarray(colors)
        active = np.flatnonzero(colors >= 0)
        # renumber the colours in use 0..b-1, keeping their order
        c = colors[active]
        present = np.bincount(c, minlength=1) > 0 if len(c) else np.zeros(0, bool)
        rank = np.cumsum(present) - 1
        dense = rank[c] if len(c) else np.zeros(0, np.int64)
        small = np.int16 if int(present.sum()) < 2 ** 15 else np.int64
        # a stable sort of small integers is a radix sort in numpy
        order = active[np.argsort(dense.astype(small), kind="stable")].astype(np.int64)
        counts = np.bincount(dense, minlength=int(present.sum())) if len(c) else np.zeros(0, np.int64)
        offsets = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        out = np.full(len(colors), -1, dtype=np.int32)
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
    out = np.zeros((n,) + values.shape[1:], dtype=values.dtype)
    out[...] = empty
    if len(values) == 0:
        return out
    nonempty = offsets[1:] > offsets[:-1]
    starts = offsets[:-1][nonempty]
    out[nonempty] = ufunc.reduceat(values, starts, axis=0)
    return out


def _lowest_zero_bit(mask):
    """Index of the lowest zero bit of every row of (k, W) uint64 words."""
    full = mask == np.uint64(0xFFFFFFFFFFFFFFFF)
    word = np.argmin(full, axis=1)  # first word with a zero bit
    w = mask[np.arange(len(mask)), word]
    free = ~w
    low = free & (~free + np.uint64(1))
    # exact for powers of two
    bit = np.frexp(low.astype(np.float64))[1] - 1
    return 64 * word.astype(np.int64) + bit


def _priorities(n_ops):
    """Fixed pseudo-random priorities and the order of decreasing priority."""
    priority = np.random.default_rng(_SEED).permutation(n_ops).astype(np.int64)
    order = np.empty(n_ops, dtype=np.int64)
    order[n_ops - 1 - priority] = np.arange(n_ops)
    return priority, order


def _jones_plassmann(priority, incident, conflict, active, words):
    """
    Vectorised Jones-Plassmann colouring with the smallest-free-colour rule.

    ``incident(values, ufunc, empty)`` reduces per-operation values to per-vertex
    values; ``conflict(vertex_values, ufunc, empty)`` reduces them back to every
    operation over the vertices it conflicts through. Colour masks have ``words``
    64-bit words. The result equals greedy colouring in decreasing priority order.
    """
    n_ops = len(priority)
    colors = np.full(n_ops, -1, dtype=np.int64)
    remaining = active.copy()
    zero = np.zeros(words, dtype=np.uint64)
    while remaining.any():
        pr = np.where(remaining, priority, -1)
        best = conflict(incident(pr, np.maximum, -1), np.maximum, -1)
        chosen = remaining & (pr >= best)
        bits = np.zeros((n_ops, words), dtype=np.uint64)
        done = np.flatnonzero(colors >= 0)
        c = colors[done]
        bits[done, c // 64] = np.left_shift(np.uint64(1), (c % 64).astype(np.uint64))
        forbidden = conflict(incident(bits, np.bitwise_or, zero), np.bitwise_or, zero)
        colors[chosen] = _lowest_zero_bit(forbidden[chosen])
        remaining &= ~chosen
    return colors


def _vertex_edges(table):
    """Vertex -> incident edges, CSR."""
    n = table.n_vertices
    ends = table.edges.ravel()
    ve_order = np.argsort(ends, kind="stable")
    ve_edges = ve_order // 2
    ve_off = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(ends, minlength=n), out=ve_off[1:])
    return ve_off, ve_edges


def node_schedule(table, movable, method="auto"):
    """
    Batches of vertices, no two of a batch equal or adjacent.

    Colours are those of greedy colouring in a fixed pseudo-random order (compiled
    when numba is present; otherwise the same colouring by vectorised
    Jones-Plassmann rounds).

    Parameters
    ----------
    table : SurfaceTable
    movable : (n,) bool
      Vertices that get an operation.
    method : {"auto", "numba", "numpy"}

    Returns
    -------
    schedule : Schedule
      Operations are vertex indices.
    """
    off, idx = table.vv_offsets, table.vv_indices
    active = np.ascontiguousarray(movable, dtype=bool)
    k = _schedule_kernels(method)
    if k is not None:
        order = np.arange(table.n_vertices, dtype=np.int64)
        return Schedule(k.greedy_color_nodes(order, active, off, idx))
    priority, _ = _priorities(table.n_vertices)

    def incident(values, ufunc, empty):
        return values  # one operation per vertex

    def conflict(vertex_values, ufunc, empty):
        return ufunc(vertex_values, _segment_reduce(ufunc, vertex_values[idx], off, empty))

    words = int(table.degree.max(initial=0)) // 64 + 1
    return Schedule(_jones_plassmann(priority, incident, conflict, active, words))


def edge_schedule(table, active, method="auto"):
    """
    Batches of edges; no end point of one edge of a batch is equal or adjacent to
    an end point of another.

    Parameters
    ----------
    table : SurfaceTable
    active : (e,) bool
      Edges that get an operation.
    method : {"auto", "numba", "numpy"}

    Returns
    -------
    schedule : Schedule
      Operations are edge indices into ``table.edges``.
    """
    edges = table.edges
    off, idx = table.vv_offsets, table.vv_indices
    active = np.ascontiguousarray(active, dtype=bool)
    words = _edge_color_words(table)
    k = _schedule_kernels(method)
    if k is not None:
        e0 = np.ascontiguousarray(edges[:, 0])
        e1 = np.ascontiguousarray(edges[:, 1])
        order = np.arange(len(edges), dtype=np.int64)
        return Schedule(k.greedy_color_edges(order, active, e0, e1, off, idx, words))
    ve_off, ve_edges = _vertex_edges(table)
    priority, _ = _priorities(len(edges))

    def incident(values, ufunc, empty):
        return _segment_reduce(ufunc, values[ve_edges], ve_off, empty)

    def conflict(vertex_values, ufunc, empty):
        # reduce over the closed neighbourhood, then over both end points
        closed = ufunc(vertex_values, _segment_reduce(ufunc, vertex_values[idx], off, empty))
        return ufunc(closed[edges[:, 0]], closed[edges[:, 1]])

    return Schedule(_jones_plassmann(priority, incident, conflict, active, words))


def _edge_color_words(table):
    """64-bit words enough for every greedy edge colour (bound: conflicting edges)."""
    deg = table.degree
    off, idx = table.vv_offsets, table.vv_indices
    closed_sum = deg + _segment_reduce(np.add, deg[idx], off, 0)
    e = table.edges
    bound = int((closed_sum[e[:, 0]] + closed_sum[e[:, 1]]).max(initial=0))
    return bound // 64 + 1


def _schedule_kernels(method):
    if method not in ("auto", "numba", "numpy"):
        raise ValueError(f"`method` must be 'auto', 'numba' or 'numpy', got {method!r}")
    if method == "numpy":
        return None
    from .kernels import get_backend, have_numba

    if method == "auto" and not have_numba():
        return None
    return get_backend("numba")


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
