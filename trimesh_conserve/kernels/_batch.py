"""Helpers shared by the numpy twins: CSR gathers and batches run in pieces."""

import numpy as np

__all__ = ["CHUNK", "batches", "dot", "gather"]


def gather(offsets, items):
    """Flat CSR slots of ``items`` and the start of every item's segment."""
    starts = offsets[items]
    counts = offsets[items + 1] - starts
    seg = np.zeros(len(items), dtype=np.int64)
    np.cumsum(counts[:-1], out=seg[1:])
    flat = np.repeat(starts - seg, counts) + np.arange(int(counts.sum()), dtype=np.int64)
    return flat, seg, counts


def dot(a, b):
    return np.einsum("ij,ij->i", a, b)

# operations of one batch are independent, so a batch may run in pieces: this bounds
# the temporaries (and so the memory) of the vectorised steps on large meshes
CHUNK = 1 << 15


def batches(order, offsets):
    for j in range(len(offsets) - 1):
        for lo in range(offsets[j], offsets[j + 1], CHUNK):
            hi = min(lo + CHUNK, offsets[j + 1])
            yield lo, hi, order[lo:hi]
