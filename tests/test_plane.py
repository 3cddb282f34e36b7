"""2-D label images: boundary chains, region areas and polygons, exact smoothing of maps."""

import numpy as np
import pytest
import shapely
from scipy.spatial import cKDTree

import trimesh_conserve as tc
from trimesh_conserve.regions.plane import junction_angles, path_segments


def voronoi_image(n=64, k=12, seed=0):
    rng = np.random.default_rng(seed)
    seeds = rng.random((k, 2)) * n
    yy, xx = np.mgrid[:n, :n]
    return cKDTree(seeds).query(np.column_stack([yy.ravel(), xx.ravel()]))[1].reshape(n, n)


def pixel_areas(img, pixel=1.0):
    labels, counts = np.unique(img, return_counts=True)
    return {int(k): c * pixel for k, c in zip(labels, counts)}


def check_map(path, regions, img, pixel=1.0, rel=1e-13):
    """Areas, polygons (by shapely), coverage: all from independent measures."""
    want = pixel_areas(img, pixel)
    got = tc.region_areas(path, regions)
    assert set(got) == set(want)
    for k in want:
        assert got[k] == pytest.approx(want[k], rel=rel)
    given = tc.region_polygons(path, regions)
    assert set(given) == set(want)
    for k, p in given.items():
        assert p.is_valid, (k, shapely.is_valid_reason(p))
    # GEOS sums its areas in absolute coordinates: measure them about the map's corner
    corner = np.asarray(path.vertices).min(axis=0)
    polys = {k: shapely.transform(p, lambda c: c - corner) for k, p in given.items()}
    for k, p in polys.items():
        assert p.area == pytest.approx(want[k], rel=max(rel, 1e-12))  # GEOS's own area
    union = shapely.union_all(list(polys.values()))
    total = sum(want.values())
    # no gaps, no overlaps: the union is the rectangle, and the areas add up to it
    assert union.area == pytest.approx(total, rel=1e-12)
    assert sum(p.area for p in polys.values()) == pytest.approx(total, rel=1e-12)
    return given


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_voronoi_maps_have_exact_areas_and_valid_polygons(seed):
    img = voronoi_image(seed=seed)
    path, regions = tc.interfaces_from_labels(img)
    assert len(regions) == len(path.entities)
    check_map(path, regions, img)
    # a rectangle of the image's size
    polys = tc.region_polygons(path, regions)
    union = shapely.union_all(list(polys.values()))
    assert union.equals(shapely.box(0, 0, img.shape[1], img.shape[0]))


def test_chains_end_at_junctions_border_corners_or_close():
    img = voronoi_image(seed=5)
    path, regions = tc.interfaces_from_labels(img)
    a, b, left, right = path_segments(path, regions)
    degree = np.bincount(np.r_[a, b], minlength=len(path.vertices))
    H, W = img.shape
    corners = {(0.0, 0.0), (W, 0.0), (0.0, H), (W, H)}
    for e, (lr) in zip(path.entities, regions):
        p = e.points
        inner = p[1:-1]
        assert (degree[inner] == 2).all()  # one chain runs through an inner point
        if p[0] != p[-1]:  # open: both ends are junctions or image corners
            for end in (p[0], p[-1]):
                assert degree[end] != 2 or tuple(path.vertices[end]) in corners
        assert lr[0] != lr[1]
    # regions are (left, right) in the entity's direction: the smaller label on the left
    assert (regions[:, 0] < regions[:, 1]).all()


def test_pixel_coordinates_spacing_and_origin():
    img = np.array([[1, 1, 2], [1, 3, 2]])
    path, regions = tc.interfaces_from_labels(img, spacing=(0.5, 2.0), origin=(10.0, -4.0))
    assert np.allclose(path.vertices.min(axis=0), [10.0, -4.0])
    assert np.allclose(path.vertices.max(axis=0), [11.5, 0.0])  # 3 columns x 0.5, 2 rows x 2
    polys = check_map(path, regions, img, pixel=1.0)
    # pixel (1, 2) covers [j, j+1] x [i, i+1]: label 3 is pixel (1, 1)
    assert polys[3].equals(shapely.box(10.5, -2.0, 11.0, 0.0))


