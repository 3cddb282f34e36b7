"""``lowpass``: the windowed-sinc filter, its cross-validated choice, exact following."""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import lowpass, noise

from _helpers import needs_numba, noisy_copy, surface_distance, taubin_best


def _torus():
    return trimesh.creation.torus(1.0, 0.4, major_sections=48, minor_sections=24)


def _filtered(mesh, degree, band):
    P = np.asarray(mesh.vertices, dtype=np.float64)
    movable = np.ones(len(P), dtype=bool)
    S = lowpass.smoothing_operator(mesh.edges_unique, movable, len(P))
    return lowpass.sinc_filter(P, S, lowpass.sinc_coefficients(degree, band), movable)


@pytest.mark.parametrize("degree, band", [(5, 0.1), (20, 0.1), (50, 0.01), (13, 0.05)])
def test_the_filter_is_vtks_windowed_sinc(degree, band):
    vtk = pytest.importorskip("vtkmodules.vtkFiltersCore")
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

    noisy = noisy_copy(_torus())
    noisy.apply_translation([3.0, -1.0, 2.0])  # off the origin: both filter about the centre
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(noisy.vertices, dtype=np.float64), deep=True))
    f = np.asarray(noisy.faces, dtype=np.int64)
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, f.size + 1, 3, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(f.ravel(), deep=True))
    poly = vtkPolyData()
    poly.SetPoints(pts)
    poly.SetPolys(cells)
    filt = vtk.vtkWindowedSincPolyDataFilter()
    filt.SetInputData(poly)
    filt.SetNumberOfIterations(degree)
    filt.SetPassBand(band)
    filt.NormalizeCoordinatesOn()
    filt.FeatureEdgeSmoothingOff()
    filt.Update()
    theirs = vtk_to_numpy(filt.GetOutput().GetPoints().GetData()).astype(np.float64)
    ours = _filtered(noisy, degree, band)
    assert np.abs(ours - theirs).max() < 1e-9 * np.ptp(noisy.vertices)


def test_the_filter_keeps_low_frequencies_and_removes_high_ones():
    # the gain at the pass band is 1 (to the Newton tolerance) and near 0 far above it
    for degree, band in ((20, 0.1), (50, 0.01)):
        c = lowpass.sinc_coefficients(degree, band)
        gain = lambda k: float(c @ np.cos(np.arange(degree + 1) * np.arccos(1 - k / 2)))  # noqa
        assert abs(gain(band) - 1.0) < lowpass.NEWTON_TOL
        assert abs(gain(1.5)) < 0.02
    with pytest.raises(ValueError, match="pass band"):
        lowpass.sinc_coefficients(10, 2.5)
    with pytest.raises(ValueError, match="degree"):
        lowpass.sinc_coefficients(0, 0.1)


def test_the_trace_estimate_matches_the_exact_trace():
    m = trimesh.creation.icosphere(2)
    P, movable = m.vertices.copy(), np.ones(len(m.vertices), dtype=bool)
    S = lowpass.smoothing_operator(m.edges_unique, movable, len(P))
    _, _, scores = lowpass.choose_filter(P, noise.vertex_normals(P, m.faces), S, movable,
                                         degrees=(8, 20), pass_bands=(0.1,))
    for degree in (8, 20):
        c = lowpass.sinc_coefficients(degree, 0.1)
        H = lowpass.sinc_filter(np.eye(len(P)), S, c, movable)  # the filter as a matrix
        exact = np.trace(H) / len(P)
        assert scores[(degree, 0.1)][1] == pytest.approx(exact, rel=0.15, abs=5e-3)


