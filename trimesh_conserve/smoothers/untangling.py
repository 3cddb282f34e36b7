"""
The region guard's second half: faces kept apart. After a sweep, the faces that
share one vertex and pass through each other (``star_crossings`` of the guard
kernels), and near the copies of split corners the faces that share none
(``zone_crossings``), are moved back toward where they were with exact pair moves;
what that leaves, the smoother's sweep runs again without (``_RegionSmoother._sweep``
in :mod:`trimesh_conserve.smoothers.regions`).
"""

import types

import numpy as np

from ..arrays import gather
from ..blocks import unblocked, without
from ..kernels.tolerances import RANK_RTOL

__all__ = ["sweep_apart", "untangle", "moves_without", "without", "copy_zone",
           "UNTANGLE_ROUNDS", "REDO", "HOLD", "ZONE_RINGS", "HALVE"]

#: rounds of moves back toward the start of a sweep for the faces it made cross
#: (:func:`untangle`; each round costs about the check of a few hundred stars), the
#: last ones in shorter steps (``HALVE``)
UNTANGLE_ROUNDS = 24
#: times a sweep runs again without the operations at faces that stay crossed,
#: before it is undone
REDO = 3
#: sweeps for which the corners of faces that stayed crossed are held
HOLD = 20
#: rings of vertices around the copies of split corners whose faces are checked
#: against each other (faces that share no vertex: :func:`copy_zone`)
ZONE_RINGS = 1
#: rounds after which the corners' neighbours move back too
WIDEN = 4
#: rounds of full steps back, after which the moves take half steps toward the start
#: of the sweep, and quarter steps four rounds later: where every full step back of a
#: cluster (a junction and its line neighbours) would turn a face, a shorter one may
#: not. At 256³ a sweep left 12 such corners crossed after 16 full rounds (and after
#: 48) and ran again; with the shorter steps it settles. The first 16 rounds are
#: what they were, so a sweep that settled in them settles as before
HALVE = 16


def sweep_apart(smoother):
    """
    One guarded sweep of a region smoother: its moves (``_moves``), then the
    crossings they made undone (:func:`untangle`). Where that leaves crossings, the
    sweep runs again from its start without the operations that move a corner of
    the faces still crossing, and those corners are held for the next ``HOLD``
    sweeps too (up to ``REDO`` times, adding corners each time: with the other
    copies of their split corners, then with one ring and two rings of neighbours;
    never every copy at once: on a real volume of thin channels that held every
    split corner for ``HOLD`` sweeps); where crossings still remain, the sweep is
    undone, bit for bit (``history``: ``undone``), and their corners are held too,
    so that the next sweep is another one (``history``: ``held``, the vertices the
    sweep put on hold; a run stops at an undone sweep that held none, unless the
    smoother eases its next sweep: ``volume-edge`` halves its target passes). Returns
    (max move, rejected) as ``_moves``.
    """
    g = smoother.geometry
    done = len(smoother.history)
    saved = g.positions.copy()
    held = smoother._held
    frozen = _held_now(smoother)
    if frozen is not None and frozen.any():
        out = moves_without(smoother, frozen)
    else:
        out = smoother._moves()
    found, left = untangle(smoother, saved)
    newly = 0
    for attempt in range(REDO + 1):
        if left is None:
            break
        if held is None:
            held = smoother._held = np.zeros(g.n_points, dtype=np.int32)
            frozen = np.zeros(g.n_points, dtype=bool)
        # the corners, with every copy of a split corner among them, the second time
        # with their neighbours, the third time with two rings of them
        seeds = _with_copies(g, left)
        more = _rings(g, seeds, min(attempt, 2))
        newly += int(np.count_nonzero(more & ~frozen))
        frozen |= more
        held[more] = done + HOLD
        g.positions[...] = saved
        smoother._mark = None  # set from outside: the budgets are taken again
        if attempt == REDO:  # undone: the next sweep runs without these corners
            break
        out = moves_without(smoother, frozen)
        more, left = untangle(smoother, saved)
        found += more
    smoother._last_crossings, smoother._last_undone = found, left is not None
    smoother._last_held = newly
    if left is not None:
        return 0.0, out[1]
    return out


