"""
Colourings for the schedules by vectorised Jones-Plassmann rounds: with fixed
pseudo-random priorities, every round the operations whose priority beats that of
every uncoloured conflicting operation take the smallest free colour (found with
64-bit masks). This equals greedy colouring in decreasing-priority order; the
compiled counterpart, ``colour_numba.py``, colours greedily in index order.
"""

import numpy as np

from ..arrays import edge_color_words, segment_reduce

__all__ = ["color_nodes", "color_edges"]

_SEED = 20010301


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
    order = np.zeros(n_ops, dtype=np.int64)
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


def color_nodes(active, vv_off, vv_idx):
    """Node colours: no two active vertices of one colour are equal or adjacent."""
    n = len(vv_off) - 1
    priority, _ = _priorities(n)

    def incident(values, ufunc, empty):
        return values  # one operation per vertex

    def conflict(vertex_values, ufunc, empty):
        return ufunc(vertex_values, segment_reduce(ufunc, vertex_values[vv_idx], vv_off, empty))

    words = int(np.diff(vv_off).max(initial=0)) // 64 + 1
    return _jones_plassmann(priority, incident, conflict, active, words)


def color_edges(active, e0, e1, vv_off, vv_idx, words=None):
    """Edge colours: no end point of one edge is equal or adjacent to one of another
    (``words`` 64-bit words of colour masks; None: enough for any edge,
    ``arrays.edge_color_words``)."""
    if words is None:
        words = edge_color_words(e0, e1, vv_off, vv_idx)
    n = len(vv_off) - 1
    ends = np.column_stack((e0, e1)).ravel()
    ve_edges = np.argsort(ends, kind="stable") // 2
    ve_off = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(ends, minlength=n), out=ve_off[1:])
    priority, _ = _priorities(len(e0))

    def incident(values, ufunc, empty):
        return segment_reduce(ufunc, values[ve_edges], ve_off, empty)

    def conflict(vertex_values, ufunc, empty):
        # reduce over the closed neighbourhood, then over both end points
        closed = ufunc(vertex_values, segment_reduce(ufunc, vertex_values[vv_idx], vv_off, empty))
        return ufunc(closed[e0], closed[e1])

    return _jones_plassmann(priority, incident, conflict, active, words)
