import glob
import os

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.adapters import PathAdapter
from trimesh_conserve.checks import turning_angles
from trimesh_conserve.kernels import have_numba
from trimesh_conserve.samples import _path_from_loops, pixel_disk, pixel_outline
from reference import area_node_loop, shoelace, tsur_2d_loop

from _helpers import SHARED, needs_numba, shared_mesh_path

BACKENDS = ["numpy"] + (["numba"] if have_numba() else [])


def star(n=12, r_out=2.0, r_in=1.0, center=(0.0, 0.0)):
    t = np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, r_out, r_in)
    return np.column_stack((r * np.cos(t), r * np.sin(t))) + center


def noisy_ring(n=120, radius=5.0, noise=0.05, seed=0, cw=False, center=(0.0, 0.0)):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius * (1 + noise * rng.normal(size=n))
    pts = np.column_stack((r * np.cos(t), r * np.sin(t))) + center
    return pts[::-1] if cw else pts


def many_loops():
    """Islands with holes, both orientations, plus open polylines."""
    loops, closed = [], []
    rng = np.random.default_rng(4)
    for k in range(6):
        c = (30.0 * k, 0.0)
        loops.append(noisy_ring(150, 10.0, 0.03, seed=k, center=c))
        closed.append(True)
        loops.append(noisy_ring(80, 5.0, 0.03, seed=100 + k, cw=True, center=c))
        closed.append(True)
    for k in range(3):
        x = np.linspace(0, 10, 60)
        loops.append(np.column_stack((x, np.sin(x) + 0.1 * rng.normal(size=60))) + [0, 30 + 5 * k])
        closed.append(False)
    return loops, closed


def table_of(loops, closed):
    sizes = [len(p) for p in loops]
    off = np.concatenate(([0], np.cumsum(sizes)))
    return tc.CurveTable(np.vstack(loops), off, closed)


