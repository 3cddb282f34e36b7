import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import checks
from trimesh_conserve.api import make_smoother
from trimesh_conserve.kernels import have_numba
from trimesh_conserve.samples import noisy_box, voxel_ball, voxel_torus
from reference import volume_node_loop

from _helpers import load_shared, needs_numba, noisy_sphere, open_hemisphere

METHODS = ["volume-node", "volume-edge", "tsur"]
BACKENDS = ["numpy"] + (["numba"] if have_numba() else [])


def subdivided_cube(levels=3):
    m = trimesh.creation.box()
    for _ in range(levels):
        m = m.subdivide()
    m.merge_vertices()
    return m


def closed_meshes():
    return {
        "noisy_icosphere": lambda: noisy_sphere(3, 0.25),
        "noisy_icosphere_fine": lambda: noisy_sphere(4, 0.25, seed=1),
        "voxel_ball": voxel_ball,
        "voxel_torus": voxel_torus,
        "subdivided_cube": subdivided_cube,
    }


def cone_volume(vertices, faces, point):
    v = np.asarray(vertices) - point
    return np.einsum("ij,ij->i", v[faces[:, 0]], np.cross(v[faces[:, 1]], v[faces[:, 2]])).sum() / 6


def assert_conserved_each_sweep(mesh, method, sweeps=10, **kw):
    s = make_smoother(mesh, method, **kw)
    v0 = mesh.volume
    for k in range(1, sweeps + 1):
        s.sweep()
        v = s.to_trimesh().volume  # trimesh's own volume
        assert abs(v / v0 - 1) <= 1e-12 * k, (method, k, v / v0 - 1)
    return s


@pytest.mark.parametrize("name", list(closed_meshes()))
@pytest.mark.parametrize("method", METHODS)
def test_closed_meshes_keep_their_volume(name, method):
    mesh = closed_meshes()[name]()
    s = assert_conserved_each_sweep(mesh, method)
    out = s.to_trimesh()
    if name.startswith("noisy") or method != "volume-node":
        # single-node moves are tangential: on stair steps and on a clean cube they
        # redistribute vertices but cannot lower the dihedral angles (thesis 4.1)
        if name != "subdivided_cube":
            assert checks.roughness(out) < checks.roughness(mesh)
    assert np.abs(out.vertices - mesh.vertices).max() > 1e-3
    assert len(s.history) == 10
    h = s.history[-1]
    assert set(h) >= {"sweep", "volume", "drift", "max_move", "rejected", "seconds"}
    assert h["drift"] < 1e-12 * 10 and h["max_move"] > 0


@pytest.mark.parametrize("name", ["fandisk.obj", "torus.STL", "featuretype.STL"])
@pytest.mark.parametrize("method", METHODS)
def test_shared_meshes_keep_their_volume(name, method):
    mesh = load_shared(name)
    assert_conserved_each_sweep(mesh, method, sweeps=5)


@pytest.mark.parametrize("name, bodies", [("two_bodies.ply", 2), ("rabbit.obj", 9)])
@pytest.mark.parametrize("method", METHODS)
def test_every_body_of_a_multi_body_mesh(method, name, bodies):
    mesh = load_shared(name)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    before = checks.body_volumes(mesh)
    assert len(before) == bodies
    out = tc.smooth(mesh, method, sweeps=10)
    after = checks.body_volumes(out)
    np.testing.assert_allclose(after, before, rtol=1e-11)


@pytest.mark.parametrize("method", METHODS)
def test_translation_gives_the_translated_result(method):
    mesh = noisy_sphere(3, 0.25)
    shift = np.array([1000.0, -1000.0, 1000.0])
    far = trimesh.Trimesh(mesh.vertices + shift, mesh.faces, process=False)
    a = tc.smooth(mesh, method, sweeps=10)
    b = tc.smooth(far, method, sweeps=10)
    np.testing.assert_allclose(b.vertices - shift, a.vertices, rtol=0, atol=1e-9)
    back = trimesh.Trimesh(b.vertices - shift, b.faces, process=False)
    assert abs(back.volume / mesh.volume - 1) < 1e-9


@pytest.mark.parametrize("method", METHODS)
def test_rotation_gives_the_rotated_result(method):
    mesh = noisy_sphere(3, 0.25)
    R = trimesh.transformations.random_rotation_matrix(np.random.default_rng(5).random(3))[:3, :3]
    turned = trimesh.Trimesh(mesh.vertices @ R.T, mesh.faces, process=False)
    a = tc.smooth(mesh, method, sweeps=10)
    b = tc.smooth(turned, method, sweeps=10)
    moved = np.abs(a.vertices - mesh.vertices).max()
    assert moved > 0.01  # something happened
    np.testing.assert_allclose(b.vertices @ R, a.vertices, rtol=0, atol=1e-9)
    assert abs(b.volume / mesh.volume - 1) < 1e-12 * 10


