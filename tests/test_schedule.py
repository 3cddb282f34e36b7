import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import schedule

from _helpers import needs_numba, open_hemisphere


def _adjacent(table):
    n = table.n_vertices
    adj = [set() for _ in range(n)]
    for a, b in table.edges:
        adj[a].add(b)
        adj[b].add(a)
    return adj


def _double_cone(n):
    """Two cones on a ring of n vertices: apexes of valence n (n > 64 forces more
    than 64 edge colours, two mask words)."""
    t_ = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack((np.cos(t_), np.sin(t_), np.zeros(n)))
    v = np.vstack(([0, 0, 1.0], ring, [0, 0, -1.0]))
    f = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]
                 + [[n + 1, 1 + (i + 1) % n, 1 + i] for i in range(n)])
    return trimesh.Trimesh(v, f, process=False)


def _setup(mesh):
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    return t, _adjacent(t)


@pytest.mark.parametrize("mesh", [trimesh.creation.icosphere(2), open_hemisphere(2)])
def test_node_batches_are_independent(mesh):
    t, adj = _setup(mesh)
    movable = ~t.boundary_vertices
    s = schedule.node_schedule(t, movable)
    seen = []
    for batch in s.batches():
        members = set(batch.tolist())
        assert len(members) == len(batch)
        for v in batch:
            assert not (adj[v] & members)
        seen += batch.tolist()
    assert sorted(seen) == list(np.flatnonzero(movable))
    # a valence-6 mesh needs few colours
    assert s.n_batches <= 10
    again = schedule.node_schedule(t, movable)
    assert np.array_equal(s.order, again.order) and np.array_equal(s.offsets, again.offsets)


@pytest.mark.parametrize("mesh", [trimesh.creation.icosphere(2), open_hemisphere(2)])
def test_edge_batches_are_independent(mesh):
    t, adj = _setup(mesh)
    active = ~t.boundary_edges
    s = schedule.edge_schedule(t, active)
    seen = []
    for batch in s.batches():
        ends = t.edges[batch]
        for k, (a, b) in enumerate(ends):
            others = np.delete(ends, k, axis=0).ravel().tolist()
            near = {a, b} | adj[a] | adj[b]
            assert not (near & set(others))
        seen += batch.tolist()
    assert sorted(seen) == list(np.flatnonzero(active))
    assert s.n_batches <= 64


@pytest.mark.parametrize("n", list(range(3, 20)) + [31])
@pytest.mark.parametrize("run", [1, 2])
def test_curve_batches_are_independent_of_what_the_guard_reads(n, run):
    # nothing an operation reads (its window and the guard's neighbourhood) may be
    # written by another operation of the same batch
    pts = np.column_stack((np.cos(np.arange(n)), np.sin(np.arange(n))))
    c = tc.CurveTable(np.vstack((pts, pts)), [0, n, 2 * n], [True, False])
    active = ~c.endpoints & (c.prev >= 0) & (c.next >= 0)
    if run == 2:
        k2 = np.where(c.next >= 0, c.next, 0)
        active &= (c.next >= 0) & ~c.endpoints[k2] & (c.next[k2] >= 0)
        active &= ~(c.closed[c.curve_of_point] & (c.sizes[c.curve_of_point] < 4))
        s = schedule.curve_edge_schedule(c, active)
    else:
        s = schedule.curve_node_schedule(c, active)
    cols, _ = c.guard_window(run)
    seen = []
    for batch in s.batches():
        for a in batch:
            writes = {int(a)} if run == 1 else {int(a), int(c.next[a])}
            for b in batch:
                if a == b:
                    continue
                reads = set(cols[b][cols[b] >= 0].tolist())
                reads |= {int(c.prev[b]), int(b), int(c.next[b])}
                assert not (writes & reads), (a, b)
        seen += batch.tolist()
    assert sorted(seen) == list(np.flatnonzero(active))