def test_cross_validation_picks_a_filter_near_the_best_one():
    clean = _torus()
    noisy = noisy_copy(clean)
    s = tc.LowpassSmoother(noisy)
    picked = surface_distance(trimesh.Trimesh(s.targets(), noisy.faces, process=False), clean)
    every = [surface_distance(trimesh.Trimesh(_filtered(noisy, d, b), noisy.faces,
                                              process=False), clean)
             for d in lowpass.DEGREES for b in lowpass.PASS_BANDS]
    assert picked <= 1.15 * min(every)
    assert (s.degree, s.pass_band) in s.scores
    # and it beats VTK's default filter (20, 0.1) and trimesh's Taubin at its best N
    assert picked < surface_distance(trimesh.Trimesh(_filtered(noisy, 20, 0.1), noisy.faces,
                                              process=False), clean)
    taubin = taubin_best(noisy, clean, (1, 2, 3, 5, 8, 13, 20, 30, 50))
    out = s.run("auto").to_trimesh()
    assert surface_distance(out, clean) < taubin


@pytest.mark.parametrize("make", [_torus, lambda: trimesh.creation.icosphere(4)])
def test_lowpass_keeps_the_volume_every_sweep(make):
    noisy = noisy_copy(make())
    s = tc.LowpassSmoother(noisy)
    for k in range(1, 6):
        s.run(1)
        assert abs(s.to_trimesh().volume / noisy.volume - 1.0) < 1e-12 * k


def test_lowpass_on_an_open_surface_keeps_its_boundary():
    grid = trimesh.creation.icosphere(3)
    grid = grid.slice_plane([0, 0, 0.3], [0, 0, 1])  # a cap with a boundary loop
    noisy = noisy_copy(grid)
    s = tc.LowpassSmoother(noisy).run(5)
    out = s.to_trimesh()
    edges = noisy.edges_sorted
    _, index, count = np.unique(edges, axis=0, return_index=True, return_counts=True)
    boundary = np.unique(edges[index[count == 1]])
    assert len(boundary) > 10
    np.testing.assert_array_equal(out.vertices[boundary], noisy.vertices[boundary])
    assert np.abs(out.vertices - noisy.vertices).max() > 0.0


def test_auto_settles_and_stops():
    noisy = noisy_copy(_torus())
    s = tc.LowpassSmoother(noisy).run("auto")
    assert 2 <= len(s.history) < 50
    more = tc.LowpassSmoother(noisy).run(50)
    # 50 sweeps bring it no more than 5 % closer to the targets' own shape
    clean = _torus()
    assert surface_distance(s.to_trimesh(), clean) <= 1.05 * surface_distance(
        more.to_trimesh(), clean)


@needs_numba
def test_lowpass_backends_agree():
    noisy = noisy_copy(_torus())
    a = tc.LowpassSmoother(noisy, backend="numba").run(4)
    b = tc.LowpassSmoother(noisy, backend="numpy").run(4)
    assert (a.degree, a.pass_band) == (b.degree, b.pass_band)
    np.testing.assert_allclose(a.to_trimesh().vertices, b.to_trimesh().vertices, atol=1e-10)
    assert [h["rejected"] for h in a.history] == [h["rejected"] for h in b.history]


@pytest.mark.parametrize("options, words", [
    ({"degree": 0}, "degree"), ({"degree": 2.5}, "degree"), ({"degree": True}, "degree"),
    ({"pass_band": 0.0}, "pass_band"), ({"pass_band": 2.0}, "pass_band"),
    ({"pass_band": "wide"}, "pass_band"), ({"relax": 0}, "relax"),
])
def test_bad_options_are_value_errors(options, words):
    with pytest.raises(ValueError, match=words):
        tc.LowpassSmoother(trimesh.creation.icosphere(2), **options)


def test_given_degree_and_pass_band_are_kept():
    noisy = noisy_copy(trimesh.creation.icosphere(3))
    s = tc.LowpassSmoother(noisy, degree=20, pass_band=0.1)
    assert (s.degree, s.pass_band, s.scores) == (20, 0.1, None)
    s = tc.LowpassSmoother(noisy, degree=30)
    assert s.degree == 30 and s.pass_band in lowpass.PASS_BANDS
    s = tc.LowpassSmoother(noisy, degree=20, pass_band=0.1)
    # the same moves in the smoother's frame as in the mesh's
    np.testing.assert_allclose(s.targets() - s.geometry.positions,
                               _filtered(noisy, 20, 0.1) - noisy.vertices, atol=1e-12)


