"""
Every grain a closed 2-manifold: where a region touches itself across a voxel edge
or at a corner, the extraction splits the corner per side, so every region's own
mesh is watertight with its exact volume, before and after smoothing. The
splitting is checked against a plain reference (every corner's faces grouped
through shared edges, on all corners).
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import trimesh_conserve as tc
from trimesh_conserve.checks import _edges_through
from trimesh_conserve.regions import extract
from trimesh_conserve.smoothers import regions as region_smoothers

from _helpers import needs_numba


def voronoi(n, grains, seed):
    rng = np.random.default_rng(seed)
    seeds = rng.random((grains, 3)) * n
    centres = np.stack(np.meshgrid(*(np.arange(n) + 0.5,) * 3, indexing="ij"), -1)
    return cKDTree(seeds).query(centres.reshape(-1, 3))[1].reshape(n, n, n)


def diagonal_edge():
    d = np.zeros((4, 4, 5), int)
    d[1, 1, 1:4] = 1
    d[2, 2, 1:4] = 1
    return d


def diagonal_corner():
    d = np.zeros((4, 4, 4), int)
    d[1, 1, 1] = d[2, 2, 2] = 1
    return d


def three_around_an_edge():
    d = np.zeros((4, 4, 3), int)
    d[1, 1, 1] = 1
    d[2, 2, 1] = 1
    d[1, 2, 1] = 2
    return d


def two_cones():  # two other labels at opposite corners of one grain's block
    d = np.ones((4, 4, 4), int)
    d[1, 1, 1] = 2
    d[2, 2, 2] = 3
    return d


CASES = {
    "voronoi-0": lambda: voronoi(24, 30, 0),
    "voronoi-3": lambda: voronoi(32, 30, 3),
    "voronoi-2": lambda: voronoi(20, 40, 2),
    "checkerboard": lambda: np.indices((4, 4, 4)).sum(axis=0) % 2,
    "diagonal-edge": diagonal_edge,
    "diagonal-edge-to-the-box": lambda: np.pad(np.eye(2, dtype=int)[:, :, None]
                                               .repeat(3, axis=2) + 1, 1)[:, :, 1:-1],
    "diagonal-corner": diagonal_corner,
    "two-cones": two_cones,
    "one-edge-neck": three_around_an_edge,
}


#: where a checkerboard of two labels meets the outer box, the label that does not
#: pass through its edge still touches itself at the box corner: watertight (every
#: edge has two faces) but not split at that vertex (that would need a new edge of
#: zero length); every other case is a manifold at every vertex too
SADDLES = {"checkerboard", "diagonal-edge-to-the-box"}


def _vertex_manifold(m):
    """Every vertex's faces form one fan (one cycle of edges around it)."""
    import networkx as nx

    f = np.asarray(m.faces)
    for v in np.unique(f):
        rows = f[(f == v).any(axis=1)]
        g = nx.Graph()
        for row in rows:
            others = [int(u) for u in row if u != v]
            g.add_edge(*others)
        if nx.number_connected_components(g) != 1:
            return False
    return True


def _check_grains(mesh, regions, counts, vertex_check=True):
    meshes = tc.region_meshes(mesh, regions)
    assert set(meshes) == set(counts)
    for label, m in meshes.items():
        assert m.is_watertight, label
        assert m.volume == pytest.approx(counts[label], rel=1e-12, abs=1e-12), label
        if vertex_check:
            assert _vertex_manifold(m), label


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_grain_is_a_closed_manifold_with_its_volume(case):
    lab = CASES[case]()
    mesh, regions = tc.interfaces_from_labels(lab)
    counts = extract.label_counts(lab)
    _check_grains(mesh, regions, counts, vertex_check=case not in SADDLES)
    # the coincident copies are where grains touch themselves, nowhere else
    if case.startswith(("diagonal", "checkerboard", "one", "two")):
        u, c = np.unique(mesh.vertices, axis=0, return_counts=True)
        # a checkerboard's inner corner: one vertex per voxel of the separated label
        assert c.max() == (4 if case == "checkerboard" else 2)


def _crossings(P, faces, near, eps=1e-9):
    """
    Pairs of faces that cross (an edge of one passes through the inside of the
    other), among the faces with a vertex in ``near`` and every face whose centre lies
    within two voxels of theirs; faces that share a vertex are not compared. A plain
    segment-triangle test (Moller-Trumbore, strict in every parameter).
    """
    from scipy.spatial import cKDTree

    f = np.asarray(faces)
    X = P[f]
    centre = X.mean(axis=1)
    mine = np.flatnonzero(np.isin(f, near).any(axis=1))
    if not len(mine):
        return 0
    hits = cKDTree(centre).query_ball_point(centre[mine], 2.0)
    a = np.repeat(mine, [len(h) for h in hits])
    b = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits])
    keep = (a != b) & ~(f[a][:, :, None] == f[b][:, None, :]).any(axis=(1, 2))
    a, b = a[keep], b[keep]

    # the segment-triangle test of the library's crossing check (checked there against
    # a plain loop over every pair: tests/test_region_targets.py)
    def edge_through(s, t):
        return _edges_through(X, s, t, eps)

    return int((edge_through(a, b) | edge_through(b, a)).sum())


