"""
Compiled Monte Carlo sweeps of the Q-state Potts model on a 3-D lattice (grain
growth). The numpy twin is ``potts_numpy.py``; both update one checkerboard colour
at a time, so every site of a colour sees the same neighbours in both.
"""

import numpy as np
from numba import njit, prange

__all__ = ["potts_half_sweep"]


@njit(cache=True, inline="always")
def _mismatch(L, i, j, k, value):
    nx, ny, nz = L.shape
    m = 0
    if i > 0 and L[i - 1, j, k] != value:
        m += 1
    if i < nx - 1 and L[i + 1, j, k] != value:
        m += 1
    if j > 0 and L[i, j - 1, k] != value:
        m += 1
    if j < ny - 1 and L[i, j + 1, k] != value:
        m += 1
    if k > 0 and L[i, j, k - 1] != value:
        m += 1
    if k < nz - 1 and L[i, j, k + 1] != value:
        m += 1
    return m


@njit(cache=True, parallel=True)
def potts_half_sweep(L, colour, direction, u, threshold):
    """
    Every site of one colour ((i + j + k) % 2 == colour) proposes the label of its
    neighbour ``direction[i, j, k]`` (0..5: -x, +x, -y, +y, -z, +z) and takes it when
    the number of unlike neighbours does not rise, or rises by dE with
    ``u[i, j, k] < threshold[dE]``. Returns the number of changed sites.
    """
    nx, ny, nz = L.shape
    changed = np.zeros(nx, dtype=np.int64)
    for i in prange(nx):
        for j in range(ny):
            for k in range((colour + i + j) % 2, nz, 2):
                d = direction[i, j, k]
                a = np.int64(i)
                b = np.int64(j)
                c = np.int64(k)
                if d == 0:
                    a -= 1
                elif d == 1:
                    a += 1
                elif d == 2:
                    b -= 1
                elif d == 3:
                    b += 1
                elif d == 4:
                    c -= 1
                else:
                    c += 1
                if a < 0 or a >= nx or b < 0 or b >= ny or c < 0 or c >= nz:
                    continue
                new = L[a, b, c]
                old = L[i, j, k]
                if new == old:
                    continue
                de = _mismatch(L, i, j, k, new) - _mismatch(L, i, j, k, old)
                if de <= 0 or u[i, j, k] < threshold[de]:
                    L[i, j, k] = new
                    changed[i] += 1
    return changed.sum()