@pytest.mark.parametrize("method", METHODS)
@needs_numba
def test_numba_and_numpy_agree(method):
    mesh = noisy_sphere(3, 0.4, seed=2)
    a = make_smoother(mesh, method, backend="numba").run(10)
    b = make_smoother(mesh, method, backend="numpy").run(10)
    np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, rtol=0, atol=1e-10)
    assert [h["rejected"] for h in a.history] == [h["rejected"] for h in b.history]


def test_volume_node_matches_the_thesis_algorithm_in_the_same_order():
    mesh = noisy_sphere(2, 0.2)
    s = tc.VolumeNodeSmoother(mesh, guard=False)
    order = s._nodes.schedule.order.tolist()
    P0, faces = s.geometry.positions.copy(), s.geometry.table.faces
    s.sweep()
    ref = volume_node_loop(P0, faces, order)
    np.testing.assert_allclose(s.geometry.positions, ref, atol=1e-13)


def test_exact_volume_change_of_an_edge_move():
    # 6 dV = a.A1 + b.A2 + b.(v x a) with v = Pa - Pb (the volume-edge docstring)
    mesh = noisy_sphere(2, 0.3)
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    rng = np.random.default_rng(0)
    V = mesh.vertices

    def area_vector(P, i):
        s = slice(t.vf_offsets[i], t.vf_offsets[i + 1])
        return np.cross(P[t.vf_next[s]] - P[i], P[t.vf_prev[s]] - P[i]).sum(axis=0)

    for e in rng.choice(t.n_edges, 20, replace=False):
        i, j = t.edges[e]
        pa, pb = t.edge_wings[e]
        a, b = rng.normal(scale=0.05, size=(2, 3))
        P = V.copy()
        P[i] += a
        P[j] += b
        dv = trimesh.Trimesh(P, mesh.faces, process=False).volume - mesh.volume
        predicted = (a @ area_vector(V, i) + b @ area_vector(V, j)
                     + b @ np.cross(V[pa] - V[pb], a)) / 6
        assert dv == pytest.approx(predicted, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("relax", [0.1, 1.0])
def test_open_hemisphere(method, relax):
    mesh = open_hemisphere(3, 0.2)
    t = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
    s = make_smoother(mesh, method, relax=relax)
    s.run(10)
    out = s.to_trimesh()
    b = t.boundary_vertices
    np.testing.assert_array_equal(out.vertices[b], mesh.vertices[b])
    for point in (np.zeros(3), np.array([0.3, -2.0, 5.0]), mesh.vertices[b][0]):
        v0 = cone_volume(mesh.vertices, mesh.faces, point)
        v1 = cone_volume(out.vertices, out.faces, point)
        assert abs(v1 - v0) <= 1e-12 * 10 * abs(v0)
    assert checks.roughness(out) < checks.roughness(mesh)


def test_relax_slows_the_edge_smoother():
    mesh = open_hemisphere(3, 0.2)
    moves = {}
    for relax in (0.1, 0.5, 1.0):
        out = make_smoother(mesh, "volume-edge", relax=relax).run(1).to_trimesh()
        moves[relax] = np.linalg.norm(out.vertices - mesh.vertices, axis=1).mean()
    assert moves[0.1] < moves[0.5] < moves[1.0]


@pytest.mark.parametrize("method", METHODS)
def test_bunny_scan_with_holes(method):
    mesh = load_shared("bunny.ply")
    with pytest.raises(ValueError, match="non_manifold='pin'"):
        tc.smooth(mesh, method)
    s = make_smoother(mesh, method, non_manifold="pin")
    s.run(10)
    out = s.to_trimesh()
    t = s.geometry.table
    held = t.boundary_vertices | t.nonmanifold_vertices
    welded_out = s.positions
    np.testing.assert_array_equal(welded_out[held], s.geometry.adapter.vertices[held])
    for point in (mesh.vertices.mean(axis=0), np.zeros(3)):
        v0 = cone_volume(mesh.vertices, mesh.faces, point)
        v1 = cone_volume(out.vertices, out.faces, point)
        assert abs(v1 - v0) <= 1e-12 * 10 * abs(v0)
    assert np.abs(out.vertices - mesh.vertices).max() > 0


def test_creases_stay_on_a_box():
    box = noisy_box()
    # shift the crease vertices along their box edges, unevenly
    v = box.vertices.copy()
    on = np.abs(np.abs(v) - 0.5) < 1e-9
    edge = on.sum(axis=1) == 2
    free_axis = np.argmin(on, axis=1)
    rng = np.random.default_rng(5)
    v[edge, free_axis[edge]] += rng.uniform(-0.03, 0.03, size=int(edge.sum()))
    box = trimesh.Trimesh(v, box.faces, process=False)
    s = tc.VolumeEdgeSmoother(box, feature_angle=60)
    g = s.geometry
    corners = ~g.movable & ~g.table.boundary_vertices
    assert corners.sum() == 8
    crease = g.crease_n0 >= 0
    P0 = g.positions.copy()
    s.run(10)
    P = g.positions
    np.testing.assert_array_equal(P[corners], P0[corners])
    # crease vertices slide along their box edge: two coordinates stay at +-0.5
    on_edge = np.sort(np.abs(np.abs(P[crease]) - 0.5), axis=1)[:, :2]
    along = np.abs(P[crease] - P0[crease]).max()
    assert along > 1e-3
    assert on_edge.max() < 0.05 * along
    out = s.to_trimesh()
    assert abs(out.volume / box.volume - 1) < 1e-12 * 10


def test_fandisk_creases_stay_sharp():
    mesh = load_shared("fandisk.obj")
    mesh.merge_vertices()
    s = tc.VolumeEdgeSmoother(mesh, feature_angle=30)
    crease = s.geometry.crease_edges.copy()
    assert crease.sum() > 100
    t = s.geometry.table
    before = t.dihedral_angles(s.geometry.positions)[crease].mean()
    s.run(10)
    after = t.dihedral_angles(s.geometry.positions)[crease].mean()
    plain = tc.VolumeEdgeSmoother(mesh).run(10)
    blunt = t.dihedral_angles(plain.geometry.positions)[crease].mean()
    print(f"fandisk crease dihedral: {before:.2f} -> {after:.2f} deg "
          f"(without feature_angle: {blunt:.2f})")
    assert after > 0.9 * before
    assert blunt < after
    assert abs(s.to_trimesh().volume / mesh.volume - 1) < 1e-12 * 10


def _normals(P, faces):
    return np.cross(P[faces[:, 1]] - P[faces[:, 0]], P[faces[:, 2]] - P[faces[:, 0]])


@pytest.mark.parametrize("method", METHODS)
def test_guard_on_a_very_noisy_sphere(method):
    mesh = noisy_sphere(3, 0.5, seed=3)
    s = make_smoother(mesh, method)
    f = s.geometry.table.faces  # in the smoother's working vertex order

    def inward(P):  # against the true (radial) orientation of the sphere
        return np.einsum("ij,ij->i", _normals(P, f), P[f].mean(axis=1)) <= 0

    P0 = s.geometry.positions.copy()
    folded0 = inward(P0)
    assert folded0.sum() > 100  # the noise folds many faces
    ref = s.face_ref
    good = np.einsum("ij,ij->i", _normals(P0, f), ref) > 0
    for _ in range(10):
        s.sweep()
        P = s.geometry.positions
        # no well-oriented face is ever inverted or collapsed by the smoother
        assert not np.any(good & (np.einsum("ij,ij->i", _normals(P, f), ref) <= 0))
        assert not np.any(good & (np.einsum("ij,ij->i", _normals(P, f), _normals(P, f)) <= 0))
    assert abs(s.to_trimesh().volume / mesh.volume - 1) < 1e-12 * 10
    assert sum(h["rejected"] for h in s.history) > 0
    folded = inward(s.geometry.positions).sum()
    print(f"{method}: folded faces {folded0.sum()} -> {folded}")
    # the smoother unfolds what the noise folded; tangential moves leave a few folds
    assert folded < (0.1 if method == "volume-node" else 0.02) * folded0.sum()


def test_guard_rejects_a_flipping_move():
    # a fan whose ring centroid lies outside the ring's kernel: moving the centre
    # there would flip faces; the guard refuses, without it the faces flip
    ang = np.radians([0, 10, 60, 120, 180, 240, 300, 350])
    rad = np.array([10.0, 0.3, 1, 1, 1, 1, 1, 0.3])
    ring = np.column_stack((rad * np.cos(ang), rad * np.sin(ang), np.zeros(8)))
    v = np.vstack(([0.0, 0.0, 0.0], ring))
    f = np.array([[0, 1 + k, 1 + (k + 1) % 8] for k in range(8)])
    mesh = trimesh.Trimesh(v, f, process=False)
    assert np.all(_normals(v, f)[:, 2] > 0)
    for backend in BACKENDS:
        guarded = tc.VolumeNodeSmoother(mesh, backend=backend, fixed=np.arange(1, 9)).run(1)
        assert guarded.history[0]["rejected"] == 1
        np.testing.assert_array_equal(guarded.to_trimesh().vertices, v)
        free = tc.VolumeNodeSmoother(mesh, backend=backend, fixed=np.arange(1, 9),
                                     guard=False).run(1)
        assert free.history[0]["rejected"] == 0
        assert np.any(_normals(free.to_trimesh().vertices, f)[:, 2] <= 0)


def test_kuprat_cube_approaches_a_sphere():
    cube = subdivided_cube(3)

    def spread(P):
        r = np.linalg.norm(P - P.mean(axis=0), axis=1)
        return r.std() / r.mean()

    def sphericity(m):  # isoperimetric quotient, 1 for a sphere
        return 36 * np.pi * m.volume ** 2 / m.area ** 3

    s = tc.VolumeEdgeSmoother(cube, relax=1.0)
    s0, q0 = spread(cube.vertices), sphericity(cube)
    s.run(10)
    m10 = s.to_trimesh()
    s.run(90)
    m100 = s.to_trimesh()
    print(f"cube radius spread {s0:.4f} -> {spread(m10.vertices):.4f} (10) -> "
          f"{spread(m100.vertices):.4f} (100); sphericity {q0:.3f} -> "
          f"{sphericity(m10):.3f} -> {sphericity(m100):.3f}")
    assert spread(m10.vertices) < 0.5 * s0
    assert spread(m100.vertices) < 0.6 * s0
    assert sphericity(m10) > 0.9 > q0
    assert sphericity(m100) > 0.9
    assert abs(m10.volume / cube.volume - 1) < 1e-12 * 10
    assert abs(m100.volume / cube.volume - 1) < 1e-12 * 100


def test_tol_stops_early():
    mesh = noisy_sphere(2, 0.2)
    s = tc.VolumeNodeSmoother(mesh).run(sweeps=500, tol=1e-2)
    assert len(s.history) < 500
    limit = 1e-2 * s.geometry.mean_edge_length
    def settled(prev, h):
        return h["max_move"] < limit or prev - h["roughness"] < 1e-2 * prev

    r = [h["roughness"] for h in s.history]
    r0 = tc.VolumeNodeSmoother(mesh).geometry.roughness()
    prev = [r0] + r[:-1]
    assert settled(prev[-1], s.history[-1])
    assert not any(settled(p, h) for p, h in zip(prev[:-1], s.history[:-1]))


def test_fixed_vertices_do_not_move():
    mesh = noisy_sphere(2, 0.2)
    out = tc.smooth(mesh, "volume-edge", fixed=[0, 5, 7], sweeps=5)
    np.testing.assert_array_equal(out.vertices[[0, 5, 7]], mesh.vertices[[0, 5, 7]])
    mask = np.zeros(len(mesh.vertices), bool)
    mask[:20] = True
    out = tc.smooth(mesh, "tsur", fixed=mask, sweeps=5)
    np.testing.assert_array_equal(out.vertices[:20], mesh.vertices[:20])


def test_volume_node_leaves_a_regular_star_polyhedron_alone_but_edge_does_not():
    # thesis: single-node relaxation cannot move a star-shaped polyhedron normal-wise
    ico = trimesh.creation.icosphere(1)
    v = ico.vertices * np.where(np.arange(len(ico.vertices)) < 12, 1.3, 1.0)[:, None]
    star = trimesh.Trimesh(v, ico.faces, process=False)
    node = tc.smooth(star, "volume-node", sweeps=5)
    edge = tc.smooth(star, "volume-edge", sweeps=5)
    r = lambda m: np.linalg.norm(m.vertices, axis=1)  # noqa: E731
    assert r(edge)[:12].mean() - r(edge)[12:].mean() < r(node)[:12].mean() - r(node)[12:].mean()


def test_stair_steps_need_edge_relaxation():
    # single-node moves are tangential: they cannot take stair steps out (thesis
    # section 4.1, last remark); edge relaxation and TSUR can
    ball = voxel_ball()
    r0 = checks.roughness(ball)
    node = checks.roughness(tc.smooth(ball, "volume-node", sweeps=10))
    edge = checks.roughness(tc.smooth(ball, "volume-edge", sweeps=10))
    tsur = checks.roughness(tc.smooth(ball, "tsur", sweeps=10))
    assert edge < r0 / 3 and tsur < r0 / 3
    assert node > edge and node > tsur


@pytest.mark.parametrize("method", METHODS)
def test_inverse_edge_length_targets(method):
    mesh = noisy_sphere(3, 0.3, seed=4)
    s = assert_conserved_each_sweep(mesh, method, sweeps=5, weights="edge")
    assert checks.roughness(s.to_trimesh()) < checks.roughness(mesh)
    if have_numba():
        a = make_smoother(mesh, method, weights="edge", backend="numba").run(5)
        b = make_smoother(mesh, method, weights="edge", backend="numpy").run(5)
        np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, atol=1e-10)
    with pytest.raises(ValueError, match="cotangent"):
        make_smoother(mesh, method, weights="cotangent")