@needs_numba
@pytest.mark.parametrize("method", ["volume-edge", "volume-node", "tsur"])
@pytest.mark.parametrize("case", ["voronoi-0", "checkerboard", "diagonal-edge",
                                  "two-cones"])
def test_grains_stay_closed_and_exact_after_smoothing(case, method):
    lab = CASES[case]()
    mesh, regions = tc.interfaces_from_labels(lab)
    out = tc.smooth(mesh, method, regions=regions, sweeps=10)
    counts = extract.label_counts(lab)
    _check_grains(out, regions, counts, vertex_check=False)
    # the copies of a split corner move, each with its own side (they were held
    # before the guard kept their faces apart; on the checkerboard, where every
    # corner is split, the first sweep crosses and its corners are held)
    P0, P1 = np.asarray(mesh.vertices), np.asarray(out.vertices)
    order = np.lexsort(P0.T[::-1])
    same = (P0[order[1:]] == P0[order[:-1]]).all(axis=1)
    a, b = order[1:][same], order[:-1][same]
    if case in ("diagonal-edge", "two-cones") and method == "volume-edge":
        assert len(a) and (P1[a] != P1[b]).any()
    # and no face passes through another anywhere (the checker finds none at the
    # start either): the guard undoes what each sweep crosses (volume-node's line
    # moves folded sheets across each other near junctions on the Voronoi volume
    # without it: 10 crossing pairs after 10 sweeps)
    everywhere = np.arange(len(P0))
    assert _crossings(P0, mesh.faces, everywhere) == 0
    assert _crossings(P1, out.faces, everywhere) == 0
    assert len(tc.checks.crossing_faces(out)) == 0  # none sharing a vertex either
    if case == "voronoi-0":
        assert np.abs(P1 - P0).max() > 0.1  # and the grains did smooth


def test_the_crossing_check_sees_crossing_faces():
    """The check of the test above: two triangles through each other are seen, two
    apart are not."""
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],
                  [0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [0.9, 0.9, 0.5]], dtype=float)
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    assert _crossings(P, faces, [0]) == 1
    P[3:, 2] += 1.0
    assert _crossings(P, faces, [0]) == 0


def test_grains_of_many_volumes_are_closed():
    """Over several Voronoi and Potts volumes (before the splitting, 85 of 150 and
    80 of 450 grains of such volumes were not watertight), necks of one voxel edge
    included (their two sides get a middle vertex each)."""
    for lab in ([voronoi(24, 30, s) for s in range(4)]
                + [tc.potts_grains((24, 24, 24), seeds=60, sweeps=5, seed=s,
                                   backend="numpy") for s in range(3)]):
        mesh, regions = tc.interfaces_from_labels(lab)
        counts = extract.label_counts(lab)
        for label, m in tc.region_meshes(mesh, regions).items():
            assert m.is_watertight, label
            assert m.volume == pytest.approx(counts[label], rel=1e-12)


def _split_everywhere(p, cells):
    out = np.zeros(int(np.prod([s - 1 for s in p.shape])), dtype=bool)
    out[cells] = True
    return out


def _alone(cube, d):
    """Voxel d of a 2 x 2 x 2 cube has no face neighbour of its label in it."""
    return all(cube[tuple(d[:c] + (1 - d[c],) + d[c + 1:])] != cube[d] for c in range(3))


def _pinches_one_by_one(p):
    """``extract._pinch_corners`` of every corner, one corner at a time."""
    n = [s - 1 for s in p.shape]
    out = np.zeros(n, dtype=bool)
    for i, j, k in np.ndindex(*n):
        cube = p[i:i + 2, j:j + 2, k:k + 2]
        for a in ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)):
            b = tuple(1 - x for x in a)
            if _alone(cube, a) and _alone(cube, b):
                out[i, j, k] = True
            if cube[a] != cube[b]:
                continue
            joined = False
            for first in range(3):
                for second in range(3):
                    if second == first:
                        continue
                    m1 = list(a)
                    m1[first] = 1 - m1[first]
                    m2 = list(m1)
                    m2[second] = 1 - m2[second]
                    joined |= cube[tuple(m1)] == cube[a] and cube[tuple(m2)] == cube[a]
            if not joined:
                out[i, j, k] = True
    return out.reshape(-1)


