"""The method picked when none is given, and the range of the denoiser on coarse meshes."""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import samples
from trimesh_conserve.choice import staircase_fraction
from trimesh_conserve.smoothers.bilateral import SIGMA_COARSE, SIGMA_FINE

from _helpers import load_shared, noisy_copy, surface_distance, taubin_best


def _rotated(mesh, seed=1):
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.random_rotation_matrix(
        np.random.default_rng(seed).random(3)))
    return m


@pytest.mark.parametrize("make", [samples.voxel_ball, samples.voxel_torus,
                                  lambda: _rotated(samples.voxel_ball())])
def test_staircases_get_the_stair_method(make):
    mesh = make()
    assert tc.choose_method(mesh)[:2] == ("volume-edge", 10)
    s = tc.api.make_smoother(mesh)
    assert s.method == "volume-edge" and "staircase" in s.choice["reason"]
    out = tc.smooth(mesh)
    assert abs(out.volume / mesh.volume - 1.0) < 1e-12
    # 10 sweeps of volume-edge, exactly what the explicit call gives
    np.testing.assert_array_equal(out.vertices, tc.smooth(mesh, "volume-edge").vertices)


def test_label_surfaces_are_staircases():
    z, y, x = np.mgrid[:20, :20, :20]
    labels = ((x - 9.5) ** 2 + (y - 9.3) ** 2 + (z - 9.7) ** 2 < 40).astype(int)
    mesh, regions = tc.interfaces_from_labels(labels)
    ball = mesh.copy()  # one closed surface: the ball against the background
    ball.update_faces(np.all(np.sort(regions, axis=1) == [0, 1], axis=1))
    ball.remove_unreferenced_vertices()
    assert ball.is_watertight
    assert tc.choose_method(ball)[0] == "volume-edge"
    # with regions the region default holds, whatever the faces look like
    s = tc.api.make_smoother(mesh, regions=regions)
    assert s.method == "volume-edge" and s.choice is None


@pytest.mark.parametrize("make, method", [(samples.noisy_icosphere, "lowpass"),
                                          (samples.noisy_box, "bilateral")])
def test_scans_get_a_denoiser_with_the_auto_stop(make, method):
    noisy = make()
    picked, sweeps, reason = tc.choose_method(noisy)
    assert (picked, sweeps) == (method, "auto")
    assert ("smooth" if method == "lowpass" else "creases") in reason
    s = tc.api.make_smoother(noisy)
    s.run(tc.api.default_sweeps(s, None))
    assert s.method == method and "displacement" in s.history[-1]
    if method == "lowpass":
        assert len(s.history) < 50  # it settled
    out = tc.smooth(noisy)
    np.testing.assert_array_equal(out.vertices, s.result().vertices)
    assert abs(out.volume / noisy.volume - 1.0) < 1e-12 * max(1, len(s.history))
    # the trimesh method takes the same default
    np.testing.assert_array_equal(noisy.smooth_conserving().vertices, out.vertices)


def test_an_explicit_method_or_sweeps_wins():
    ball = samples.voxel_ball()
    s = tc.api.make_smoother(ball, "bilateral")
    assert s.method == "bilateral" and s.choice is None
    assert tc.api.default_sweeps(s, None) == 10
    noisy = samples.noisy_icosphere()
    a = tc.smooth(noisy, sweeps=2)
    b = tc.api.make_smoother(noisy, "lowpass").run(2).result()
    np.testing.assert_array_equal(a.vertices, b.vertices)


@pytest.mark.parametrize("make", [
    lambda: trimesh.creation.box().subdivide().subdivide(),  # a box is not a staircase
    lambda: trimesh.creation.icosphere(3),
    lambda: trimesh.creation.icosphere(1),
    lambda: trimesh.creation.torus(1.0, 0.4, major_sections=32, minor_sections=16),
    lambda: trimesh.creation.capsule(1.0, 0.5, count=[8, 8]),
])
def test_clean_meshes_stay_nearly_as_they_are(make):
    clean = make()
    assert tc.choose_method(clean)[0] in ("bilateral", "lowpass")
    s = tc.api.make_smoother(clean)
    s.run(tc.api.default_sweeps(s, None))
    out = s.result()
    move = np.linalg.norm(out.vertices - clean.vertices, axis=1).max()
    assert move < 0.02 * clean.edges_unique_length.mean()
    assert s.roughness() <= tc.api.make_smoother(clean).roughness() + 1e-9  # never rougher