def test_weighted_node_target_is_the_weighted_ring_mean():
    mesh = noisy_sphere(2, 0.3, seed=5)
    s = tc.VolumeNodeSmoother(mesh, weights="edge", guard=False)
    t = s.geometry.table
    P0 = s.geometry.positions.copy()
    first = s._nodes.schedule.order[s._nodes.schedule.offsets[0]:s._nodes.schedule.offsets[1]]
    s.sweep()
    for i in first[:20]:  # the first batch reads only unmoved positions
        nb = t.vv_indices[t.vv_offsets[i]:t.vv_offsets[i + 1]]
        w = 1 / np.linalg.norm(P0[nb] - P0[i], axis=1)
        d = (w[:, None] * P0[nb]).sum(axis=0) / w.sum() - P0[i]
        sl = slice(t.vf_offsets[i], t.vf_offsets[i + 1])
        A = np.cross(P0[t.vf_next[sl]] - P0[i], P0[t.vf_prev[sl]] - P0[i]).sum(axis=0)
        d -= (d @ A) / (A @ A) * A
        np.testing.assert_allclose(s.geometry.positions[i], P0[i] + d, atol=1e-13)


@pytest.mark.parametrize("weights", ["umbrella", "edge"])
def test_edge_move_is_the_joint_target_plus_a_common_shift(weights):
    mesh = noisy_sphere(2, 0.3, seed=6)
    s = tc.VolumeEdgeSmoother(mesh, weights=weights, guard=False)
    t = s.geometry.table
    P0 = s.geometry.positions.copy()
    sched = s._edges.schedule
    first = np.ascontiguousarray(sched.order[sched.offsets[0]:sched.offsets[1]])
    # run the first batch only: its edges read unmoved positions
    P = P0.copy()
    moved = np.zeros(len(first))
    rejected = np.zeros(len(first), dtype=np.int8)
    s.kernels.sweep_volume_edge(P, first, np.array([0, len(first)]), t.edges, t.edge_wings,
                                t.vf_offsets, t.vf_next, t.vf_prev, s.vf_ref, s._G, 1.0,
                                weights == "edge", False, moved, rejected)
    assert (moved > 0).all()
    for e in first[:20]:
        i, j = t.edges[e]

        def ring(v, other):
            nb = t.vv_indices[t.vv_offsets[v]:t.vv_offsets[v + 1]]
            w = (1 / np.linalg.norm(P0[nb] - P0[v], axis=1) if weights == "edge"
                 else np.ones(len(nb)))
            keep = nb != other
            return w.sum(), (w[keep, None] * P0[nb[keep]]).sum(axis=0), w[~keep][0]

        W1, S1, w = ring(i, j)
        W2, S2, _ = ring(j, i)
        # solve X1 = (S1 + w X2) / W1, X2 = (S2 + w X1) / W2
        M = np.array([[W1, -w], [-w, W2]])
        X = np.linalg.solve(M, np.vstack((S1, S2)))
        shift_i = P[i] - X[0]
        shift_j = P[j] - X[1]
        np.testing.assert_allclose(shift_i, shift_j, atol=1e-12)  # common shift h n


def test_a_callback_returning_true_stops_the_run():
    """``callback`` may stop a run (the cross-validation of the default's choice
    caps bilateral so); any other return value, None included, does not."""
    mesh = trimesh.creation.icosphere(3)
    s = tc.VolumeEdgeSmoother(mesh).run(10, callback=lambda entry, sm: len(sm.history) >= 3)
    assert len(s.history) == 3
    s = tc.VolumeEdgeSmoother(mesh).run(4, callback=lambda entry, sm: 1)
    assert len(s.history) == 4


def test_a_callback_may_stop_the_run_with_a_numpy_bool():
    mesh = trimesh.creation.icosphere(3)
    s = tc.VolumeEdgeSmoother(mesh).run(
        10, callback=lambda entry, sm: np.float64(len(sm.history)) >= 2.0)
    assert len(s.history) == 2