@pytest.mark.parametrize("seed", range(4))
def test_pinch_corners_match_one_corner_at_a_time(seed, monkeypatch):
    """The gathered, blocked test of every corner agrees with a loop over the
    corners (blocks smaller than the grid, so that several are taken)."""
    rng = np.random.default_rng(seed)
    p = rng.integers(0, 2 + seed, (7, 6, 8))
    monkeypatch.setattr(extract, "_PINCH_BLOCK", 37)
    want = _pinches_one_by_one(p)
    every = np.arange(len(want))
    np.testing.assert_array_equal(extract._pinch_corners(p, every), want)
    some = np.sort(rng.choice(every, len(every) // 3, replace=False))
    np.testing.assert_array_equal(np.flatnonzero(extract._pinch_corners(p, some)),
                                  some[want[some]])
    assert want.any() and not want.all()


@pytest.mark.parametrize("seed", range(6))
def test_the_candidate_corners_miss_no_split(seed, monkeypatch):
    """The corners looked at (ends of split edges, pinches) give the same mesh as
    grouping the faces at every corner."""
    rng = np.random.default_rng(seed)
    lab = (rng.integers(0, 2 + seed, (8, 8, 8)) if seed % 2
           else voronoi(16, 12 + 4 * seed, seed))
    fast, regions = tc.interfaces_from_labels(lab)
    monkeypatch.setattr(extract, "_pinch_corners", _split_everywhere)
    full, regions_full = tc.interfaces_from_labels(lab)
    assert len(fast.vertices) == len(full.vertices)
    np.testing.assert_array_equal(regions, regions_full)
    # the same faces, vertex for vertex, up to the numbering of the copies
    def key(m):
        corners = np.round(np.asarray(m.vertices)[m.faces] * 2).astype(int)
        return np.sort(corners.reshape(len(m.faces), -1), axis=0)

    np.testing.assert_array_equal(key(fast), key(full))


def _line_sides(mesh, regions):
    """Faces with two sides on lines (three consecutive line vertices: a triangle the
    straightening line folds flat), counted on the mesh: edges with three or more
    labels around them, or on two box planes."""
    f = np.asarray(mesh.faces)
    v = np.asarray(mesh.vertices)
    e = np.sort(np.stack((f, np.roll(f, -1, axis=1)), axis=-1).reshape(-1, 2), axis=1)
    face = np.repeat(np.arange(len(f)), 3)
    _, edge = np.unique(e, axis=0, return_inverse=True)
    edge = edge.reshape(-1)
    labels = [set() for _ in range(edge.max() + 1)]
    for k, fc in zip(edge.tolist(), face.tolist()):
        labels[k].update(regions[fc].tolist())
    lo, hi = v.min(axis=0), v.max(axis=0)
    ends = v[e]
    on_planes = ((np.isclose(ends, lo) | np.isclose(ends, hi)).all(axis=1)).sum(axis=1)
    line = np.array([len(s) >= 3 for s in labels])[edge] | (on_planes >= 2)
    return int((line.reshape(-1, 3).sum(axis=1) >= 2).sum())


def test_staircase_lines_are_not_split_into_flat_triangles(monkeypatch):
    """At the inner corner of a staircase line a quad is split through that corner, so
    that the line straightens without folding triangles flat: fewer faces with two
    line sides (only quads with three line sides keep one), fewer moves refused, a
    smoother result. (Measured with one pass of the pairs per sweep, as the figures
    below were; the default two refuse 3014 over their 20 passes, to 1.46 deg.)"""
    monkeypatch.setattr(region_smoothers, "PAIR_PASSES", 1)
    lab = voronoi(32, 20, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    flat = _line_sides(mesh, regions)
    assert flat < 0.01 * len(mesh.faces)
    s = tc.REGISTRY[("volume-edge", "regions")](mesh, regions=regions)
    s.run(10)
    rejected = sum(h["rejected"] for h in s.history)
    # with every quad split along one diagonal: 2.8 % of the faces, 4.6 deg, 3685
    # refused (the pairs of two classes then refused 2020 and reached 2.45 deg)
    assert s.geometry.roughness() < 4.0 and rejected < 2600
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    after = tc.region_volumes(s.to_trimesh(), regions)
    assert max(abs(after[k] / counts[k] - 1) for k in counts) < 1e-12 * 10


@needs_numba
def test_no_faces_cross_on_a_fragmented_volume():
    """Random labels (a third of the vertices are pinned copies of split corners):
    after 10 sweeps of volume-edge no face passes through another. Pairs of two
    classes beside the pinned copies folded the pinched sides through each other
    there (10 crossing pairs); they are not formed beside them."""
    lab = np.random.default_rng(0).integers(1, 4, (8, 8, 8))
    mesh, regions = tc.interfaces_from_labels(lab)
    out = tc.smooth(mesh, "volume-edge", regions=regions, sweeps=10)
    P = np.asarray(out.vertices)
    assert np.abs(P - mesh.vertices).max() > 0.1
    assert _crossings(P, out.faces, np.arange(len(P))) == 0
    assert len(tc.checks.crossing_faces(out)) == 0  # pairs sharing a vertex too
    _check_grains(out, regions, extract.label_counts(lab), vertex_check=False)
