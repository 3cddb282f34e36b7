"""
Inputs far from the origin, tiny or huge scales, integer masks: the library layer.
"""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc

from _helpers import needs_numba


def noisy_sphere(sub=3, noise=0.02, seed=0):
    m = trimesh.creation.icosphere(sub)
    rng = np.random.default_rng(seed)
    m.vertices = m.vertices + m.vertex_normals * rng.normal(0, noise, (len(m.vertices), 1))
    return m


@pytest.mark.parametrize("method", ["volume-edge", "tsur", "volume-node"])
@pytest.mark.parametrize("offset", [1e6, 1e9])
def test_far_from_the_origin_is_the_centred_result_translated(method, offset):
    m = noisy_sphere()
    ref = tc.smooth(m, method=method, sweeps=10)
    far = m.copy()
    far.vertices = far.vertices + offset
    out = tc.smooth(far, method=method, sweeps=10)
    # one rounding of the world coordinates, not one per move
    ulp = np.spacing(offset)
    assert np.abs((out.vertices - offset) - ref.vertices).max() <= 2 * ulp
    back = trimesh.Trimesh(out.vertices - offset, out.faces, process=False)
    src = trimesh.Trimesh(far.vertices - offset, far.faces, process=False)
    assert abs(back.volume / src.volume - 1) < 50 * ulp


def test_far_curves_are_the_centred_result_translated():
    t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    rng = np.random.default_rng(3)
    r = 1 + 0.05 * rng.normal(size=60)
    pts = np.column_stack((r * np.cos(t), r * np.sin(t)))
    ref = tc.smooth(tc.CurveTable(pts, [0, 60], [True]), method="area-edge", sweeps=10)
    out = tc.smooth(tc.CurveTable(pts + 1e9, [0, 60], [True]), method="area-edge", sweeps=10)
    assert np.abs((out - 1e9) - ref).max() <= 2 * np.spacing(1e9)


@pytest.mark.parametrize("scale, offset", [(1e-9, 0.0), (1e-12, 0.0), (1.0, 1e11),
                                           (1.0, 1e13), (1e6, 0.0)])
def test_weld_tolerance_is_relative_to_the_mesh(scale, offset):
    # an STL-like soup: every face has its own three vertices
    m = noisy_sphere(2)
    soup = trimesh.Trimesh(m.vertices[m.faces].reshape(-1, 3) * scale + offset,
                           np.arange(3 * len(m.faces)).reshape(-1, 3), process=False)
    s = tc.VolumeEdgeSmoother(soup)
    assert s.geometry.table.n_vertices == len(m.vertices)
    out = s.run(sweeps=3).to_trimesh()
    assert np.isfinite(out.vertices).all()


def test_weld_failure_names_the_way_out():
    # faces far smaller than the mesh: the relative weld merges their corners
    m = noisy_sphere(2)
    tiny = trimesh.Trimesh(np.vstack((m.vertices, m.vertices[:3] * 1e-12 + [5, 0, 0])),
                           np.vstack((m.faces, len(m.vertices) + np.arange(3)[None]
                                      + np.zeros((len(m.faces), 1), int))), process=False)
    with pytest.raises(ValueError, match="weld=False"):
        tc.VolumeEdgeSmoother(tiny)


@pytest.mark.parametrize("dtype", [int, np.int32, np.uint8])
def test_integer_zero_one_mask_is_refused(dtype):
    m = noisy_sphere(2)
    mask = np.zeros(len(m.vertices), dtype)
    mask[:5] = 1
    with pytest.raises(ValueError, match="bool"):
        tc.smooth(m, method="volume-edge", fixed=mask)
    # the same as a bool mask, or as indices, works
    a = tc.smooth(m, method="volume-edge", fixed=mask.astype(bool))
    b = tc.smooth(m, method="volume-edge", fixed=np.arange(5))
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.vertices[:5], m.vertices[:5])


@pytest.mark.parametrize("method", ["volume-edge", "tsur", "volume-node", "laplacian"])
@pytest.mark.parametrize("noise", [0.0, 0.25])
def test_tol_stops_the_edge_relaxation(method, noise):
    # the README's example: s.run(sweeps=50, tol=1e-4) must stop before the limit
    m = trimesh.creation.icosphere(3)
    if noise:
        m = noisy_sphere(3, noise * m.edges_unique_length.mean())
    from trimesh_conserve.api import make_smoother

    s = make_smoother(m, method)
    s.run(sweeps=50, tol=1e-4)
    assert len(s.history) < 50
    assert all("roughness" in h for h in s.history)
    # and a very long run stops too
    s = make_smoother(m, method)
    s.run(sweeps=10 ** 6, tol=1e-3)
    assert len(s.history) < 200
    if method != "laplacian":
        out = s.to_trimesh()
        assert abs(out.volume / m.volume - 1) < 1e-12 * len(s.history)


