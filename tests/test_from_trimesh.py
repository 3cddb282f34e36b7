"""The mapping of docs/from_trimesh.rst holds: the same call gives the same mesh."""

import numpy as np
import trimesh

import trimesh_conserve as tc


def _mesh():
    m = trimesh.creation.icosphere(3)
    m.vertices += np.random.default_rng(0).normal(0, 0.01, m.vertices.shape)
    return m


def test_filter_laplacian_is_laplacian_with_sweeps_equal_to_iterations():
    m = _mesh()
    theirs = trimesh.smoothing.filter_laplacian(m.copy(), lamb=0.5, iterations=10,
                                                volume_constraint=False)
    ours = tc.smooth(m, "laplacian", lamb=0.5, sweeps=10)
    np.testing.assert_allclose(ours.vertices, theirs.vertices, rtol=0, atol=1e-12)


def test_filter_taubin_nu_is_minus_mu_and_a_sweep_is_two_iterations():
    m = _mesh()
    theirs = trimesh.smoothing.filter_taubin(m.copy(), lamb=0.5, nu=0.53, iterations=10)
    ours = tc.smooth(m, "taubin", lamb=0.5, mu=-0.53, sweeps=5)
    np.testing.assert_allclose(ours.vertices, theirs.vertices, rtol=0, atol=1e-12)


def test_pinned_vertices_are_fixed():
    m = _mesh()
    pinned = np.arange(0, len(m.vertices), 7)
    op = trimesh.smoothing.laplacian_calculation(m, pinned_vertices=pinned)
    theirs = trimesh.smoothing.filter_laplacian(m.copy(), lamb=0.5, iterations=5,
                                                volume_constraint=False,
                                                laplacian_operator=op)
    ours = tc.smooth(m, "laplacian", lamb=0.5, sweeps=5, fixed=pinned)
    np.testing.assert_array_equal(ours.vertices[pinned], m.vertices[pinned])
    np.testing.assert_allclose(ours.vertices, theirs.vertices, rtol=0, atol=1e-12)