def test_checkerboard():
    img = (np.add.outer(np.arange(6), np.arange(6)) % 2) + 1
    path, regions = tc.interfaces_from_labels(img)
    polys = check_map(path, regions, img)
    assert polys[1].geom_type == "MultiPolygon" and len(polys[1].geoms) == 18


def test_ring_has_a_hole():
    img = np.ones((9, 9), int)
    img[2:7, 2:7] = 2
    img[4, 4] = 3
    path, regions = tc.interfaces_from_labels(img)
    polys = check_map(path, regions, img)
    assert len(polys[2].interiors) == 1 and len(polys[1].interiors) == 1
    assert polys[3].area == 1.0


def test_region_touching_itself_at_a_corner():
    img = np.zeros((6, 6), int)
    img[1:3, 1:3] = 1
    img[3:5, 3:5] = 1  # the two squares of label 1 meet only at the corner (3, 3)
    path, regions = tc.interfaces_from_labels(img)
    polys = check_map(path, regions, img)
    assert polys[1].geom_type == "MultiPolygon"
    # a ring closed through a corner: label 2 encloses label 3, touching itself there
    img = np.zeros((7, 7), int)
    img[1:6, 1:6] = 2
    img[2:4, 2:4] = 3
    img[4, 4] = 3
    img[4:6, 5] = 0
    check_map(*tc.interfaces_from_labels(img), img)
    # the corner (four chains) is one vertex held fixed by smoothing
    path, regions = tc.interfaces_from_labels(img)
    out = tc.smooth(path, "area-edge", regions=regions, sweeps=5)
    a, b, _, _ = path_segments(path, regions)
    degree = np.bincount(np.r_[a, b], minlength=len(path.vertices))
    assert (degree == 4).any()
    assert np.array_equal(out.vertices[degree == 4], path.vertices[degree == 4])
    check_map(out, regions, img, rel=5e-12)


def test_far_from_the_origin():
    img = voronoi_image(n=48, k=9, seed=7)
    path, regions = tc.interfaces_from_labels(img, spacing=(0.25, 0.25), origin=(1e6, -2e6))
    check_map(path, regions, img, pixel=0.0625, rel=1e-12)
    out = tc.smooth(path, "area-edge", regions=regions, sweeps=10)
    # the output's coordinates near 2e6 are rounded to 2.3e-10, which on regions a
    # few units across is 1e-11 of their area: the floor of any float64 output there
    check_map(out, regions, img, pixel=0.0625, rel=1e-10)


@pytest.mark.parametrize("method", ["area-edge", "tsur", "area-node"])
def test_smoothing_keeps_every_region_and_the_border(method):
    img = voronoi_image(n=64, k=15, seed=11)
    path, regions = tc.interfaces_from_labels(img)
    before = path.vertices.copy()
    out = tc.smooth(path, method, regions=regions, sweeps=20)
    assert np.array_equal(path.vertices, before)  # the input is not modified
    assert len(out.entities) == len(path.entities)
    for e, f in zip(path.entities, out.entities):
        assert np.array_equal(e.points, f.points)
    check_map(out, regions, img, rel=20 * 1e-12)
    H, W = img.shape
    on_x = np.isin(before[:, 0], [0, W])
    on_y = np.isin(before[:, 1], [0, H])
    # border vertices stay on their side, image corners stay
    assert np.array_equal(out.vertices[on_x, 0], before[on_x, 0])
    assert np.array_equal(out.vertices[on_y, 1], before[on_y, 1])
    corner = on_x & on_y
    assert np.array_equal(out.vertices[corner], before[corner])
    if method != "area-node":  # area-node cannot leave a pixel staircase (see the docs)
        assert np.abs(out.vertices - before).max() > 0.1