@needs_numba
def test_small_meshes_sweep_on_one_thread():
    from trimesh_conserve.kernels import SERIAL_BELOW

    import numba

    from trimesh_conserve.api import make_smoother

    seen = []
    for sub in (2, 6):  # 162 and 40962 vertices
        s = make_smoother(noisy_sphere(sub), "volume-edge")
        inner = s._sweep

        def spy(inner=inner):
            seen.append(numba.get_num_threads())
            return inner()

        s._sweep = spy
        before = numba.get_num_threads()
        s.sweep()
        assert numba.get_num_threads() == before  # restored
    assert seen[0] == 1
    assert seen[1] == numba.get_num_threads()
    assert len(s.geometry.positions) >= SERIAL_BELOW


def test_inside_out_body_is_named_not_the_whole_mesh():
    good = trimesh.creation.icosphere(1).apply_translation([5, 0, 0])
    bad = trimesh.creation.icosphere(2, radius=2)
    bad.invert()
    m = trimesh.util.concatenate([good, bad])
    assert m.volume < 0
    with pytest.raises(ValueError) as info:
        tc.smooth(m, method="volume-edge")
    msg = str(info.value)
    assert "1 of its 2 bodies" in msg and f"face {len(good.faces)}" in msg
    assert "would flip the good bodies too" in msg
    # following the advice fixes it
    bodies = m.split(only_watertight=False)
    for b in bodies:
        if b.volume < 0:
            b.invert()
    fixed = trimesh.util.concatenate(bodies)
    out = tc.smooth(fixed, method="volume-edge", sweeps=3)
    assert abs(out.volume / fixed.volume - 1) < 1e-12


def test_soup_far_from_the_origin_loads_welded(tmp_path):
    import subprocess
    import sys

    m = noisy_sphere(2)
    soup = m.vertices[m.faces].reshape(-1, 3) + 1e11
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in soup]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(m.faces))]
    src = tmp_path / "far.obj"
    src.write_text("\n".join(lines) + "\n")
    from trimesh_conserve.io import load_geometry

    assert len(load_geometry(src).vertices) == len(m.vertices)
    assert len(load_geometry(src, weld=False).vertices) == 3 * len(m.faces)
    for extra in ([], ["--no-weld"]):
        proc = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", "smooth", str(src),
                               str(tmp_path / f"o{len(extra)}.ply"), *extra],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def test_edges_run_twice_in_one_direction_are_held_with_pin():
    # the bunny scan without its duplicate faces: edges shared by three or more faces,
    # two of them running it in the same direction; their vertices must be held, or
    # the ring vectors of their corners no longer give the exact volume change
    m = noisy_sphere(3)
    faces = np.vstack((m.faces, m.faces[10:11], m.faces[40:41]))  # repeated faces
    bad = trimesh.Trimesh(m.vertices, faces, process=False)
    with pytest.raises(ValueError, match="non_manifold='pin'"):
        tc.smooth(bad, method="volume-node")
    flipped = m.faces.copy()
    flipped[10] = flipped[10][::-1]
    with pytest.raises(ValueError, match="winding is inconsistent"):
        tc.smooth(trimesh.Trimesh(m.vertices, flipped, process=False), method="volume-node")

    def cones(x):
        v = x.vertices
        return np.einsum("ij,ij->i", v[x.faces[:, 0]],
                         np.cross(v[x.faces[:, 1]], v[x.faces[:, 2]])).sum() / 6

    for method in ("volume-node", "volume-edge", "tsur"):
        for backend in ("numpy", "auto"):
            s = tc.api.make_smoother(bad, method, non_manifold="pin", backend=backend)
            s.run(sweeps=5)
            out = s.to_trimesh()
            held = np.unique(faces[-2:])
            np.testing.assert_array_equal(out.vertices[held], bad.vertices[held])
            assert abs(cones(out) / cones(bad) - 1) < 5e-12, (method, backend)


def test_the_bunny_without_duplicate_faces_keeps_its_cone_volume():
    from _helpers import shared_mesh_path

    m = trimesh.load(shared_mesh_path("bunny.ply"), force="mesh")
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    s = tc.api.make_smoother(m, "volume-node", non_manifold="pin")
    s.run(sweeps=2)
    assert s.history[-1]["drift"] < 1e-13