def test_staircase_fraction_tells_steps_from_a_box():
    share, steps = staircase_fraction(samples.voxel_ball())
    assert share == pytest.approx(1.0) and steps > 0.1
    share, steps = staircase_fraction(trimesh.creation.box().subdivide())
    assert share == pytest.approx(1.0) and steps == 0.0  # convex steps only
    share, steps = staircase_fraction(trimesh.creation.icosphere(3))
    assert share < 0.1 and steps == 0.0


def test_auto_sigma_widens_on_coarse_meshes_only():
    coarse = noisy_copy(trimesh.creation.capsule(1.0, 0.5, count=[8, 8]))
    fine = noisy_copy(trimesh.creation.icosphere(4))
    assert tc.BilateralSmoother(coarse).sigma > 0.6
    assert tc.BilateralSmoother(fine).sigma == SIGMA_FINE
    assert SIGMA_FINE < tc.BilateralSmoother(coarse).sigma <= SIGMA_COARSE
    assert tc.BilateralSmoother(coarse, sigma=0.3).sigma == 0.3  # given: kept
    with pytest.raises(ValueError, match="sigma"):
        tc.BilateralSmoother(coarse, sigma="wide")


def test_coarse_noisy_mesh_default_call_near_taubins_best():
    clean = trimesh.creation.capsule(1.0, 0.5, count=[8, 8])  # 66 vertices
    noisy = noisy_copy(clean)
    ours = surface_distance(tc.smooth(noisy), clean)
    taubin = taubin_best(noisy, clean)
    assert ours <= 1.10 * taubin


def test_options_of_the_edge_method_pick_it():
    noisy = samples.noisy_box()
    s = tc.api.make_smoother(noisy, feature_angle=30)
    assert s.method == "volume-edge" and "feature_angle" in s.choice["reason"]
    assert tc.api.default_sweeps(s, None) == 10
    with pytest.raises(ValueError, match="no option"):
        tc.api.make_smoother(noisy, lamb=0.5)  # nobody's conserving option: still an error


@pytest.mark.parametrize("make", [
    lambda: trimesh.creation.torus(1.0, 0.4, major_sections=16, minor_sections=8),
    lambda: trimesh.creation.icosphere(2),
])
def test_coarse_smooth_meshes_get_the_low_pass_near_taubins_best(make):
    clean = make()
    noisy = noisy_copy(clean)
    s = tc.api.make_smoother(noisy)
    assert s.method == "lowpass" and "coarse" in s.choice["reason"]
    ours = surface_distance(s.run("auto").result(), clean)
    taubin = taubin_best(noisy, clean)
    assert ours <= 1.10 * taubin
    assert abs(s.result().volume / noisy.volume - 1.0) < 1e-12 * len(s.history)


@pytest.mark.parametrize("make, words", [
    (lambda: noisy_copy(trimesh.creation.cylinder(1.0, 2.0, sections=24).subdivide()), "creases"),
    (samples.noisy_box, "creases"),
    (lambda: noisy_copy(samples.voxel_ball()), "rough beyond noise"),
])
def test_creases_and_noisy_steps_get_the_feature_keeping_denoiser(make, words):
    mesh = make()
    method, sweeps, reason = tc.choose_method(mesh)
    assert (method, sweeps) == ("bilateral", "auto") and words in reason


