"""
Seeded fuzzers over methods and options, at CI size.

Curves: random star loops (valid, simple), rotated and translated, smoothed by every
curve method with random relax; every loop must stay simple, keep its signed area,
and both backends must give the same points. Meshes: random noisy shapes, methods,
relax, weights and feature angles; every output must be finite and keep its volume.
"""

import numpy as np
import pytest
import shapely
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.api import make_smoother
from trimesh_conserve.kernels import have_numba

from _helpers import sheet_reference

BACKENDS = ["numpy"] + (["numba"] if have_numba() else [])

STAR9 = np.array([[.725, .147], [-.602, .373], [-.556, .311], [-.895, .263], [-.604, .127],
                  [-.819, .077], [-.137, -.603], [.38, -.741], [.757, -.128]])


def random_star(rng, n):
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.2, 1.0, n)
    return np.column_stack((r * np.cos(t), r * np.sin(t)))


def simple(points):
    return bool(shapely.LinearRing(points).is_simple)


def one_loop(points):
    return tc.CurveTable(points, [0, len(points)], [True])


@pytest.mark.parametrize("method", ["area-node", "area-edge", "tsur"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_guard_keeps_the_reported_star_simple(method, backend):
    assert simple(STAR9)
    out = tc.smooth(one_loop(STAR9), method=method, sweeps=10, backend=backend)
    assert simple(out)
    assert shapely.Polygon(out).area == pytest.approx(shapely.Polygon(STAR9).area, rel=1e-13)


def test_curve_fuzz():
    rng = np.random.default_rng(2026)
    cases = 0
    while cases < 120:
        n = int(rng.integers(5, 40))
        pts = random_star(rng, n)
        if not simple(pts):
            continue
        cases += 1
        angle = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        scale = 10.0 ** rng.uniform(-3, 3)
        pts = scale * pts @ rot.T + rng.uniform(-100, 100, 2) * scale
        method = ["area-node", "area-edge", "tsur"][cases % 3]
        relax = float(rng.choice([1.0, 0.5, 0.2]))
        sweeps = int(rng.integers(1, 12))
        outs = []
        for backend in BACKENDS:
            s = make_smoother(one_loop(pts), method, relax=relax, backend=backend)
            s.run(sweeps=sweeps)
            outs.append(s.result())
        for out in outs:
            assert np.isfinite(out).all()
            assert simple(out), (cases, method, relax, sweeps)
            a0, a1 = shapely.Polygon(pts).area, shapely.Polygon(out).area
            assert abs(a1 / a0 - 1) < 1e-12 * sweeps
        if len(outs) == 2:
            np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-12 * scale)


def _noisy(mesh, amount, seed):
    mesh = mesh.copy()
    el = mesh.edges_unique_length.mean()
    rng = np.random.default_rng(seed)
    mesh.vertices = mesh.vertices + mesh.vertex_normals * rng.normal(
        0, amount * el, (len(mesh.vertices), 1))
    return mesh


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("guard", [True, False])
def test_edge_weights_never_give_a_non_finite_coordinate(backend, guard):
    # an edge of length 1e-200: its inverse-length weight squared overflows in the
    # joint 2x2 system of the edge relaxation
    m = trimesh.creation.icosphere(2)
    e = m.edges_unique[0]
    m.vertices[e[1]] = m.vertices[e[0]] + 1e-200 * (m.vertices[e[1]] - m.vertices[e[0]])
    for method in ["volume-edge", "volume-node"]:
        out = tc.smooth(m, method=method, weights="edge", sweeps=3, backend=backend,
                        guard=guard, weld=False)
        assert np.isfinite(out.vertices).all(), method
        assert abs(out.volume / m.volume - 1) < 1e-12
    out = tc.smooth(m, method="laplacian", weights="edge", sweeps=3, backend=backend,
                    weld=False)
    assert np.isfinite(out.vertices).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_edge_weights_on_the_reported_low_poly_part(backend):
    from _helpers import shared_mesh_path

    path = shared_mesh_path("featuretype.STL")
    m = trimesh.load(path, force="mesh")
    m.merge_vertices()
    m = _noisy(m, 0.5, 1)
    out = tc.smooth(m, method="volume-edge", weights="edge", sweeps=40, backend=backend)
    assert np.isfinite(out.vertices).all()
    assert abs(out.volume / m.volume - 1) < 1e-12 * 40


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _shapes():
    return [trimesh.creation.icosphere(2), trimesh.creation.box().subdivide().subdivide(),
            trimesh.creation.capsule(1.0, 0.4, count=[10, 10]),
            trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=10),
            trimesh.creation.cylinder(0.5, 2.0, sections=16).subdivide()]