def test_baselines_conserve_nothing_but_keep_the_map():
    img = voronoi_image(seed=2)
    path, regions = tc.interfaces_from_labels(img)
    want = pixel_areas(img)
    for method in ("laplacian", "taubin"):
        out = tc.smooth(path, method, regions=regions, sweeps=10)
        got = tc.region_areas(out, regions)
        assert max(abs(got[k] / want[k] - 1) for k in want) > 1e-6
        assert all(p.is_valid for p in tc.region_polygons(out, regions).values())


def test_numba_and_numpy_agree_on_maps():
    pytest.importorskip("numba")
    img = voronoi_image(seed=4)
    path, regions = tc.interfaces_from_labels(img)
    runs = [tc.api.make_smoother(path, "area-edge", regions=regions, backend=b).run(10)
            for b in ("numba", "numpy")]
    a, b = (s.result() for s in runs)
    np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=1e-12)
    # the junction pairs ran in both, with the same refusals
    J, _ = junction_angles(path, regions)
    assert (np.abs(a.vertices[J] - path.vertices[J]).max(axis=1) > 1e-6).mean() > 0.9
    assert [h["rejected"] for h in runs[0].history] == [h["rejected"] for h in runs[1].history]


@pytest.mark.parametrize("seed", range(6))
def test_segment_check_finds_what_shapely_finds(seed):
    """The chains' crossing check (both twins) against GEOS on random segments, some
    sharing end points, some collinear, some touching at an end."""
    from trimesh_conserve.kernels import have_numba, layer
    from trimesh_conserve.regions.pairs import _cell_size

    rng = np.random.default_rng(seed)
    n = 300
    pts = np.round(rng.random((200, 2)) * 20, 0 if seed % 2 else 6)  # integer: degenerate
    ends = rng.integers(0, len(pts), (n, 2))
    ends = ends[ends[:, 0] != ends[:, 1]]
    A, B = pts[ends[:, 0]], pts[ends[:, 1]]
    lines = shapely.linestrings(np.stack([A, B], axis=1))
    i, j = shapely.STRtree(lines).query(lines, predicate="intersects")
    share = (ends[i][:, :, None] == ends[j][:, None, :]).any(axis=(1, 2))
    want = np.zeros(len(A), bool)
    want[i[(i != j) & ~share]] = True
    assert want.any() and not want.all()
    for backend in ("numba", "numpy") if have_numba() else ("numpy",):
        for h in (_cell_size(A, B), 0.37, 50.0):  # the grid sets the cost, not the answer
            got = layer("plane", backend).segment_hits(A, B, ends, h)
            assert np.array_equal(got, want), (backend, h)


@pytest.mark.parametrize("labels, words", [
    (np.full((4, 4), 0.5), "fractions"),
    (np.zeros(5, int), "2-D or 3-D"),
    (np.zeros((2, 2, 2, 2), int), "2-D or 3-D"),
    (np.zeros((0, 4), int), "empty"),
    (np.full((3, 3), -1), "outside"),
    (np.zeros((5, 5, 3), np.uint8), "colour image"),
])
def test_bad_images(labels, words):
    with pytest.raises(ValueError, match=words):
        tc.interfaces_from_labels(labels)


@pytest.mark.parametrize("spacing", [(0, 1), (-1, 1), (np.nan, 1), (np.inf, 1), (1, 1, 1)])
def test_bad_spacing(spacing):
    with pytest.raises(ValueError, match="spacing"):
        tc.interfaces_from_labels(np.eye(3, dtype=int), spacing=spacing)


def test_whole_float_labels_are_taken_and_the_input_is_kept():
    img = voronoi_image(n=32, k=5, seed=3).astype(float)
    keep = img.copy()
    path, regions = tc.interfaces_from_labels(img)
    assert np.array_equal(img, keep)
    check_map(path, regions, img.astype(int))
    with pytest.raises(ValueError, match="regions"):
        tc.region_areas(path, regions[:-1])