def moves_without(smoother, frozen):
    """The smoother's moves of one sweep (``_moves``) with the operations that move a
    ``frozen`` vertex left out of its node and edge schedules (kept while the same
    vertices are frozen: held vertices stay so for sweeps)."""
    g = smoother.geometry
    key = np.flatnonzero(frozen).tobytes()
    names = ["schedule"] + (["edge_plan"] if getattr(smoother, "edge_plan", None) is not None
                            else [])
    kept = {name: getattr(smoother, name) for name in names}
    cached = getattr(smoother, "_without", None)
    if cached is None or cached[0] != key:
        outs = {"schedule": frozen, "edge_plan": None}
        if "edge_plan" in kept:
            outs["edge_plan"] = frozen[g.edges].any(axis=1)
        cached = smoother._without = (key, {n: without(kept[n], outs[n]) for n in names})
    try:
        for name, sch in cached[1].items():
            setattr(smoother, name, sch)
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
    one edge after the other; not on an edge with a held end (``_held``), whose
    share of the shift would move it. Up to ``UNTANGLE_ROUNDS`` rounds, each checking the
    stars the moves touched; after ``HALVE`` rounds the moves take half, then quarter
    steps back. Returns (the crossing pairs the sweep made, the
    corners of the faces still crossing or None).
    """
    g, k = smoother.geometry, smoother.kernels
    flags = np.zeros(len(g.faces), dtype=np.int8)
    found = k.star_crossings(g.positions, g.faces, g.vf_offsets, g.vf_faces,
                             np.arange(g.n_points, dtype=np.int64), flags, g.sheet,
                             g.slot_next, g.slot_prev)
    zone, in_zone = _zone_of(smoother)
    stale = np.zeros(len(g.faces), dtype=bool)  # the faces moved since the grid
    grid = None  # the faces' grid (zone_crossings), built once: the rounds reuse it
    if len(zone):
        grid = k.face_grid(g.positions, g.faces)
        found += k.zone_crossings(g.positions, g.faces, zone, in_zone, flags, grid, stale)
    if not found:
        return 0, None
    if grid is None:
        grid = k.face_grid(g.positions, g.faces)
    corners = np.unique(g.faces[flags.astype(bool)])
    # the kernel reads the targets of the pairs' ends only, set in each round
    T = np.zeros_like(g.positions)
    smoother._budgets()  # the kernels keep them valid from round to round
    try:
        return found, _rounds(smoother, saved, T, corners, flags, grid, stale)
    finally:
        smoother._swept()


def _rounds(smoother, saved, T, corners, flags, grid, stale):
    """The rounds of :func:`untangle`: the corners still crossing, or None. ``grid``
    holds the faces where they were before the rounds; ``stale`` gains the faces
    each round moves."""
    g, k, e = smoother.geometry, smoother.kernels, smoother.geometry.edges
    frozen = _held_now(smoother)
    inner = None
    for r in range(UNTANGLE_ROUNDS):
        back = corners if r < WIDEN else np.flatnonzero(_rings(g, corners, 1))
        if inner is None or not inner[back].all():
            # the pair edges near the crossings, found once (not per round)
            ring = _rings(g, back, 2)
            inner = _rings(g, back, 1)
            cand = _pairs_within(smoother, ring)
        at = np.zeros(g.n_points, dtype=bool)
        at[back] = True
        ops = cand[at[e[cand, 0]] | at[e[cand, 1]]]
        if frozen is not None:  # a held vertex stays where the sweep found it
            ops = ops[~(frozen[e[ops, 0]] | frozen[e[ops, 1]])]
        ends = e[ops].ravel()
        T[ends] = g.positions[ends]
        T[back] = saved[back]
        _moves_back(smoother, T, ops, 1.0 if r < HALVE else 0.5 ** ((r - HALVE) // 4 + 1))
        stale[g.vf_faces[gather(g.vf_offsets, ends)[0]]] = True
        # the stars the moves touched: the corners, the ends moved, their neighbours
        at[ends] = True
        check = np.flatnonzero(_rings(g, np.flatnonzero(at), 1))
        around = g.vf_faces[gather(g.vf_offsets, check)[0]]
        flags[around] = 0  # every face still flagged is around a corner: checked here
        # the faces around them against every face too: a pair that crosses anew has
        # a face that moved
        mine = np.unique(around).astype(np.int64)
        in_mine = np.zeros(len(g.faces), dtype=bool)
        in_mine[mine] = True
        if not (k.star_crossings(g.positions, g.faces, g.vf_offsets, g.vf_faces, check, flags,
                                 g.sheet, g.slot_next, g.slot_prev)
                + k.zone_crossings(g.positions, g.faces, mine, in_mine, flags, grid, stale)):
            return None
        corners = np.unique(g.faces[around[flags[around] == 1]])
    return corners


def _moves_back(smoother, T, ops, step):
    """The pair moves of the edges ``ops`` toward ``T``, one after the other, ``step``
    of the way (``relax``)."""
    g = smoother.geometry
    e = g.edges
    moved = np.zeros(len(ops))
    rej, skip = np.zeros(len(ops), np.int8), np.zeros(len(ops), np.int8)
    # the sweeps' own index type (``Schedule``): the same compiled kernel, not another
    wide = np.int32 if len(e) < 2 ** 31 - 1 else np.int64
    one = unblocked(types.SimpleNamespace(order=ops.astype(wide),
                                          offsets=np.arange(len(ops) + 1)), 1)
    smoother.kernels.region_edge_sweep(
        g.positions, T, one.order, one.offsets, one.stages, one.pieces, e, g.edge_kind,
        g.faces, g.ridx, len(g.labels), g.vf_offsets, g.vf_faces, g.vv_offsets, g.vv_indices,
        g.box_axes, g.rank, g.line_nb, g.slot_ref, g.vr_offsets, g.vr_labels, g.sheet_edges,
        g.wings, g.slot_next, g.slot_prev, g.slot_codes, step, smoother._weighted, RANK_RTOL,
        True, smoother._G, moved, rej, skip)


def _held_now(smoother):
    """The vertices held in the sweep under way (a mask), or None before any hold."""
    held = smoother._held
    return held > len(smoother.history) if held is not None else None


def _pairs_within(smoother, mask):
    """The pair edges (interface, triple-line and two-class) with both ends in ``mask``,
    in increasing order: the edges of its vertices as first ends (the edges are
    sorted by first end, then second: ``build_region_tables``), not a pass over every
    edge (at 256³, 9M edges: 50 ms each time)."""
    g = smoother.geometry
    start = getattr(smoother, "_edge_start", None)
    if start is None:
        start = smoother._edge_start = np.searchsorted(
            g.edges[:, 0], np.arange(g.n_points + 1)).astype(np.int64)
    flat = gather(start, np.flatnonzero(mask))[0]
    keep = mask[g.edges[flat, 1]] & (g.interface_edges[flat] | g.triple_edges[flat]
                                     | g.mixed_edges[flat])
    return flat[keep]


def _zone_of(smoother):
    zone = getattr(smoother, "_zone", None)
    if zone is None:
        z = copy_zone(smoother.geometry)
        in_zone = np.zeros(len(smoother.geometry.faces), dtype=bool)
        in_zone[z] = True
        zone = smoother._zone = (z, in_zone)
    return zone


def copy_zone(g):
    """The faces with a corner within ``ZONE_RINGS`` edges of a copy of a split corner
    (``RegionGeometry.copies``: two sides of a region that touches itself there).
    Their faces meet at the corner as extracted, and share no vertex there; as the
    copies move, the two sides may pass through each other, which the star check
    cannot see."""
    if not g.copies.any():
        return np.zeros(0, dtype=np.int64)
    near = _rings(g, np.flatnonzero(g.copies), ZONE_RINGS)
    return np.flatnonzero(near[g.faces].any(axis=1))


def _with_copies(g, vertices):
    """``vertices`` and every other copy of the split corners among them."""
    cv, off = g.copy_vertices, g.copy_offsets
    if not len(cv):
        return vertices
    group = np.repeat(np.arange(len(off) - 1), np.diff(off))
    order = np.argsort(cv)
    at = np.searchsorted(cv[order], vertices).clip(0, len(cv) - 1)
    hit = cv[order][at] == vertices
    mates = np.isin(group, group[order][at[hit]])
    return np.union1d(vertices, cv[mates])


def _rings(g, seeds, k):
    """The vertices within ``k`` edges of ``seeds`` (a mask)."""
    mask = np.zeros(g.n_points, dtype=bool)
    mask[seeds] = True
    front = np.asarray(seeds, dtype=np.int64)
    for _ in range(k):
        flat, _, _ = gather(g.vv_offsets, front)
        nb = g.vv_indices[flat]
        front = np.unique(nb[~mask[nb]]).astype(np.int64)
        mask[front] = True
    return mask