def test_mesh_fuzz():
    rng = np.random.default_rng(7)
    shapes = _shapes()
    for case in range(40):
        base = shapes[case % len(shapes)]
        m = base.copy()
        m.merge_vertices()
        m = _noisy(m, float(rng.choice([0.05, 0.25, 0.5])), case)
        scale = 10.0 ** rng.uniform(-3, 3)
        m.vertices = scale * (m.vertices @ _random_rotation(rng).T + rng.uniform(-1e2, 1e2, 3))
        method = str(rng.choice(["volume-node", "volume-edge", "tsur"]))
        opts = {"relax": float(rng.choice([1.0, 0.5, 0.25]))}
        if method != "tsur" and rng.random() < 0.4:
            opts["weights"] = "edge"
        if rng.random() < 0.3:
            opts["feature_angle"] = float(rng.uniform(20, 60))
        sweeps = int(rng.integers(1, 15))
        outs = []
        for backend in BACKENDS:
            out = tc.smooth(m, method=method, sweeps=sweeps, backend=backend, **opts)
            assert np.isfinite(out.vertices).all(), (case, method, opts)
            drift = abs(out.volume / m.volume - 1)
            assert drift < 1e-12 * sweeps + 1e-13, (case, method, opts, drift)
            outs.append(out.vertices)
        if len(outs) == 2:
            # the backends share the schedule: the same result to round-off
            np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-9 * scale)


def test_bilateral_fuzz():
    """The bilateral denoiser over shapes, noise, scales, rotations and options."""
    rng = np.random.default_rng(11)
    shapes = _shapes()
    for case in range(15):
        m = shapes[case % len(shapes)].copy()
        m.merge_vertices()
        m = _noisy(m, float(rng.choice([0.05, 0.25, 0.5])), 100 + case)
        scale = 10.0 ** rng.uniform(-3, 3)
        m.vertices = scale * (m.vertices @ _random_rotation(rng).T + rng.uniform(-1e2, 1e2, 3))
        opts = {"relax": float(rng.choice([1.0, 0.5])),
                "sigma": float(rng.choice([0.15, 0.25, 0.5])),
                "monotone": bool(rng.random() < 0.7)}
        sweeps = "auto" if rng.random() < 0.3 else int(rng.integers(1, 10))
        outs = []
        for backend in BACKENDS:
            s = tc.BilateralSmoother(m, backend=backend, **opts).run(sweeps)
            out = s.to_trimesh()
            assert np.isfinite(out.vertices).all(), (case, opts)
            drift = abs(out.volume / m.volume - 1)
            assert drift < 1e-12 * len(s.history) + 1e-13, (case, opts, drift)
            outs.append(out.vertices)
        if len(outs) == 2:
            np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-9 * scale)


# ------------------------------------------------------------------ regions

def _random_labels(rng):
    """A random label volume: blobs of up to 50 labels, or plain noise."""
    shape = tuple(int(x) for x in rng.integers(4, 9, 3))
    n = int(rng.integers(2, 51))
    if rng.random() < 0.3:
        return rng.integers(0, min(n, 6), shape)
    centres = rng.random((n, 3)) * shape
    grid = np.indices(shape).reshape(3, -1).T + 0.5
    d = ((grid[:, None, :] - centres[None]) ** 2).sum(axis=2)
    return d.argmin(axis=1).reshape(shape)


