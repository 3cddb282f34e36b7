"""Batches run in pieces by the numpy twins (the CSR helpers are in ``arrays``)."""

from ..arrays import dot, gather

__all__ = ["CHUNK", "batches", "dot", "gather"]

# operations of one batch are independent, so a batch may run in pieces: this bounds
# the temporaries (and so the memory) of the vectorised steps on large meshes
CHUNK = 1 << 15


def batches(order, offsets):
    for j in range(len(offsets) - 1):
        for lo in range(offsets[j], offsets[j + 1], CHUNK):
            hi = min(lo + CHUNK, offsets[j + 1])
            yield lo, hi, order[lo:hi]
