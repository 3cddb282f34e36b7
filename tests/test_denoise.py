"""
Denoising: the bilateral method against trimesh's filters, the automatic stop, the
noise estimate, and the promise that a clean mesh never gets rougher.

Distances are the benchmark's (``benchmarks/bench_denoise.py``): the symmetric mean
surface distance to the clean mesh in mean edge lengths, with trimesh's own
``closest_point``. Volumes are trimesh's own ``Trimesh.volume``.
"""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.noise import AUTO_MAX_SWEEPS, noise_level

from _helpers import load_shared, needs_numba

COUNTS = (1, 2, 3, 5, 8, 13, 20, 30, 50)


def add_noise(mesh, kind="normal", amount=0.25, seed=0):
    rng = np.random.default_rng(seed)
    el = mesh.edges_unique_length.mean()
    if kind == "normal":
        d = mesh.vertex_normals * rng.normal(0, amount * el, (len(mesh.vertices), 1))
    else:
        d = rng.normal(0, amount * el / np.sqrt(3), mesh.vertices.shape)
    return trimesh.Trimesh(mesh.vertices + d, mesh.faces, process=False)


def distance(a, clean):
    el = clean.edges_unique_length.mean()
    _, d1, _ = trimesh.proximity.closest_point(clean, a.vertices)
    _, d2, _ = trimesh.proximity.closest_point(a, clean.vertices)
    return 0.5 * (d1.mean() + d2.mean()) / el


def best_taubin(noisy, clean):
    out = {}
    for n in COUNTS:
        m = noisy.copy()
        trimesh.smoothing.filter_taubin(m, lamb=0.5, nu=0.53, iterations=n)
        out[n] = distance(m, clean)
    return min(out.values())


def torus():
    return trimesh.creation.torus(1.0, 0.35, major_sections=64, minor_sections=32)


def torus_stl():
    m = load_shared("torus.STL")
    m.merge_vertices()
    return m


def crease_box():
    """A box with creases and corners, 4x subdivided (1538 vertices)."""
    m = trimesh.creation.box()
    for _ in range(4):
        m = m.subdivide()
    return m


def fandisk():
    m = load_shared("fandisk.obj")
    m.merge_vertices()
    return m


def bilateral_errors(noisy, clean, counts=COUNTS):
    s = tc.BilateralSmoother(noisy)
    out, done = {}, 0
    for n in counts:
        s.run(n - done)
        done = n
        out[n] = distance(s.to_trimesh(), clean)
    return out, s


@pytest.mark.parametrize("make", [torus_stl, crease_box, fandisk],
                         ids=["torus", "box", "fandisk"])
def test_bilateral_beats_taubin_at_its_best_count(make):
    clean = make()
    noisy = add_noise(clean)
    errors, s = bilateral_errors(noisy, clean, counts=(1, 2, 3, 5, 8, 13, 20))
    peer = best_taubin(noisy, clean)
    ours = min(errors.values())
    print(f"bilateral {ours:.4f} (N={min(errors, key=errors.get)}) vs taubin {peer:.4f}")
    assert ours < peer
    assert abs(s.to_trimesh().volume / noisy.volume - 1) < 1e-12 * len(s.history)


@pytest.mark.parametrize("kind", ["normal", "isotropic"])
def test_bilateral_keeps_the_volume_every_sweep(kind):
    noisy = add_noise(torus(), kind)
    s = tc.BilateralSmoother(noisy)
    for _ in range(5):
        s.sweep()
        assert abs(s.to_trimesh().volume / noisy.volume - 1) < 1e-12


