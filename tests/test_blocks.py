"""
Schedules laid out in blocks of space (``trimesh_conserve.blocks``): the same
batches, cells of one phase never near, and the region sweeps walked in blocks
give what the numpy twins give running the batches.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import trimesh_conserve as tc
from trimesh_conserve import blocks
from trimesh_conserve.regions.geometry import RegionGeometry
from trimesh_conserve.schedule import edge_schedule, node_schedule

from _helpers import needs_numba


def voronoi(n, grains, seed):
    rng = np.random.default_rng(seed)
    seeds = rng.random((grains, 3)) * n
    centres = np.stack(np.meshgrid(*(np.arange(n) + 0.5,) * 3, indexing="ij"), -1)
    return cKDTree(seeds).query(centres.reshape(-1, 3))[1].reshape(n, n, n)


@pytest.fixture
def small_cells(monkeypatch):
    """Blocks on small meshes: cells of about 64 vertices, no least size."""
    monkeypatch.setattr(blocks, "MIN_POINTS", 0)
    monkeypatch.setattr(blocks, "CELL_POINTS", 64)


def _geometry(n=20, grains=12, seed=0):
    mesh, regions = tc.interfaces_from_labels(voronoi(n, grains, seed))
    return RegionGeometry(mesh, regions)


def _rings(g):
    """Every vertex's closed ring, as sets (a loop over the CSR tables)."""
    return [set(g.vv_indices[g.vv_offsets[v]:g.vv_offsets[v + 1]].tolist()) | {v}
            for v in range(g.n_points)]


def _check_layout(lay, sch, ends, rings):
    """The layout holds the schedule's operations, each batch within one of its
    batches, and no vertex that an operation of one cell reads or writes (its ends'
    rings) is read or written by an operation of another cell of the same stage."""
    assert sorted(lay.order.tolist()) == sorted(sch.order.tolist())
    colour = {int(op): b for b, ops in enumerate(sch.batches()) for op in ops}
    for k in range(lay.n_batches):
        ops = lay.order[lay.offsets[k]:lay.offsets[k + 1]]
        assert len({colour[int(op)] for op in ops}) <= 1
        assert lay.pieces[k, 0] == lay.offsets[k] and lay.pieces[k, -1] == lay.offsets[k + 1]
        assert (np.diff(lay.pieces[k]) >= 0).all()
    for st in range(len(lay.stages) - 1):
        owner = {}
        for k in range(lay.stages[st], lay.stages[st + 1]):
            for j in range(lay.pieces.shape[1] - 1):
                for t in range(lay.pieces[k, j], lay.pieces[k, j + 1]):
                    for u in set().union(*(rings[v] for v in ends[lay.order[t]])):
                        assert owner.setdefault(u, j) == j, "two cells of a stage meet"


def test_the_blocks_keep_the_batches_and_cells_of_a_phase_apart(small_cells):
    g = _geometry()
    grid = blocks.cell_grid(g.positions, g.edges, g.vv_offsets, g.vv_indices)
    assert grid is not None and grid[3] >= 8
    rings = _rings(g)
    nodes = node_schedule(g, g.movable)
    lay = blocks.blocked(nodes, np.arange(g.n_points), grid)
    assert lay.cells == grid[3] and len(lay.stages) - 1 > 1  # several phases
    _check_layout(lay, nodes, [[v] for v in range(g.n_points)], rings)
    active = g.interface_edges | g.triple_edges | g.mixed_edges
    pairs = edge_schedule(g, active)
    lay = blocks.blocked(pairs, g.edges[:, 0], grid)
    _check_layout(lay, pairs, g.edges.tolist(), rings)
    # and taken without some operations, the same batches, stages and cells
    out = np.zeros(len(g.edges), dtype=bool)
    out[::3] = True
    kept = blocks.without(lay, out)
    assert not out[kept.order].any() and len(kept) == int((~out[lay.order]).sum())
    assert np.array_equal(kept.stages, lay.stages)
    for k in range(lay.n_batches):
        for j in range(lay.pieces.shape[1] - 1):
            was = lay.order[lay.pieces[k, j]:lay.pieces[k, j + 1]]
            now = kept.order[kept.pieces[k, j]:kept.pieces[k, j + 1]]
            assert np.array_equal(now, was[~out[was]])


