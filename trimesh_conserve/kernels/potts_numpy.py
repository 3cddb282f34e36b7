"""numpy twin of ``potts_numba.py``: one checkerboard colour at a time, vectorised."""

import numpy as np

__all__ = ["potts_half_sweep"]

_SHIFTS = ((0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1))


def _neighbour(L, axis, step, fill):
    """L shifted so that entry (i, j, k) holds its neighbour along ``axis`` by ``step``."""
    out = np.full_like(L, fill)
    src = [slice(None)] * 3
    dst = [slice(None)] * 3
    if step < 0:
        src[axis], dst[axis] = slice(0, -1), slice(1, None)
    else:
        src[axis], dst[axis] = slice(1, None), slice(0, -1)
    out[tuple(dst)] = L[tuple(src)]
    return out


def potts_half_sweep(L, colour, direction, u, threshold):
    nx, ny, nz = L.shape
    i, j, k = np.indices(L.shape, sparse=True)
    mine = (i + j + k) % 2 == colour
    # neighbours; -1 marks "outside the lattice" (labels are >= 0)
    nb = [_neighbour(L, axis, step, -1) for axis, step in _SHIFTS]
    new = np.full_like(L, -1)
    for d in range(6):
        new = np.where(direction == d, nb[d], new)
    ok = mine & (new >= 0) & (new != L)
    mis_new = np.zeros(L.shape, dtype=np.int64)
    mis_old = np.zeros(L.shape, dtype=np.int64)
    for n in nb:
        inside = n >= 0
        mis_new += inside & (n != new)
        mis_old += inside & (n != L)
    de = mis_new - mis_old
    take = ok & ((de <= 0) | (u < threshold[np.clip(de, 0, 6)]))
    L[take] = new[take]
    return int(np.count_nonzero(take))