def test_bilateral_on_an_open_surface_keeps_boundary_and_cone_volume():
    m = trimesh.creation.icosphere(3)
    keep = m.triangles_center[:, 2] > -0.3
    h = trimesh.Trimesh(m.vertices, m.faces[keep])
    h.remove_unreferenced_vertices()
    noisy = add_noise(h)
    s = tc.BilateralSmoother(noisy, monotone=False).run(5)
    out = s.to_trimesh()
    b = np.unique(trimesh.grouping.group_rows(np.sort(noisy.edges, axis=1), require_count=1))
    edges = np.sort(noisy.edges, axis=1)[b]
    boundary = np.unique(edges)
    np.testing.assert_array_equal(out.vertices[boundary], noisy.vertices[boundary])

    def cone(mesh, apex):
        t = mesh.triangles - apex
        return np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0

    apex = noisy.vertices.mean(axis=0)
    assert abs(cone(out, apex) / cone(noisy, apex) - 1) < 1e-12
    assert np.abs(out.vertices - noisy.vertices).max() > 0


@needs_numba
def test_bilateral_backends_agree():
    noisy = add_noise(crease_box())
    a = tc.BilateralSmoother(noisy, backend="numba").run(8).to_trimesh()
    b = tc.BilateralSmoother(noisy, backend="numpy").run(8).to_trimesh()
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-10)


def loop_targets(P, faces, sigma, sigma_s, normal_iterations, vertex_iterations):
    """Bilateral normal filter and vertex update, one face and one vertex at a time."""
    def frames(X):
        out = []
        for f in faces:
            a, b, c = X[f]
            cr = np.cross(b - a, c - a)
            out.append((cr / np.linalg.norm(cr), 0.5 * np.linalg.norm(cr), (a + b + c) / 3))
        return out

    fr = frames(P)
    n = [x[0] for x in fr]
    at_vertex = [set() for _ in range(len(P))]
    for k, f in enumerate(faces):
        for v in f:
            at_vertex[v].add(k)
    nbrs = [sorted(set().union(*(at_vertex[v] for v in f))) for f in faces]
    for _ in range(normal_iterations):
        new = []
        for i in range(len(faces)):
            total = np.zeros(3)
            for j in nbrs[i]:
                ws = fr[j][1] * np.exp(-np.sum((fr[i][2] - fr[j][2]) ** 2) / (2 * sigma_s ** 2))
                wr = np.exp(-np.sum((n[i] - n[j]) ** 2) / (2 * sigma ** 2))
                total += ws * wr * n[j]
            new.append(total / np.linalg.norm(total))
        n = new
    X = P.copy()
    for _ in range(vertex_iterations):
        cen = [X[f].mean(axis=0) for f in faces]
        Y = X.copy()
        for v in range(len(P)):
            d = sum(n[k] * np.dot(n[k], cen[k] - X[v]) for k in at_vertex[v])
            Y[v] = X[v] + d / len(at_vertex[v])
        X = Y
    return X


def test_bilateral_targets_match_a_loop_version():
    from trimesh_conserve.smoothers import bilateral

    noisy = add_noise(trimesh.creation.icosphere(2))
    s = tc.BilateralSmoother(noisy, sigma=0.3)
    P = s.geometry.positions
    ref = loop_targets(P, s.geometry.table.faces, 0.3, s._sigma_s,
                       bilateral.NORMAL_ITERATIONS, bilateral.VERTEX_ITERATIONS)
    np.testing.assert_allclose(s.targets(), ref, atol=1e-12)


def test_noise_level_is_estimated_from_the_mesh():
    clean = trimesh.creation.icosphere(4)
    el = clean.edges_unique_length.mean()
    assert noise_level(clean.vertices, clean.faces, clean.edges_unique) < 0.01 * el
    for kind, normal_part in (("normal", 0.25), ("isotropic", 0.25 / np.sqrt(3))):
        noisy = add_noise(clean, kind)
        est = noise_level(noisy.vertices, noisy.faces, noisy.edges_unique) / el
        assert abs(est / normal_part - 1) < 0.1, (kind, est)
    # creases are not noise: a clean box estimates almost nothing
    box = crease_box()
    assert noise_level(box.vertices, box.faces, box.edges_unique) < 0.01


