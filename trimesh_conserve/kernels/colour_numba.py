"""
Compiled greedy colourings for the schedules, in index order (cache-friendly).
The numpy counterpart, ``colour_numpy.py``, colours by vectorised Jones-Plassmann
rounds, which equals greedy colouring in decreasing pseudo-random priority order.
"""

import numpy as np
from numba import njit

from ..arrays import edge_color_words

__all__ = ["color_nodes", "color_edges"]


@njit(cache=True)
def greedy_color_nodes(order, active, vv_off, vv_idx):
    """
    Greedy colouring of vertices, visited in ``order``: each takes the smallest colour
    that no already coloured neighbour has. Equals Jones-Plassmann with the mex rule
    when ``order`` is by decreasing priority.
    """
    n = len(vv_off) - 1
    colors = np.full(n, -1, dtype=np.int32)  # colours of a big mesh: 4 bytes each
    maxdeg = 0
    for i in range(n):
        maxdeg = max(maxdeg, vv_off[i + 1] - vv_off[i])
    stamp = np.full(maxdeg + 2, -1, dtype=np.int64)
    for v in order:
        if not active[v]:
            continue
        for s in range(vv_off[v], vv_off[v + 1]):
            c = colors[vv_idx[s]]
            if c >= 0 and c < len(stamp):
                stamp[c] = v
        c = 0
        while stamp[c] == v:
            c += 1
        colors[v] = c
    return colors


@njit(cache=True)
def greedy_color_edges(order, active, E0, E1, vv_off, vv_idx, words):
    """
    Greedy colouring of edges, visited in ``order``: an edge conflicts with every
    edge that has an end point equal or adjacent to one of its end points. Each
    vertex keeps a mask (``words`` 64-bit words) of the colours of its edges; an
    edge that finds every colour of them taken gets -2, and the colouring stops.
    """
    m = len(E0)
    n = len(vv_off) - 1
    colors = np.full(m, -1, dtype=np.int32)
    vmask = np.zeros((n, words), dtype=np.uint64)
    forb = np.zeros(words, dtype=np.uint64)
    full = np.uint64(0xFFFFFFFFFFFFFFFF)
    one = np.uint64(1)
    for e in order:
        if not active[e]:
            continue
        forb[:] = 0
        for end in range(2):
            a = E0[e] if end == 0 else E1[e]
            for w in range(words):
                forb[w] |= vmask[a, w]
            for k in range(vv_off[a], vv_off[a + 1]):
                v = vv_idx[k]
                for w in range(words):
                    forb[w] |= vmask[v, w]
        c = -1
        for w in range(words):
            if forb[w] != full:
                x = ~forb[w]
                b = 0
                while (x >> np.uint64(b)) & one == 0:
                    b += 1
                c = 64 * w + b
                break
        if c < 0:
            colors[e] = -2
            return colors
        colors[e] = c
        bit = one << np.uint64(c % 64)
        vmask[E0[e], c // 64] |= bit
        vmask[E1[e], c // 64] |= bit
    return colors


def color_nodes(active, vv_off, vv_idx):
    """Greedy node colours in index order (-1 for inactive vertices)."""
    order = np.arange(len(vv_off) - 1, dtype=np.int32 if len(vv_off) < 2 ** 31 else np.int64)
    return greedy_color_nodes(order, active, vv_off, vv_idx)


def color_edges(active, e0, e1, vv_off, vv_idx, words=None):
    """
    Greedy edge colours in index order (-1 for inactive edges), with ``words``
    64-bit words of colour masks per vertex (None: one, then enough for any edge,
    ``arrays.edge_color_words``, if 64 colours do not do). Greedy colours are the
    same with any number of words that holds them; one word's masks (8 bytes per
    vertex) stay in the caches: at 256³ (8.7M edges, 37 colours) one word took
    0.46-0.56 s, the bound's 5 words 0.76-0.82 s and the bound 0.12-0.80 s more.
    """
    order = np.arange(len(e0), dtype=np.int32 if len(e0) < 2 ** 31 else np.int64)
    if words is None:
        colors = greedy_color_edges(order, active, e0, e1, vv_off, vv_idx, 1)
        if not len(colors) or colors.min() > -2:
            return colors
        words = edge_color_words(e0, e1, vv_off, vv_idx)
    return greedy_color_edges(order, active, e0, e1, vv_off, vv_idx, words)
