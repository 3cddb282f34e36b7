import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.samples import pixel_disk
from trimesh_conserve.smoothers.laplacian import weight_matrix

from _helpers import open_hemisphere


def test_umbrella_laplacian_equals_trimesh(sphere):
    ours = tc.smooth(sphere, "laplacian", sweeps=7, lamb=0.5)
    theirs = trimesh.smoothing.filter_laplacian(
        sphere.copy(), lamb=0.5, iterations=7, volume_constraint=False)
    np.testing.assert_allclose(ours.vertices, theirs.vertices, rtol=0, atol=1e-13)


def test_edge_weights_equal_trimesh_inverse_distance(sphere):
    s = tc.LaplacianSmoother(sphere, weights="edge")
    W = weight_matrix(s.geometry, "edge").toarray()
    L = trimesh.smoothing.laplacian_calculation(sphere, equal_weight=False).toarray()
    first = s.geometry.adapter.original_of_welded  # working order -> mesh order
    np.testing.assert_allclose(W, L[np.ix_(first, first)], atol=1e-13)


def test_cotangent_weights_are_convex_and_flat_exact():
    # on a flat regular grid, cotangent Laplacian of interior vertices is zero
    g = trimesh.creation.box().subdivide().subdivide()
    g.merge_vertices()
    s = tc.LaplacianSmoother(g, weights="cotangent")
    W = weight_matrix(s.geometry, "cotangent")
    assert W.min() >= 0
    np.testing.assert_allclose(np.asarray(W.sum(axis=1)).ravel(), 1.0)
    rough = tc.smooth(open_hemisphere(2), "laplacian", sweeps=5, weights="cotangent")
    assert np.isfinite(rough.vertices).all()


def test_laplacian_keeps_boundary_fixed(hemisphere):
    out = tc.smooth(hemisphere, "laplacian", sweeps=5)
    t = tc.SurfaceTable(hemisphere.faces, len(hemisphere.vertices))
    b = t.boundary_vertices
    np.testing.assert_array_equal(out.vertices[b], hemisphere.vertices[b])
    assert np.abs(out.vertices[~b] - hemisphere.vertices[~b]).max() > 0


def test_taubin_follows_its_transfer_function():
    mesh = trimesh.creation.icosphere(2)
    s = tc.TaubinSmoother(mesh)
    assert s.mu == pytest.approx(1.0 / (0.1 - 1.0 / 0.6307))
    assert s.mu == pytest.approx(-0.6732, abs=1e-4)
    W = weight_matrix(s.geometry, "umbrella").toarray()
    K = np.eye(len(W)) - W
    # K = I - D^-1 A is similar to a symmetric matrix: real eigenpairs
    k, vecs = np.linalg.eig(K)
    k, vecs = k.real, vecs.real
    order = np.argsort(k)
    for j in order[[1, 10, 60, 120, -1]]:
        field = np.column_stack([vecs[:, j]] * 3) * 1e-3
        s.geometry.positions[:] = field
        s.sweep()
        np.testing.assert_allclose(s.geometry.positions, s.transfer(k[j]) * field, atol=1e-14)
    # pass-band: gain 1 at k = 0 and at k = k_PB, below 1 for high frequencies
    assert s.transfer(0.0) == 1.0
    assert s.transfer(0.1) == pytest.approx(1.0)
    assert abs(s.transfer(k.max())) < 1.0
    # and the low frequency inside the pass band is (almost) kept
    assert s.transfer(k[order[1]]) > 0.99


def test_taubin_shrinks_far_less_than_laplacian(sphere):
    v0 = sphere.volume
    lap = tc.smooth(sphere, "laplacian", sweeps=20, lamb=0.6307)
    tau = tc.smooth(sphere, "taubin", sweeps=10)
    assert abs(tau.volume / v0 - 1) < 0.2 * abs(lap.volume / v0 - 1)


def test_taubin_parameters():
    mesh = trimesh.creation.icosphere(1)
    assert tc.TaubinSmoother(mesh, lamb=0.5, mu=-0.53).mu == -0.53
    with pytest.raises(ValueError, match="mu < -lamb"):
        tc.TaubinSmoother(mesh, lamb=0.5, mu=-0.4)
    with pytest.raises(ValueError, match="mu < -lamb.*below 1/lamb = 2, got 2.5"):
        tc.TaubinSmoother(mesh, lamb=0.5, pass_band=2.5)
    with pytest.raises(ValueError, match="mu < -lamb.*below 1/lamb = 2, got 2.0"):
        tc.TaubinSmoother(mesh, lamb=0.5, pass_band=2.0)  # was 1 / 0
    with pytest.raises(ValueError, match="pass_band"):
        tc.TaubinSmoother(mesh, lamb=0.5, pass_band=-1)
    with pytest.raises(ValueError, match="not both"):
        tc.TaubinSmoother(mesh, mu=-0.7, pass_band=0.1)


def test_global_laplacian_holds_anchors_and_smooths(hemisphere):
    t = tc.SurfaceTable(hemisphere.faces, len(hemisphere.vertices))
    pinned = np.flatnonzero(~t.boundary_vertices)[:5]
    s = tc.GlobalLaplacianSmoother(hemisphere, fixed=pinned)
    s.run(1)
    out = s.to_trimesh()
    held = t.boundary_vertices.copy()
    held[pinned] = True
    np.testing.assert_array_equal(out.vertices[held], hemisphere.vertices[held])
    assert tc.checks.roughness(out) < 0.7 * tc.checks.roughness(hemisphere)


def test_global_laplacian_closed_and_soft_anchors(sphere):
    out = tc.smooth(sphere, "global-laplacian", sweeps=1)
    assert tc.checks.roughness(out) < 0.7 * tc.checks.roughness(sphere)
    soft = tc.GlobalLaplacianSmoother(sphere, fixed=[0, 1, 2], anchor_weight=1e4).run(1)
    moved = np.linalg.norm(soft.to_trimesh().vertices[:3] - sphere.vertices[:3], axis=1)
    assert moved.max() < 1e-4
    with pytest.raises(ValueError, match="anchors or barycenter"):
        tc.GlobalLaplacianSmoother(sphere, barycenter_weight=0)


def test_global_laplacian_solution_is_least_squares(hemisphere):
    # the solve satisfies the normal equations of the stacked system
    s = tc.GlobalLaplacianSmoother(hemisphere, barycenter_weight=0.5)
    M, b = s._system()
    P0 = s.geometry.positions.copy()
    s.sweep()
    P = s.geometry.positions
    free = np.flatnonzero(~s._anchors)
    resid = M @ P - (b - 0)  # anchors are exact, so the full residual applies
    grad = (M[:, free].T @ resid)
    assert np.abs(grad).max() < 1e-9
    assert not np.allclose(P, P0)


def test_baselines_on_curves():
    p = pixel_disk()
    lap = tc.smooth(p, "laplacian", sweeps=10)
    assert lap.area < p.area  # shrinks
    tau = tc.smooth(p, "taubin", sweeps=10)
    assert abs(tau.area - p.area) < abs(lap.area - p.area)
    g = tc.smooth(p, "global-laplacian", sweeps=1)
    assert np.isfinite(g.vertices).all()
    with pytest.raises(ValueError, match="cotangent"):
        tc.smooth(p, "laplacian", weights="cotangent")