@pytest.mark.parametrize("make", [torus_stl, crease_box], ids=["torus", "box"])
@pytest.mark.parametrize("kind", ["normal", "isotropic"])
def test_auto_stop_lands_near_the_best_count(make, kind):
    clean = make()
    noisy = add_noise(clean, kind)
    errors, _ = bilateral_errors(noisy, clean)
    s = tc.BilateralSmoother(noisy).run("auto")
    auto = distance(s.to_trimesh(), clean)
    best = min(errors.values())
    print(f"auto: {len(s.history)} sweeps, {auto:.4f}; best {best:.4f} "
          f"(N={min(errors, key=errors.get)})")
    assert auto <= 1.1 * best
    assert len(s.history) <= AUTO_MAX_SWEEPS
    assert s.history[-1]["displacement"] >= s.noise_level() or len(s.history) == AUTO_MAX_SWEEPS


def test_auto_stops_a_clean_mesh_at_once():
    s = tc.BilateralSmoother(trimesh.creation.icosphere(3)).run("auto")
    assert len(s.history) == 1


def test_auto_needs_a_mesh_method():
    path = trimesh.load_path(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float))
    with pytest.raises(ValueError, match="give a number of sweeps"):
        tc.smooth(path, sweeps="auto")
    with pytest.raises(ValueError, match='or "auto"'):
        tc.smooth(trimesh.creation.icosphere(1), sweeps="many")


def mean_dihedral(mesh):
    m = mesh.copy()
    m.merge_vertices()
    return float(np.degrees(m.face_adjacency_angles.mean()))


def _clean_meshes():
    own = {"box": trimesh.creation.box(), "crease_box": crease_box(),
           "cylinder": trimesh.creation.cylinder(1, 2, sections=12),
           "icosphere": trimesh.creation.icosphere(1),
           "annulus": trimesh.creation.annulus(0.5, 1, 2, sections=16),
           "torus": torus()}
    return own


CLEAN_SHARED = ["fandisk.obj", "featuretype.STL", "torus.STL", "rabbit.obj", "quadknot.obj",
                "voxel_ball.ply", "voxel_torus.ply", "two_bodies.ply"]


@pytest.mark.parametrize("method", ["bilateral", "volume-edge", "tsur", "lowpass"])
@pytest.mark.parametrize("name", list(_clean_meshes()) + CLEAN_SHARED)
def test_a_clean_mesh_never_gets_rougher(name, method):
    mesh = _clean_meshes()[name] if name in _clean_meshes() else load_shared(name)
    opts = {} if method == "bilateral" else {"monotone": True}  # bilateral: on by default
    s = tc.api.make_smoother(mesh, method, **opts)
    rough = [mean_dihedral(s.to_trimesh())]
    for _ in range(10):
        s.sweep()
        rough.append(mean_dihedral(s.to_trimesh()))
    rises = np.diff(rough)
    assert (rises <= 1e-9 * np.array(rough[:-1])).all(), rough
    out = s.to_trimesh()
    if mesh.is_watertight:
        assert abs(out.volume / mesh.volume - 1) < 1e-12


def test_an_undone_sweep_is_recorded_and_restores_exactly():
    mesh = load_shared("featuretype.STL")  # volume-edge raises its roughness at once
    s = tc.VolumeEdgeSmoother(mesh, monotone=True)
    before = s.geometry.positions.copy()
    e = s.sweep()
    assert e["undone"] and s.converged
    np.testing.assert_array_equal(s.geometry.positions, before)
    s.run(5)
    assert len(s.history) == 1  # run stops at once once converged
    free = tc.VolumeEdgeSmoother(mesh).run(1)  # monotone off: the sweep is kept
    assert mean_dihedral(free.to_trimesh()) > mean_dihedral(mesh)


def test_command_line_bilateral_auto(tmp_path):
    from trimesh_conserve.cli import main

    noisy = add_noise(crease_box())
    src = tmp_path / "noisy.ply"
    noisy.export(src)
    out = tmp_path / "out.ply"
    assert main(["smooth", str(src), str(out), "--method", "bilateral", "--sweeps", "auto",
                 "--sigma", "0.3", "--quiet"]) == 0
    got = trimesh.load(out)
    assert abs(got.volume / noisy.volume - 1) < 1e-6  # read back from a PLY file
    assert distance(got, crease_box()) < distance(noisy, crease_box())
