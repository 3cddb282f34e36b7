import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import schedule

from conftest import open_hemisphere


def _adjacent(table):
    n = table.n_vertices
    adj = [set() for _ in range(n)]
    for a, b in table.edges:
        adj[a].add(b)
        adj[b].add(a)
    return adj


@pytest.mark.parametrize("mesh", [trimesh.creation.icosphere(2), open_hemisphere(2)])
def test_node_batches_are_independent(mesh):
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    movable = ~t.boundary_vertices
    s = schedule.node_schedule(t, movable)
    adj = _adjacent(t)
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
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    active = ~t.boundary_edges
    s = schedule.edge_schedule(t, active)
    adj = _adjacent(t)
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


@pytest.mark.parametrize("n", range(3, 14))
@pytest.mark.parametrize("stride", [2, 3])
def test_curve_phases_are_independent(n, stride):
    pts = np.column_stack((np.cos(np.arange(n)), np.sin(np.arange(n))))
    c = tc.CurveTable(np.vstack((pts, pts)), [0, n, 2 * n], [True, False])
    active = ~c.endpoints
    if stride == 3:
        active &= c.next >= 0
        active[c.next >= 0] &= ~c.endpoints[c.next[c.next >= 0]]
    s = schedule._curve_phases(c, active, stride)
    seen = []
    for batch in s.batches():
        for a in batch:
            for b in batch:
                if a == b or c.curve_of_point[a] != c.curve_of_point[b]:
                    continue
                la, lb = c.local_index[a], c.local_index[b]
                gap = abs(la - lb)
                if c.closed[c.curve_of_point[a]]:
                    gap = min(gap, n - gap)
                assert gap >= stride
        seen += batch.tolist()
    assert sorted(seen) == list(np.flatnonzero(active))
