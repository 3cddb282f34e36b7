"""
Small array helpers shared across the package: unique integer rows, CSR layouts and
gathers over them, row-wise dot products. Ground floor: imports nothing of the
package.
"""

import numpy as np

__all__ = ["unique_rows", "csr_offsets", "csr_from_pairs", "gather", "segment_reduce", "dot"]


def unique_rows(rows, return_inverse=False, return_counts=False):
    """
    ``np.unique(rows, axis=0)`` for integer rows, through one int64 key per row (much
    faster than numpy's sort of row views); falls back to it when the key would
    overflow.

    Examples
    --------
    >>> unique_rows([[1, 2], [0, 5], [1, 2]]).tolist()
    [[0, 5], [1, 2]]
    """
    rows = np.asarray(rows, dtype=np.int64)
    lo = rows.min(axis=0) if len(rows) else np.zeros(rows.shape[1], np.int64)
    span = (rows.max(axis=0) - lo + 1) if len(rows) else np.ones(rows.shape[1], np.int64)
    if float(np.prod(span.astype(np.float64))) >= 2.0 ** 62:
        out = np.unique(rows, axis=0, return_inverse=return_inverse,
                        return_counts=return_counts)
        if return_inverse:
            out = list(out)
            out[1] = np.asarray(out[1]).reshape(-1)
            out = tuple(out)
        return out
    key = np.zeros(len(rows), dtype=np.int64)
    for c in range(rows.shape[1]):  # over the columns, not the rows
        key = key * span[c] + (rows[:, c] - lo[c])
    uniq, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True,
                                             return_counts=True)
    out = [rows[first]]
    if return_inverse:
        out.append(inverse.reshape(-1))
    if return_counts:
        out.append(counts)
    return out[0] if len(out) == 1 else tuple(out)


def csr_offsets(keys, n):
    """Offsets of a CSR layout for sorted integer keys in ``[0, n)``."""
    counts = np.bincount(keys, minlength=n)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets


def csr_from_pairs(src, dst, n):
    """
    ``(offsets, values)``: the ``dst`` of every ``src`` in ``[0, n)``, grouped by
    ``src`` in a stable order (the order the pairs were given in).
    """
    order = np.argsort(src, kind="stable")
    return csr_offsets(src[order], n), dst[order]


def gather(offsets, items):
    """Flat CSR slots of ``items`` and the start of every item's segment, and counts."""
    starts = offsets[items]
    counts = offsets[items + 1] - starts
    seg = np.zeros(len(items), dtype=np.int64)
    np.cumsum(counts[:-1], out=seg[1:])
    flat = np.repeat(starts - seg, counts) + np.arange(int(counts.sum()), dtype=np.int64)
    return flat, seg, counts


def segment_reduce(ufunc, values, offsets, empty):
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


def dot(a, b):
    """Row-wise dot products of two (k, d) arrays."""
    return np.einsum("ij,ij->i", a, b)
