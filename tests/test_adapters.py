import numpy as np
import pytest
import trimesh
from trimesh.path import Path2D
from trimesh.path.entities import Arc, Line

import trimesh_conserve as tc
from trimesh_conserve.adapters import MeshAdapter, PathAdapter
from trimesh_conserve.planar import from_plane, plane_basis, to_plane
from reference import shoelace

from _helpers import load_shared, shared_mesh_path


def test_mesh_round_trip_is_bit_identical(sphere):
    a = MeshAdapter(sphere)
    out = a.to_trimesh(a.vertices)
    assert out is not sphere
    assert np.array_equal(out.vertices, sphere.vertices)
    assert np.array_equal(out.faces, sphere.faces)


def test_smoothing_leaves_the_input_untouched(sphere):
    before = sphere.vertices.copy()
    crc = sphere.identifier_hash
    out = sphere.smooth_conserving(method="volume-edge", sweeps=3)
    assert np.array_equal(sphere.vertices, before)
    assert sphere.identifier_hash == crc
    assert not np.array_equal(out.vertices, before)


@pytest.mark.parametrize("name", ["seam_sphere.obj", "suzanne.ply", "quadknot.obj"])
def test_seams_are_welded_and_move_together(name):
    mesh = load_shared(name)
    a = MeshAdapter(mesh)
    assert a.welded and a.table.n_vertices < len(mesh.vertices)
    # round trip when nothing moves
    same = a.to_trimesh(a.vertices)
    assert np.array_equal(same.vertices, mesh.vertices)
    assert np.array_equal(same.faces, mesh.faces)
    out = tc.smooth(mesh, method="volume-node" if name == "suzanne.ply" else "volume-edge",
                    sweeps=5)
    assert len(out.vertices) == len(mesh.vertices)
    assert np.array_equal(out.faces, mesh.faces)
    # vertices that coincided before still coincide: no cracks
    groups = a.welded_of_original
    ref = out.vertices[a.original_of_welded][groups]
    np.testing.assert_array_equal(out.vertices, ref)
    assert np.abs(out.vertices - mesh.vertices).max() > 0
    if name in ("quadknot.obj", "seam_sphere.obj"):
        assert not mesh.is_watertight  # split at the seam until welded
        welded = mesh.copy()
        welded.merge_vertices(merge_tex=True, merge_norm=True)
        assert welded.is_watertight
        w_out = out.copy()
        w_out.merge_vertices(merge_tex=True, merge_norm=True)
        assert w_out.is_watertight
        assert abs(w_out.volume / welded.volume - 1) < 1e-12


def _loops_path():
    """Outer CCW square, a CW hole, a CCW island inside it, and an open polyline."""
    rng = np.random.default_rng(1)

    def ring(radius, n, cw=False):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = radius * (1 + 0.02 * rng.normal(size=n))
        pts = np.column_stack((r * np.cos(t), r * np.sin(t))) + 10.0
        return pts[::-1] if cw else pts

    outer = ring(9.0, 90)
    hole = ring(6.0, 60, cw=True)
    island = ring(2.0, 30)
    x = np.linspace(25, 35, 40)
    open_line = np.column_stack((x, np.sin(x) + 0.05 * rng.normal(size=40)))
    verts, ents, start = [], [], 0
    for pts, closed in ((outer, True), (hole, True), (island, True), (open_line, False)):
        idx = np.arange(start, start + len(pts))
        ents.append(Line(np.append(idx, start) if closed else idx))
        verts.append(pts)
        start += len(pts)
    return Path2D(entities=ents, vertices=np.vstack(verts))


def test_path_round_trip():
    p = _loops_path()
    a = PathAdapter(p)
    c = a.curves
    assert c.closed.sum() == 3 and (~c.closed).sum() == 1
    out = a.to_path2d(c.points)
    assert out is not p
    assert np.array_equal(out.vertices, p.vertices)
    assert out.area == pytest.approx(p.area, rel=0, abs=0)
    # orientation of every loop is kept as given
    signs = np.sign(c.signed_areas()[c.closed])
    assert list(signs) == [1, -1, 1]
    assert p.area == pytest.approx(np.abs(c.signed_areas()[c.closed]) @ [1, -1, 1])
    for k in range(c.n_curves):
        pts = c.points[c.offsets[k]:c.offsets[k + 1]]
        assert c.signed_areas()[k] == pytest.approx(shoelace(pts), abs=1e-12)


def test_path_smoothing_keeps_every_loop_area():
    p = _loops_path()
    a = PathAdapter(p)
    before = a.curves.signed_areas()
    out = tc.smooth(p, method="area-edge", sweeps=5)
    b = PathAdapter(out)
    np.testing.assert_allclose(b.curves.signed_areas(), before, rtol=1e-12, atol=1e-12)
    assert out.area == pytest.approx(p.area, rel=1e-12)
    assert not np.array_equal(out.vertices, p.vertices)
    # the open polyline kept its end points
    ends = a.vertex_index[a.curves.endpoints]
    assert len(ends) == 2
    np.testing.assert_array_equal(out.vertices[ends], p.vertices[ends])