def test_junctions_move_in_exact_pairs_towards_120_degrees():
    img = voronoi_image(n=96, k=25, seed=8)
    path, regions = tc.interfaces_from_labels(img)
    J, before = junction_angles(path, regions)
    assert len(J) > 10 and np.allclose(before.sum(axis=1), 360.0)
    err0 = np.abs(before - 120).mean()
    s = tc.api.make_smoother(path, "area-edge", regions=regions).run(20)
    out = s.result()
    assert len(s.history) == 20 and max(h["region_drift"] for h in s.history) < 20e-12
    want = pixel_areas(img)
    got = tc.region_areas(out, regions)
    worst = max(abs(got[k] - want[k]) / want[k] for k in want)
    assert s.history[-1]["region_drift"] == pytest.approx(worst, abs=1e-14)
    check_map(out, regions, img, rel=20 * 1e-12)
    moved = np.abs(out.vertices[J] - path.vertices[J]).max(axis=1) > 1e-6
    assert moved.mean() > 0.9  # the triple junctions off the border move
    _, after = junction_angles(out, regions)
    assert np.abs(after - 120).mean() < err0 - 5.0
    # held, as MTEX does: the junctions stay and the angles barely change
    held = tc.smooth(path, "area-edge", regions=regions, sweeps=20, fix_junctions=True)
    assert np.array_equal(held.vertices[J], path.vertices[J])
    check_map(held, regions, img, rel=20 * 1e-12)
    _, kept = junction_angles(held, regions)
    assert np.abs(after - 120).mean() < np.abs(kept - 120).mean() - 3.0


def test_fix_junctions_needs_a_region_map():
    path, regions = tc.interfaces_from_labels(voronoi_image(n=16, k=3))
    with pytest.raises(ValueError, match="region maps"):
        tc.smooth(path, "area-edge", fix_junctions=True)


@pytest.mark.parametrize("seed", range(12))
def test_fuzz_small_maps(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 24))
    img = voronoi_image(n=n, k=int(rng.integers(2, 9)), seed=seed)
    if seed % 2:  # speckle: single pixels, corner touches, one-segment chains
        mask = rng.random(img.shape) < 0.1
        img[mask] = rng.integers(0, 9, mask.sum())
    path, regions = tc.interfaces_from_labels(img)
    method = ("area-edge", "tsur", "area-node")[seed % 3]
    relax = float(rng.uniform(0.3, 1.0))
    out = tc.smooth(path, method, regions=regions, sweeps=10, relax=relax)
    check_map(out, regions, img, rel=10 * 1e-12)


@pytest.mark.parametrize("img", [
    [[0, 0, 0], [1, 0, 1], [0, 0, 0]],  # no triple junction: nothing to pair or hold
    # two chains whose points meet once written in world coordinates (apart by a
    # rounding step in the working frame): the sweep is undone
    [[1, 1, 1, 0], [1, 1, 0, 1], [1, 1, 1, 1], [1, 1, 0, 1]],
])
@pytest.mark.parametrize("method", ["area-edge", "tsur", "area-node"])
def test_small_maps_that_once_failed(img, method):
    img = np.array(img)
    path, regions = tc.interfaces_from_labels(img)
    for sweeps in (1, 10):
        out = tc.smooth(path, method, regions=regions, sweeps=sweeps)
        check_map(out, regions, img, rel=10 * 1e-12)


@pytest.mark.parametrize("seed", range(40))
def test_fuzz_random_pixel_maps(seed):
    """Random labels (and blocks of them), odd pixel sizes and corners far away:
    areas exact, polygons valid, no gaps, no overlaps."""
    rng = np.random.default_rng(100 + seed)
    h, w = rng.integers(1, 16, 2)
    k = int(rng.integers(2, 6))
    img = rng.integers(0, k, (h, w))
    if seed % 2:
        img = np.kron(rng.integers(0, k, (h // 3 + 1, w // 3 + 1)), np.ones((3, 3), int))[:h, :w]
    pixel = tuple(rng.choice([1.0, 0.5, 3.7], 2))
    path, regions = tc.interfaces_from_labels(img, spacing=pixel)
    method = ("area-edge", "tsur", "area-node")[seed % 3]
    out = tc.smooth(path, method, regions=regions, sweeps=int(rng.choice([1, 5, 20])),
                    fix_junctions=bool(seed % 5 == 0))
    check_map(out, regions, img, pixel=pixel[0] * pixel[1], rel=20 * 1e-12)