def test_the_picked_filter_is_what_the_smoother_runs():
    noisy = samples.noisy_icosphere()
    s = tc.api.make_smoother(noisy)
    alone = tc.LowpassSmoother(noisy)
    assert (s.degree, s.pass_band) == (alone.degree, alone.pass_band)
    np.testing.assert_array_equal(s.targets(), alone.targets())
    # a given filter wins over the one the choice found
    given = tc.api.make_smoother(noisy, degree=8, pass_band=0.05)
    assert given.method == "lowpass" and (given.degree, given.pass_band) == (8, 0.05)
    # bilateral's own option picks bilateral
    assert tc.api.make_smoother(noisy, sigma=0.3).method == "bilateral"


def test_monte_carlo_gcv_of_the_followed_filter_is_the_filters_exact_score():
    """The Monte-Carlo divergence of ``denoiser_gcv`` against the exact trace of the
    low-pass filter it follows (choose_filter's score of the same filter)."""
    from trimesh_conserve import lowpass, noise
    from trimesh_conserve.choice import denoiser_gcv

    mesh = noisy_copy(trimesh.creation.icosphere(3), seed=0)
    P = np.asarray(mesh.vertices)
    movable = np.ones(len(P), dtype=bool)
    S = lowpass.smoothing_operator(mesh.edges_unique, movable, len(P))
    d, b, scores = lowpass.choose_filter(P, noise.vertex_normals(P, mesh.faces), S, movable)
    gcv, share, sweeps = denoiser_gcv(mesh, "lowpass", {"degree": d, "pass_band": b})
    assert sweeps > 1
    assert gcv == pytest.approx(scores[(d, b)][0], rel=0.15)
    assert 0.0 < share < 2.0 * scores[(d, b)][1]


def test_flat_patches_that_read_as_smooth_get_the_feature_keeping_denoiser():
    """A noisy cylinder (flat caps, sharp rims) whose low-pass share reads smooth: the
    cross-validated results pick bilateral, whose result is the closer one to the
    clean cylinder (measured here); a noisy sphere keeps lowpass."""
    clean = trimesh.creation.cylinder(1.0, 2.0, sections=48)
    noisy = noisy_copy(clean, seed=1)
    share = tc.choice.lowpass_share(noisy)[0]
    assert tc.choice.HELD_BACK <= share <= tc.choice.TOO_MUCH  # the share alone says smooth
    method, sweeps, reason = tc.choose_method(noisy)
    assert (method, sweeps) == ("bilateral", "auto")
    assert "cross-validates worse" in reason
    picked = surface_distance(tc.smooth(noisy), clean)
    other = surface_distance(tc.smooth(noisy, "lowpass", sweeps="auto"), clean)
    assert picked < 0.8 * other
    sphere = noisy_copy(trimesh.creation.icosphere(3), seed=0)
    method, _, reason = tc.choose_method(sphere)
    assert method == "lowpass" and "does not cross-validate" in reason


def test_the_cross_validation_never_fails_a_mesh_the_smoothers_take():
    """The choice welds as the smoothers do (at 1e-8 of the size): two vertices of a
    2 mm part 3.5 nm apart stay apart, and the mesh gets a method, as ``lowpass``
    itself takes it. A run that moves nothing has no score (not a perfect one)."""
    from trimesh_conserve.choice import denoiser_gcv

    m = noisy_copy(trimesh.creation.icosphere(4), seed=60)
    m.apply_scale(1e-3)
    V = m.vertices.copy()
    e = m.edges_unique[100]
    V[e[0]] = np.round(V[e[0]], 8)
    V[e[1]] = V[e[0]] + 2e-9
    close = trimesh.Trimesh(V, m.faces, process=False)
    tc.smooth(close, "lowpass", sweeps="auto")
    assert tc.choose_method(close)[:2] == ("lowpass", "auto")
    box = trimesh.creation.box().subdivide().subdivide()  # clean: its first sweep undone
    assert denoiser_gcv(box, "bilateral", max_sweeps=20)[0] == np.inf