def test_arcs_are_discretised():
    # a half disk: a line and an arc
    verts = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    p = Path2D(entities=[Line([0, 1]), Arc([1, 2, 0])], vertices=verts)
    a = PathAdapter(p)
    assert a.discretised
    assert a.curves.n_points > 10
    out = a.to_path2d(a.curves.points)
    assert all(type(e).__name__ == "Line" for e in out.entities)
    assert out.area == pytest.approx(abs(a.curves.signed_areas()[0]), rel=1e-12)
    sm = tc.smooth(p, sweeps=5)
    assert sm.area == pytest.approx(out.area, rel=1e-12)


def test_wrench_dxf_round_trip():
    p = trimesh.load(shared_mesh_path("2D/wrench.dxf"))
    a = PathAdapter(p)
    out = a.to_path2d(a.curves.points)
    assert out.area == pytest.approx(p.area, rel=2e-3)  # arcs discretised
    assert a.curves.closed.sum() == 2


def test_plane_basis_round_trip():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    flat = np.column_stack((np.cos(t), np.sin(t), np.zeros_like(t)))
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pts = flat @ R.T + [5.0, -2.0, 1.0]
    origin, basis = plane_basis(pts)
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-14)
    back = from_plane(to_plane(pts, origin, basis), origin, basis)
    np.testing.assert_allclose(back, pts, atol=1e-13)


def test_non_planar_polygon_is_rejected():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.3], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="not planar"):
        plane_basis(pts)
    with pytest.raises(ValueError, match="not planar"):
        tc.smooth_polygon_3d(pts)
    with pytest.raises(ValueError, match="collinear"):
        plane_basis(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float))


def test_scattered_numbering_is_reordered_and_written_back():
    from trimesh_conserve.adapters import morton_order, poor_locality

    base = trimesh.creation.icosphere(5)
    rng = np.random.default_rng(0)
    shuffle = rng.permutation(len(base.vertices))
    rank = np.zeros_like(shuffle)
    rank[shuffle] = np.arange(len(shuffle))
    mesh = trimesh.Trimesh(base.vertices[shuffle] * 1.0, rank[base.faces], process=False)
    assert poor_locality(mesh.faces) and not poor_locality(base.faces)
    a = MeshAdapter(mesh)
    assert not np.array_equal(a.original_of_welded, np.arange(len(mesh.vertices)))
    assert not poor_locality(a.table.faces)
    same = a.to_trimesh(a.vertices)
    assert np.array_equal(same.vertices, mesh.vertices)
    s = tc.VolumeEdgeSmoother(a).run(5)
    out = s.to_trimesh()
    assert np.array_equal(out.faces, mesh.faces)
    assert abs(out.volume / mesh.volume - 1) < 1e-12 * 5
    # the same geometry, numbered well, smooths to a surface just as smooth
    ref = tc.smooth(base, "volume-edge", sweeps=5)
    assert abs(tc.checks.roughness(out) - tc.checks.roughness(ref)) < 0.1
    order = morton_order(mesh.vertices)
    assert sorted(order) == list(range(len(mesh.vertices)))


def test_open_lines_drawn_piece_by_piece_are_joined():
    # an open zig-zag drawn as separate two-point lines (as DXF LINE entities are),
    # some of them reversed, plus a separate closed square made of four lines
    x = np.linspace(0, 10, 21)
    zig = np.column_stack((x, 0.3 * (-1) ** np.arange(21)))
    sq = np.array([[20, 0], [22, 0], [22, 2], [20, 2]], float)
    verts = np.vstack((zig, sq))
    ents = [Line([k + 1, k] if k % 3 == 0 else [k, k + 1]) for k in range(20)]
    ents += [Line([21 + k, 21 + (k + 1) % 4]) for k in range(4)]
    p = Path2D(entities=ents, vertices=verts, process=False)
    a = PathAdapter(p)
    c = a.curves
    assert c.n_curves == 2
    assert sorted(c.sizes.tolist()) == [4, 21]
    open_curve = int(np.flatnonzero(~c.closed)[0])
    pts = c.points[c.offsets[open_curve]:c.offsets[open_curve + 1]]
    assert {tuple(pts[0]), tuple(pts[-1])} == {tuple(zig[0]), tuple(zig[-1])}
    assert np.allclose(np.abs(np.diff(pts[:, 0])), 0.5)  # in order along the zig-zag
    out = tc.smooth(p, "area-edge", sweeps=5)
    b = PathAdapter(out).curves
    # the interior joints moved, the two free ends did not, the chord area is kept
    assert np.abs(out.vertices[1:20] - p.vertices[1:20]).max() > 0.05
    np.testing.assert_array_equal(out.vertices[[0, 20]], p.vertices[[0, 20]])
    np.testing.assert_allclose(b.signed_areas(), c.signed_areas(), rtol=1e-12, atol=1e-12)
    assert np.array_equal(a.to_path2d(c.points).vertices, p.vertices)


def test_branching_open_lines_keep_the_branch_point():
    verts = np.array([[0, 0], [1, 0], [2, 0.5], [3, 0], [2, 1.5], [2, 3.0]], float)
    ents = [Line([0, 1]), Line([1, 2]), Line([2, 3]), Line([2, 4]), Line([4, 5])]
    p = Path2D(entities=ents, vertices=verts, process=False)
    a = PathAdapter(p)
    branch = np.flatnonzero(a.vertex_index == 2)
    assert len(branch) >= 2 and a.shared[branch].all()  # used by several curves: fixed
    out = tc.smooth(p, "area-node", sweeps=3)
    np.testing.assert_array_equal(out.vertices[2], p.vertices[2])