def test_cells_too_thin_for_two_edges_are_made_larger(monkeypatch):
    """Where the bound of four edge lengths does not hold (here an edge across the
    whole mesh along every axis), every vertex's two rings are checked: the grid
    taken is coarser than asked, and safe."""
    monkeypatch.setattr(blocks, "MIN_POINTS", 0)
    g = _geometry(16, 8, 1)
    P = g.positions
    far = np.vstack([g.edges, [[int(np.argmin(P[:, a])), int(np.argmax(P[:, a]))]
                               for a in range(3)]])
    grid = blocks.cell_grid(P, far, g.vv_offsets, g.vv_indices, cell_points=8)
    assert grid is not None
    # cells of 8 vertices are about one voxel wide: the check makes them larger
    assert grid[3] < (len(P) / 8) / 2
    rings = _rings(g)
    two = [set().union(*(rings[u] for u in rings[v])) for v in range(g.n_points)]
    phase, block = grid[0], grid[1]
    for v in range(g.n_points):
        seen = {}
        for u in two[v]:
            assert seen.setdefault(int(phase[u]), int(block[u])) == int(block[u])
    # none when no grid of four cells is safe, and none for small meshes
    monkeypatch.setattr(blocks, "_near", lambda *a: False)
    assert blocks.cell_grid(P, far, g.vv_offsets, g.vv_indices, cell_points=8) is None
    monkeypatch.setattr(blocks, "MIN_POINTS", len(P) + 1)
    assert blocks.cell_grid(P, g.edges, g.vv_offsets, g.vv_indices, cell_points=8) is None


@needs_numba
@pytest.mark.parametrize("method", ["volume-edge", "volume-node", "tsur", "laplacian"])
def test_sweeps_in_blocks_agree_with_the_numpy_twin(small_cells, method):
    """The compiled sweeps walk the cells of a phase in parallel, each through its
    part of the phase's batches; the numpy twin runs the batches one after another:
    the same result, the same decisions, and every grain keeps its volume."""
    lab = voronoi(20, 12, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    cls = tc.REGISTRY[(method, "regions")]
    runs = [cls(mesh, regions=regions, backend=b) for b in ("numba", "numpy")]
    for s in runs:
        g = s.geometry
        if getattr(s, "edge_plan", None) is None:  # node operations: blocks as well
            s.schedule = blocks.blocked(node_schedule(g, g.movable), np.arange(g.n_points),
                                        s._grid)
        plan = getattr(s, "edge_plan", None) or s.schedule
        assert plan.cells >= 8 and len(plan.stages) - 1 > 1
        s.run(sweeps=6)
    a, b = runs
    np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, rtol=0,
                               atol=1e-10)
    assert ([(h.get("rejected"), h.get("skipped")) for h in a.history]
            == [(h.get("rejected"), h.get("skipped")) for h in b.history])
    assert np.abs(a.geometry.positions - a.geometry._initial).max() > 0.05
    if method != "laplacian":
        counts = dict(zip(*np.unique(lab, return_counts=True)))
        out = tc.region_meshes(a.to_trimesh(), regions)
        worst = max(abs(m.volume / counts[k] - 1) for k, m in out.items())
        assert worst < 1e-12 * 6


@needs_numba
def test_blocks_change_the_order_not_the_kind_of_result(small_cells, monkeypatch):
    """In blocks the operations run in another (equally exact) order: on a grain
    volume the result is as smooth as unblocked, every grain exact, no face crossed."""
    lab = voronoi(24, 16, 2)
    mesh, regions = tc.interfaces_from_labels(lab)
    cls = tc.REGISTRY[("volume-edge", "regions")]
    blocked_run = cls(mesh, regions=regions).run(6)
    assert blocked_run.edge_plan.cells >= 8
    monkeypatch.setattr(blocks, "MIN_POINTS", 10 ** 9)
    plain = cls(mesh, regions=regions).run(6)
    assert plain.edge_plan.cells == 0
    ra, rb = blocked_run.geometry.roughness(), plain.geometry.roughness()
    assert abs(ra / rb - 1) < 0.1
    assert not np.allclose(blocked_run.geometry.positions, plain.geometry.positions)
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    out = blocked_run.to_trimesh()
    meshes = tc.region_meshes(out, regions)
    assert max(abs(m.volume / counts[k] - 1) for k, m in meshes.items()) < 6e-12
    assert len(tc.checks.crossing_faces(out)) == 0


@pytest.mark.parametrize("backend", [pytest.param("numba", marks=needs_numba), "numpy"])
def test_edge_reach_is_the_longest_extent_along_each_axis(backend):
    """The grid's safety bound (``cell_grid``: cells more than four times as wide as
    the longest edge along each axis), from either twin, against a plain loop."""
    from trimesh_conserve.kernels import layer

    rng = np.random.default_rng(4)
    P = rng.random((500, 3)) * [1.0, 5.0, 20.0] - 3.0
    E = rng.integers(0, 500, (1700, 2)).astype(np.int32)
    expected = np.zeros(3)
    for a, b in E:
        expected = np.maximum(expected, np.abs(P[a] - P[b]))
    np.testing.assert_array_equal(layer("tables", backend).edge_reach(P, E), expected)
    np.testing.assert_array_equal(layer("tables", backend).edge_reach(P, E[:0]), np.zeros(3))
