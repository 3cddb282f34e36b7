"""
The region guard's second half: faces kept apart. After a sweep, the faces that
share one vertex and pass through each other (``star_crossings`` of the guard
kernels) are moved back toward where they were with exact pair moves; what that
leaves, the smoother's sweep runs again without (``_RegionSmoother._sweep`` in
:mod:`trimesh_conserve.smoothers.regions`).
"""

import types

import numpy as np

from ..arrays import gather
from ..kernels.tolerances import RANK_RTOL

__all__ = ["untangle", "moves_without", "without", "UNTANGLE_ROUNDS", "REDO"]

#: rounds of moves back toward the start of a sweep for the faces it made cross
#: (:func:`untangle`); one round has undone almost every crossing measured
UNTANGLE_ROUNDS = 4
#: sweeps run again without the operations at faces that stay crossed, before the
#: sweep is undone and the run ends
REDO = 3


def moves_without(smoother, frozen):
    """The smoother's moves of one sweep (``_moves``) with the operations that move a
    ``frozen`` vertex left out of its node and edge schedules."""
    g = smoother.geometry
    plans = {"schedule": frozen}
    if getattr(smoother, "edge_plan", None) is not None:
        plans["edge_plan"] = frozen[g.edges].any(axis=1)
    kept = {name: getattr(smoother, name) for name in plans}
    try:
        for name, out in plans.items():
            setattr(smoother, name, without(kept[name], out))
        return smoother._moves()
    finally:
        for name, sch in kept.items():
            setattr(smoother, name, sch)


def untangle(smoother, saved):
    """
    Find the faces that share one vertex and pass through each other after the
    sweep (``star_crossings``: a sheet folded at a vertex, two sheets through each
    other at a triple line; the face guard keeps each face's orientation, not two
    faces apart) and move them back, exactly: the pair moves of ``volume-edge``
    on every pair edge at their corners, toward the corners' positions before the
    sweep (the other ends toward where they are), with the exact volume shift,
    one edge after the other. Up to ``UNTANGLE_ROUNDS`` rounds, each checking the
    stars the moves touched. Returns (the crossing pairs the sweep made, the
    corners of the faces still crossing or None).
    """
    g, k = smoother.geometry, smoother.kernels
    flags = np.zeros(len(g.faces), dtype=np.int8)
    found = k.star_crossings(g.positions, g.faces, g.vf_offsets, g.vf_faces,
                             np.arange(g.n_points, dtype=np.int64), flags)
    if not found:
        return 0, None
    pairs = g.interface_edges | g.triple_edges | g.mixed_edges
    for _ in range(UNTANGLE_ROUNDS):
        corners = np.unique(g.faces[flags.astype(bool)])
        near = np.zeros(g.n_points, dtype=bool)
        near[corners] = True
        ops = np.flatnonzero(pairs & (near[g.edges[:, 0]] | near[g.edges[:, 1]]))
        T = g.positions.copy()
        T[corners] = saved[corners]
        smoother._budgets()
        moved = np.zeros(len(ops))
        rej, skip = np.zeros(len(ops), np.int8), np.zeros(len(ops), np.int8)
        k.region_edge_sweep(
            g.positions, T, ops, np.arange(len(ops) + 1, dtype=np.int64), g.edges,
            g.edge_kind, g.faces, g.ridx, len(g.labels), g.vf_offsets, g.vf_faces,
            g.vv_offsets, g.vv_indices, g.box_axes, g.rank, g.line_nb, g.face_ref,
            g.vr_offsets, g.vr_labels, g.sheet_edges, g.wings, g.slot_next, g.slot_prev,
            g.slot_codes, 1.0, smoother._weighted, RANK_RTOL, True, smoother._G, moved, rej,
            skip)
        smoother._swept()
        # the stars the moves touched: the corners, the ends moved, their neighbours
        near[g.edges[ops].ravel()] = True
        flat, _, _ = gather(g.vv_offsets, np.flatnonzero(near))
        near[g.vv_indices[flat]] = True
        flags[:] = 0
        if not k.star_crossings(g.positions, g.faces, g.vf_offsets, g.vf_faces,
                                np.flatnonzero(near), flags):
            return found, None
    return found, np.unique(g.faces[flags.astype(bool)])


def without(sch, out):
    """The schedule ``sch`` without the operations where ``out`` (per operation) is
    true: the same batches, in the same order."""
    sizes = np.diff(sch.offsets)
    keep = ~out[sch.order]
    counts = np.bincount(np.repeat(np.arange(len(sizes)), sizes)[keep], minlength=len(sizes))
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return types.SimpleNamespace(order=np.ascontiguousarray(sch.order[keep]), offsets=offsets)