def _sigma_volumes(P, faces, regions, labels):
    """Every label's volume by the sigma-sum, taken about an arbitrary apex."""
    t = P[faces]
    cone6 = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    return np.array([cone6[regions[:, 1] == k].sum() - cone6[regions[:, 0] == k].sum()
                     for k in labels]) / 6.0


REGION_CASES = 24


@pytest.mark.parametrize("case", range(REGION_CASES))
def test_region_fuzz(case):
    """Random label volumes (up to 50 labels), spacings from 1e-6 to 1e6 (anisotropic
    too), every region method (volume-edge with 0, 1 or 3 target passes), both
    backends: exact volumes, the same result on both
    backends (refused, skipped and undone crossings counted alike), no inverted faces,
    no faces through faces they share a vertex with, and region surfaces that stay
    closed."""
    rng = np.random.default_rng(7000 + case)
    lab = _random_labels(rng)
    # sizes from 1e-6 to 1e6; every other case anisotropic (axes up to 1e4 apart: beyond
    # that the round-off of the projections grows with the ratio of the axes)
    spacing = 10.0 ** (rng.uniform(-6, 6) + (rng.uniform(-2, 2, 3) if case % 2 else np.zeros(3)))
    origin = rng.uniform(-100, 100, 3) * spacing
    mesh, regions = tc.interfaces_from_labels(lab, spacing=spacing, origin=origin)
    labels = np.unique(lab)
    voxel = float(np.prod(spacing))
    exact = np.array([np.count_nonzero(lab == k) for k in labels]) * voxel
    n0 = np.cross(mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]],
                  mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]])
    ref = sheet_reference(mesh.vertices, mesh.faces, regions)
    # volume-edge's targets: its own, or from Laplacian passes (an rng of their own, so
    # that the other draws stay as they were)
    passes = int(np.random.default_rng(9000 + case).choice([0, 1, 3]))
    for method in ("volume-edge", "volume-node", "tsur", "laplacian", "taubin"):
        sweeps = int(rng.integers(1, 4))
        relax = {"relax": float(rng.uniform(0.2, 1.0))} if method in (
            "volume-edge", "volume-node", "tsur") else {}
        if method == "volume-edge":
            relax["target_passes"] = passes
        outs = {}
        for backend in BACKENDS:
            s = make_smoother(mesh, method, regions=regions, backend=backend, **relax)
            s.run(sweeps)
            out = s.to_trimesh()
            P = np.asarray(out.vertices)
            assert np.isfinite(P).all()
            outs[backend] = (P, [(h["rejected"], h.get("skipped", 0), h.get("crossings"))
                                 for h in s.history])
            vol = _sigma_volumes(P - P.mean(axis=0), mesh.faces, regions, labels)
            shifted = _sigma_volumes(P - P.mean(axis=0) + 3.0 * spacing, mesh.faces,
                                     regions, labels)
            # closed: the volume does not depend on the apex
            np.testing.assert_allclose(shifted, vol, rtol=1e-9, atol=1e-9 * voxel)
            if method in ("volume-edge", "volume-node", "tsur"):
                np.testing.assert_allclose(vol, exact, rtol=1e-12 * sweeps * 4,
                                           err_msg=f"{method} {backend}")
                # no face turned past the input orientation of its sheet (the guard's
                # reference, computed in the tests apart from the kernels)
                n1 = np.cross(P[mesh.faces[:, 1]] - P[mesh.faces[:, 0]],
                              P[mesh.faces[:, 2]] - P[mesh.faces[:, 0]])
                good = np.einsum("ij,ij->i", n0, ref) > 0
                assert (np.einsum("ij,ij->i", n1[good], ref[good]) > 0).all(), (method,
                                                                               backend)
                # no two faces that share a vertex pass through each other (the
                # library's whole-mesh check, apart from the guard's kernels)
                f = np.asarray(mesh.faces)
                crossed = tc.checks.crossing_faces(out)
                shared = [len(set(f[a]) & set(f[b])) for a, b in crossed]
                assert 1 not in shared, (method, backend, crossed)
        if len(outs) == 2:
            (pa, ha), (pb, hb) = outs["numba"], outs["numpy"]
            np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-9 * spacing.max())
            assert ha == hb, (method, ha, hb)