def test_guard_neighbourhood_covers_a_short_loop_whole():
    c = tc.CurveTable(np.column_stack((np.cos(np.arange(5)), np.sin(np.arange(5)))),
                      [0, 5], [True])
    cols, whole = c.guard_window(1)
    side = (cols.shape[1] - 1) // 2
    for k in range(5):
        row = cols[k][cols[k] >= 0].tolist()
        assert whole[k] == 1 and cols[k, side] == k
        # every point once, in order along the loop
        assert sorted(row) == list(range(5))
        assert all((b - a) % 5 == 1 for a, b in zip(row, row[1:]))


@needs_numba
def test_numpy_colouring_equals_greedy_in_priority_order():
    from trimesh_conserve.kernels import colour_numba as k
    from trimesh_conserve.kernels import colour_numpy
    for mesh in (trimesh.creation.icosphere(3), _double_cone(80)):
        t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
        act_v = np.ones(t.n_vertices, bool)
        act_v[::7] = False
        act_e = np.ones(t.n_edges, bool)
        act_e[::5] = False
        _, order_v = colour_numpy._priorities(t.n_vertices)
        _, order_e = colour_numpy._priorities(t.n_edges)
        greedy_v = k.greedy_color_nodes(order_v, act_v, t.vv_offsets, t.vv_indices)
        e0 = np.ascontiguousarray(t.edges[:, 0])
        e1 = np.ascontiguousarray(t.edges[:, 1])
        greedy_e = k.greedy_color_edges(order_e, act_e, e0, e1, t.vv_offsets, t.vv_indices,
                                        schedule.edge_color_words(t))
        assert np.array_equal(schedule.node_schedule(t, act_v, "numpy").colors,
                              schedule.Schedule(greedy_v).colors)
        assert np.array_equal(schedule.edge_schedule(t, act_e, "numpy").colors,
                              schedule.Schedule(greedy_e).colors)
    assert greedy_e.max() >= 64


@pytest.mark.parametrize("method", [pytest.param("numba", marks=needs_numba), "numpy"])
def test_both_colourings_are_valid(method):
    mesh = open_hemisphere(2)
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    adj = _adjacent(t)
    s = schedule.edge_schedule(t, ~t.boundary_edges, method)
    for batch in s.batches():
        touched = set()
        for a, b in t.edges[batch]:
            near = {a, b} | adj[a] | adj[b]
            assert not (near & touched) or not ({a, b} & touched)
            touched |= {a, b}
        for i, (a, b) in enumerate(t.edges[batch]):
            for c, d in t.edges[batch][i + 1:]:
                assert not ({c, d} & ({a, b} | adj[a] | adj[b]))


@needs_numba
def test_edge_colours_with_one_mask_word_first_are_the_greedy_colours():
    """The compiled edge colouring tries one 64-bit word of colour masks first and
    takes the bound's words only where 64 colours do not do: the same colours as
    with the bound's words from the start, on a sphere (one word does) and around a
    cone apex of valence 80 (more than 64 colours: the second try)."""
    from trimesh_conserve.kernels import colour_numba as k
    for mesh, many in ((trimesh.creation.icosphere(3), False),
                       (_double_cone(80), True)):
        t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
        active = np.ones(t.n_edges, bool)
        active[::5] = False
        e0 = np.ascontiguousarray(t.edges[:, 0])
        e1 = np.ascontiguousarray(t.edges[:, 1])
        words = schedule.edge_color_words(t)
        assert words > 1
        first = k.color_edges(active, e0, e1, t.vv_offsets, t.vv_indices)
        bound = k.color_edges(active, e0, e1, t.vv_offsets, t.vv_indices, words)
        np.testing.assert_array_equal(first, bound)
        assert (first.max() >= 64) == many and first.min() == -1
        one = k.color_edges(active, e0, e1, t.vv_offsets, t.vv_indices, 1)
        assert (one.min() == -2) == many  # one word alone: stopped where it ran out