@pytest.mark.parametrize("method", ["area-node", "area-edge"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("relax", [1.0, 0.35])
def test_every_loop_keeps_its_signed_area(method, backend, relax):
    loops, closed = many_loops()
    curves = table_of(loops, closed)
    cls = tc.AreaNodeSmoother if method == "area-node" else tc.AreaEdgeSmoother
    s = cls(curves, relax=relax, backend=backend)
    before = np.array([shoelace(p) for p in loops])
    for sweep in range(1, 11):
        s.sweep()
        P = s.positions
        after = np.array([shoelace(P[a:b])
                          for a, b in zip(curves.offsets[:-1], curves.offsets[1:])])
        drift = np.abs(after - before) / np.abs(before)
        assert drift.max() <= 1e-12 * sweep, (sweep, drift.max())
        np.testing.assert_allclose(curves.signed_areas(P), after, rtol=1e-13, atol=1e-12)
    # end points of open curves never moved
    ends = curves.endpoints
    np.testing.assert_array_equal(s.positions[ends], curves.points[ends])
    assert s.history[-1]["drift"] <= 1e-11
    assert np.abs(s.positions - curves.points).max() > 1e-3


@pytest.mark.parametrize("method", ["area-node", "area-edge"])
def test_through_path2d_and_trimesh_area(method):
    loops, closed = many_loops()
    path = _path_from_loops(loops, closed)
    area0 = path.area
    per_loop0 = PathAdapter(path).curves.signed_areas()
    out = path.smooth_conserving(method=method, sweeps=10)
    assert out is not path
    assert abs(out.area / area0 - 1) <= 1e-12 * 10
    per_loop1 = PathAdapter(out).curves.signed_areas()
    np.testing.assert_allclose(per_loop1, per_loop0, rtol=1e-11)
    assert len(out.polygons_full) == len(path.polygons_full) == 6
    assert np.array_equal(path.vertices, _path_from_loops(loops, closed).vertices)


@pytest.mark.parametrize("method", ["area-node", "area-edge"])
@needs_numba
def test_numba_and_numpy_agree(method):
    loops, closed = many_loops()
    curves = table_of(loops, closed)
    cls = tc.AreaNodeSmoother if method == "area-node" else tc.AreaEdgeSmoother
    a = cls(curves, backend="numba").run(10)
    b = cls(curves, backend="numpy").run(10)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    assert [h["rejected"] for h in a.history] == [h["rejected"] for h in b.history]


def _assert_matches_loop(cls, pts, closed, sweeps, reference):
    """The smoother equals a point-by-point reference run in the schedule's order."""
    curves = tc.CurveTable(pts, [0, len(pts)], [closed])
    s = cls(curves, guard=False)
    order = s.schedule.order.tolist()
    ref = pts.copy()
    for _ in range(sweeps):
        s.sweep()
        ref = reference(ref, order, closed=closed)
    np.testing.assert_allclose(s.positions, ref, atol=1e-12)


def test_area_node_equals_the_thesis_algorithm_in_the_same_order():
    _assert_matches_loop(tc.AreaNodeSmoother, noisy_ring(40, seed=3), True, 3, area_node_loop)


@pytest.mark.parametrize("closed", [True, False])
def test_tsur_2d_is_the_edge_relaxation(closed):
    """Thesis Alg 6 (TSUR 2-D) as printed gives what area-edge gives."""
    pts = noisy_ring(37, seed=5) if closed else np.column_stack(
        (np.linspace(0, 6, 37), np.random.default_rng(1).normal(scale=0.2, size=37)))
    _assert_matches_loop(tc.AreaEdgeSmoother, pts, closed, 4, tsur_2d_loop)
    # and the public method names agree
    path = _path_from_loops([pts], [closed])
    a = tc.smooth(path, "tsur", sweeps=4)
    b = tc.smooth(path, "area-edge", sweeps=4)
    assert np.array_equal(a.vertices, b.vertices)


def test_regular_star_is_left_unchanged_by_area_node_and_smoothed_by_area_edge():
    pts = star()
    path = _path_from_loops([pts], [True])
    node = tc.AreaNodeSmoother(path).run(10)
    np.testing.assert_allclose(node.positions, node.geometry.curves.points, atol=1e-12)
    edge = tc.AreaEdgeSmoother(path).run(10)
    moved = np.abs(edge.positions - edge.geometry.curves.points).max()
    assert moved > 0.1
    r = np.linalg.norm(edge.positions, axis=1)
    assert r.std() < 0.5 * np.linalg.norm(pts, axis=1).std()
    out = edge.to_path2d()
    assert out.area == pytest.approx(path.area, rel=1e-12)


def test_pixel_disk_turns_toward_a_circle():
    path = pixel_disk(radius=15.5)
    c0 = PathAdapter(path).curves
    pts0 = c0.points
    out = path.smooth_conserving(method="area-edge", sweeps=20)
    pts1 = PathAdapter(out).curves.points
    assert out.area == pytest.approx(path.area, rel=1e-12 * 20)
    turn0 = turning_angles(pts0).mean()
    turn1 = turning_angles(pts1).mean()
    assert turn1 < 0.25 * turn0
    r0 = np.linalg.norm(pts0 - pts0.mean(axis=0), axis=1)
    r1 = np.linalg.norm(pts1 - pts1.mean(axis=0), axis=1)
    assert r1.std() < 0.5 * r0.std()
    # area-node, tangential only, still straightens the stairs somewhat
    node = path.smooth_conserving(method="area-node", sweeps=20)
    assert node.area == pytest.approx(path.area, rel=1e-12 * 20)


def test_disk_with_a_hole():
    g = np.arange(-20, 20) + 0.5
    x, y = np.meshgrid(g, g)
    outer = pixel_outline(x * x + y * y <= 18.5 ** 2) - 20
    inner = pixel_outline(x * x + y * y <= 7.5 ** 2)[::-1] - 20  # clockwise hole
    path = _path_from_loops([outer, inner], [True, True])
    assert path.area == pytest.approx(shoelace(outer) + shoelace(inner))
    out = path.smooth_conserving(sweeps=15)
    assert out.area == pytest.approx(path.area, rel=1e-12 * 15)


def test_open_noisy_curve_with_fixed_ends():
    # Kuprat's Fig. 6 setting: an open noisy curve, 10 sweeps of edge relaxation
    rng = np.random.default_rng(0)
    x = np.linspace(0, 10, 101)
    y = np.where((x > 3) & (x < 7), 1.0, 0.0) + 0.15 * rng.normal(size=x.size)
    y[[0, -1]] = 0.0
    pts = np.column_stack((x, y))
    path = _path_from_loops([pts], [False])
    chord0 = shoelace(pts)
    s = tc.AreaEdgeSmoother(path).run(10)
    P = s.positions
    np.testing.assert_array_equal(P[[0, -1]], pts[[0, -1]])
    assert abs(shoelace(P) - chord0) <= 1e-12 * abs(chord0) * 10
    assert turning_angles(P, closed=False).mean() < 0.5 * turning_angles(pts, closed=False).mean()


def test_fixed_points_stay():
    pts = noisy_ring(60)
    path = _path_from_loops([pts], [True])
    s = tc.AreaEdgeSmoother(path, fixed=[0, 10, 20])
    s.run(5)
    idx = PathAdapter(path).map_vertex_indices([0, 10, 20])
    np.testing.assert_array_equal(s.positions[idx], s.geometry.curves.points[idx])


def test_guard_refuses_crossings():
    # a deep narrow notch: pulling the notch bottom to the chord crosses the far side
    pts = np.array([[0, 0], [4, 0], [4, 3], [2.05, 3], [2.0, 0.2], [1.95, 3], [0, 3]], float)
    curves = tc.CurveTable(pts, [0, len(pts)], [True])
    guarded = tc.AreaNodeSmoother(curves, guard=True)
    guarded.sweep()
    free = tc.AreaNodeSmoother(curves, guard=False)
    free.sweep()
    assert guarded.history[0]["rejected"] >= 1
    assert free.history[0]["rejected"] == 0
    for s in (guarded, free):
        assert abs(curves.signed_areas(s.positions)[0] - shoelace(pts)) < 1e-12


def test_relax_scales_the_node_move():
    pts = noisy_ring(30)
    curves = tc.CurveTable(pts, [0, 30], [True])
    full = tc.AreaNodeSmoother(curves, guard=False)
    half = tc.AreaNodeSmoother(curves, guard=False, relax=0.5)
    full.sweep()
    half.sweep()
    # the first batch reads only unmoved points, so its moves scale exactly
    first = full.schedule.order[full.schedule.offsets[0]:full.schedule.offsets[1]]
    np.testing.assert_allclose(half.positions[first] - pts[first],
                               0.5 * (full.positions[first] - pts[first]), atol=1e-13)


def test_polygon_in_space_example_3_1():
    tri = np.array([[1.0, 1.0, 1.0], [3.0, 3.0, 2.0], [2.0, 3.0, -1.0]])
    out = tc.smooth_polygon_3d(tri, "area-node", sweeps=1, fixed=[0, 2])
    x0, x2 = tri[0], tri[2]
    mid = 0.5 * (x0 + x2)
    # the moved point sits over the middle of X0X2, in the plane, with the same
    # signed (vector) area as before
    assert abs((out[1] - mid) @ (x2 - x0)) < 1e-12
    n = np.cross(tri[1] - x0, x2 - x0)
    assert abs((out[1] - x0) @ n) < 1e-12 * np.linalg.norm(n)
    np.testing.assert_allclose(np.cross(out[1] - x0, x2 - x0), n, atol=1e-12)
    # the value that keeps the orientation: the thesis prints its mirror image
    thesis = np.array([-0.056, 0.889, -1.889])
    np.testing.assert_allclose(out[1], 2 * mid - thesis, atol=2e-3)
    np.testing.assert_allclose(out[1], [3.0556, 3.1111, 1.8889], atol=1e-4)
    np.testing.assert_array_equal(out[[0, 2]], tri[[0, 2]])


@pytest.mark.parametrize("method", ["area-node", "area-edge", "tsur"])
def test_polygon_in_space_stays_planar_and_keeps_area(method):
    rng = np.random.default_rng(7)
    pts2 = noisy_ring(50, radius=2.0, noise=0.1, seed=2)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pts = np.column_stack((pts2, np.zeros(50))) @ R.T + [10.0, -3.0, 4.0]
    out = tc.smooth_polygon_3d(pts, method, sweeps=10)

    def vector_area(p):
        c = p - p.mean(axis=0)
        return 0.5 * np.cross(c, np.roll(c, -1, axis=0)).sum(axis=0)

    a0, a1 = vector_area(pts), vector_area(out)
    np.testing.assert_allclose(a1, a0, rtol=0, atol=1e-12 * 10 * np.linalg.norm(a0))
    normal = a0 / np.linalg.norm(a0)
    heights = (out - pts[0]) @ normal
    assert np.abs(heights).max() < 1e-12 * 20
    assert np.abs(out - pts).max() > 1e-3


# the real drawings, or (in a clone without ../shared) the stand-in built in code
DXF = sorted(glob.glob(os.path.join(SHARED, "2D", "*.dxf"))) or ["2D/wrench.dxf"]


@pytest.mark.parametrize("path", DXF, ids=os.path.basename)
@pytest.mark.parametrize("method", ["area-node", "area-edge"])
def test_shared_drawings(path, method):
    drawing = trimesh.load(path if os.path.isabs(path) else shared_mesh_path(path))
    adapter = PathAdapter(drawing)
    before = adapter.curves.signed_areas()
    s = tc.smooth.__globals__["make_smoother"](drawing, method)
    s.run(10)
    after = s.geometry.curves.signed_areas(s.positions)
    closed = adapter.curves.closed
    scale = np.maximum(np.abs(before), 1e-300)
    assert (np.abs(after - before) / scale)[closed].max() <= 1e-11
    out = s.to_path2d()
    discretised = adapter.to_path2d(adapter.curves.points)
    assert out.area == pytest.approx(discretised.area, rel=1e-11)


def test_tsur_on_a_curve_is_the_edge_relaxation_through_the_registry():
    path = pixel_disk()
    assert tc.REGISTRY[("tsur", "curve")] is tc.AreaEdgeSmoother
    out = tc.smooth(path, "tsur", sweeps=5)
    assert np.array_equal(out.vertices, tc.smooth(path, "area-edge", sweeps=5).vertices)
    # the surface class does not turn into another class: it points to the right call
    with pytest.raises(ValueError, match="method='tsur'.*AreaEdgeSmoother"):
        tc.TsurSmoother(path)