def _isotropic(mesh, seed, amount=0.25):
    """Noise of ``amount`` mean edge lengths in every direction (seeded)."""
    rng = np.random.default_rng(seed)
    el = mesh.edges_unique_length.mean()
    return trimesh.Trimesh(mesh.vertices + rng.normal(0.0, amount * el / np.sqrt(3),
                                                      mesh.vertices.shape),
                           mesh.faces, process=False)


def test_many_small_creases_get_whichever_denoiser_cross_validates_better():
    """The featuretype CAD part under isotropic noise reads as creases (its filter
    removes 0.09 of the noise level), but bilateral's stop wears its many small
    creases down: the gentle filter cross-validates better, and is closer (0.072
    against 0.084 here). Where ../shared is absent the stand-in part is the other
    way round. Either way the default is the closer of the two."""
    clean = load_shared("featuretype.STL")
    clean.merge_vertices()
    noisy = _isotropic(clean, seed=0)
    method, sweeps, reason = tc.choose_method(noisy)
    assert sweeps == "auto" and "creases" in reason and "cross-validate" in reason
    low = surface_distance(tc.smooth(noisy, "lowpass", sweeps="auto"), clean)
    bil = surface_distance(tc.smooth(noisy, "bilateral", sweeps="auto"), clean)
    picked = surface_distance(tc.smooth(noisy), clean)
    assert picked == pytest.approx(min(low, bil), rel=1e-9)
    assert method == ("lowpass" if low < bil else "bilateral")


def test_coarse_meshes_take_the_smoothest_filter_near_the_least_score():
    """A 16x8 torus under isotropic noise: the filter of least score leaves noise in
    (1.10x Taubin's best N); the smoothest within the score's spread does not."""
    from trimesh_conserve import lowpass, noise
    from trimesh_conserve.choice import _welded

    clean = trimesh.creation.torus(1.0, 0.3, major_sections=16, minor_sections=8)
    noisy = _isotropic(clean, seed=1)
    method, _, reason, found = tc.choice.choose_with_filter(noisy)
    assert method == "lowpass" and "coarse" in reason and "smoothest" in reason
    # the rule, on the scores: the smoothest candidate within the spread
    welded, movable = _welded(noisy)
    P, m = np.asarray(welded.vertices), int(movable.sum())
    S = lowpass.smoothing_operator(welded.edges_unique, movable, len(P))
    least_d, least_b, scores = lowpass.choose_filter(
        P, noise.vertex_normals(P, welded.faces), S, movable)
    gmin = min(v[0] for v in scores.values())
    near = [k for k, v in scores.items()
            if v[0] <= gmin * (1 + lowpass.SPREAD * np.sqrt(2 / m))]
    picked = (found["degree"], found["pass_band"])
    assert picked in near and picked != (least_d, least_b)
    assert scores[picked][1] == min(scores[k][1] for k in near)
    assert scores[picked][1] <= (1 - lowpass.TRACE_GAP) * scores[(least_d, least_b)][1]
    ours = surface_distance(tc.smooth(noisy), clean)
    least = surface_distance(tc.smooth(noisy, "lowpass", degree=least_d, pass_band=least_b,
                                       sweeps="auto"), clean)
    taubin = taubin_best(noisy, clean)
    assert ours <= taubin < least


def test_a_fine_torus_read_as_coarse_keeps_the_filter_of_least_score():
    """At low noise a 48x24 torus reads as coarse; the candidate nearest in score
    with about the same trace (0.0232 against 0.0236) filters 1.2x worse, so the
    filter of least score is kept."""
    clean = trimesh.creation.torus(1.0, 0.3, major_sections=48, minor_sections=24)
    noisy = _isotropic(clean, seed=2, amount=0.15)
    method, _, reason, found = tc.choice.choose_with_filter(noisy)
    share, filt, _ = tc.choice.lowpass_share(noisy)
    assert method == "lowpass" and "coarse" in reason
    assert (found["degree"], found["pass_band"]) == (filt["degree"], filt["pass_band"])
    ours = surface_distance(tc.smooth(noisy), clean)
    assert ours <= taubin_best(noisy, clean)