def _tetrahedron():
    return trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                           [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize("make", [_tetrahedron, trimesh.creation.box,
                                  lambda: trimesh.creation.icosphere(0)])
@pytest.mark.parametrize("options", [{"degree": 20, "pass_band": 0.1},
                                     {"degree": 200, "pass_band": 0.01}, {}])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_meshes_below_the_pass_band_neither_run_away_nor_drift(make, options, backend):
    # every frequency of these shapes lies above the pass band: the targets collapse
    # them; once the exact shift ran away (a tetrahedron went to 7e4 and lost 67 %)
    if backend == "numba":
        pytest.importorskip("numba")
    mesh = make()
    out = tc.LowpassSmoother(mesh, backend=backend, **options).run(20).to_trimesh()
    assert np.isfinite(out.vertices).all()
    assert np.ptp(out.vertices, axis=0).max() <= 1.1 * np.ptp(mesh.vertices, axis=0).max()
    assert abs(out.volume / mesh.volume - 1.0) < 1e-12 * 20


def test_a_filter_that_cannot_keep_the_shape_is_refused():
    # the Newton search finds no offset: the gain at the pass band is not 1
    with pytest.raises(ValueError, match="keeps the shape"):
        lowpass.sinc_coefficients(2000, 1e-4)
    with pytest.raises(ValueError, match="keeps the shape"):
        tc.LowpassSmoother(trimesh.creation.icosphere(2), degree=2000, pass_band=1e-4)
    # pass bands near 2 (the Newton search diverges there) and degree 1 (gain 0.14 at
    # frequency 0) are outside the accepted ranges
    for options in ({"degree": 3, "pass_band": 1.99}, {"degree": 1}, {"pass_band": 5e-324}):
        with pytest.raises(ValueError):
            tc.LowpassSmoother(trimesh.creation.icosphere(2), **options)
    for degree, band in ((2, 0.1), (3, 1.0), (5, 0.5), (200, 0.01)):  # these keep it
        c = lowpass.sinc_coefficients(degree, band)
        assert abs(c.sum() - 1.0) < 0.01


def test_one_filter_option_without_a_method_takes_the_low_pass():
    clean = trimesh.creation.icosphere(3)  # clean: the choice alone says bilateral
    assert tc.choose_method(clean)[0] == "bilateral"
    s = tc.api.make_smoother(clean, degree=20)
    assert s.method == "lowpass" and s.degree == 20 and "degree" in s.choice["reason"]
    noisy = noisy_copy(trimesh.creation.icosphere(4))
    alone = tc.LowpassSmoother(noisy, degree=5)
    s = tc.api.make_smoother(noisy, degree=5)  # the pass band chosen for that degree
    assert (s.degree, s.pass_band) == (5, alone.pass_band)


def test_the_choice_welds_uv_seams_as_the_smoother_does():
    clean = _torus()
    noisy = noisy_copy(clean, 0.15)
    c = noisy.triangles_center[:, 0] > noisy.centroid[0]  # split along a plane
    F, V = noisy.faces.copy(), noisy.vertices.copy()
    used = np.unique(F[c])
    remap = np.arange(len(V))
    remap[used] = np.arange(len(V), len(V) + len(used))
    F[c] = remap[F[c]]
    split = trimesh.Trimesh(np.vstack([V, V[used]]), F, process=False)
    assert len(split.vertices) > len(noisy.vertices)
    a, b = tc.api.make_smoother(split), tc.api.make_smoother(noisy)
    assert a.method == b.method == "lowpass"
    assert (a.degree, a.pass_band) == (b.degree, b.pass_band)


def test_a_clean_cylinder_keeps_its_rims():
    mesh = trimesh.creation.cylinder(0.5, 1.0)
    s = tc.api.make_smoother(mesh)
    assert s.method == "bilateral"
    out = s.run(tc.api.default_sweeps(s, None)).result()
    assert np.linalg.norm(out.vertices - mesh.vertices, axis=1).max() < 0.05 * (
        mesh.edges_unique_length.mean())
