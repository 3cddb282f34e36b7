"""
Grain structures from a Q-state Potts grain-growth simulation.

Monte Carlo on a 3-D lattice: a Voronoi start (nearest of ``seeds`` random points),
then sweeps in which every site proposes the label of a random one of its six
neighbours and takes it when the count of unlike neighbours does not rise (or rises
by dE, with probability exp(-dE / kT)). Grains coarsen and their boundaries take the
stair-stepped shapes of real Potts microstructures. Sites are updated one
checkerboard colour at a time, compiled with numba or vectorised with numpy; both
give the same lattice for the same seed.
"""

import numbers

import numpy as np
from scipy.spatial import cKDTree

from .kernels import layer
from .options import check_sweeps

__all__ = ["potts_grains"]


def _whole(value, name):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral)):
        raise ValueError(f"`{name}` must hold whole numbers, got {value!r}")
    return int(value)


def potts_grains(shape=(32, 32, 32), seeds=60, sweeps=40, kT=0.6, seed=0, backend="auto"):
    """
    A seeded Potts grain structure.

    Parameters
    ----------
    shape : (3,) int
    seeds : int
      Grains of the Voronoi start; coarsening leaves fewer.
    sweeps : int
      Monte Carlo sweeps (every site proposes once per sweep).
    kT : float
      Temperature in units of the bond energy (0: only moves that do not raise it).
    seed : int
    backend : {"auto", "numba", "numpy"}

    Returns
    -------
    labels : (nx, ny, nz) int32
      Grain ids ``0 .. g - 1`` in order of first appearance (a grain id may own more
      than one piece, as in any Potts simulation).
    """
    try:
        shape = tuple(_whole(s, "shape") for s in shape)
    except TypeError:
        raise ValueError(f"`shape` must be three positive sizes, e.g. (32, 32, 32), got "
                         f"{shape!r}") from None
    if len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"`shape` must be three positive sizes, got {shape}")
    seeds = _whole(seeds, "seeds")
    if seeds < 1:
        raise ValueError(f"`seeds` must be >= 1, got {seeds}")
    sweeps = check_sweeps(sweeps)
    try:
        kT = float(kT)
    except (TypeError, ValueError):
        raise ValueError(f"`kT` must be a finite number >= 0, got {kT!r}") from None
    if not (np.isfinite(kT) and kT >= 0):
        raise ValueError(f"`kT` must be a finite number >= 0, got {kT!r}")
    rng = np.random.default_rng(seed)
    centres = rng.random((int(seeds), 3)) * shape
    grid = np.indices(shape).reshape(3, -1).T + 0.5
    _, nearest = cKDTree(centres).query(grid)
    L = np.ascontiguousarray(nearest.reshape(shape).astype(np.int32))
    threshold = np.zeros(7)
    if kT > 0:
        threshold[1:] = np.exp(-np.arange(1, 7) / kT)
    k = layer("potts", backend)
    for _ in range(int(sweeps)):
        direction = rng.integers(0, 6, size=shape, dtype=np.int8)
        u = rng.random(shape)
        for colour in (0, 1):
            k.potts_half_sweep(L, colour, direction, u, threshold)
    _, first, inverse = np.unique(L, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    return rank[inverse.reshape(shape)].astype(np.int32)
