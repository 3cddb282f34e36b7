"""
The region guard keeps faces apart: after every sweep, faces that share one vertex
and pass through each other (``star_crossings``) are moved back toward where they
were, with exact pair moves, or the sweep is undone. Checked against a plain loop
over the stars, on both backends, and with trimesh's volume of every grain's mesh.
"""

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

import trimesh_conserve as tc
from trimesh_conserve.api import make_smoother
from trimesh_conserve.checks import _edges_through
from trimesh_conserve.kernels import get_backend
from trimesh_conserve.smoothers import untangling

from _helpers import needs_numba


def voronoi(n, grains, seed):
    rng = np.random.default_rng(seed)
    seeds = rng.random((grains, 3)) * n
    centres = np.stack(np.meshgrid(*(np.arange(n) + 0.5,) * 3, indexing="ij"), -1)
    return cKDTree(seeds).query(centres.reshape(-1, 3))[1].reshape(n, n, n)


def loop_star_crossings(P, faces):
    """Every pair of faces that share exactly one vertex, tested one by one with the
    segment test of ``checks.crossing_faces``: the crossing pairs, sorted."""
    X = P[faces]
    star = {}
    for f, corners in enumerate(faces):
        for v in corners:
            star.setdefault(int(v), []).append(f)
    found = set()
    for members in star.values():
        for f, g in itertools.combinations(members, 2):
            if len(set(faces[f]) & set(faces[g])) != 1:
                continue
            a, b = np.array([f]), np.array([g])
            if (_edges_through(X, a, b, 1e-9, faces)
                    | _edges_through(X, b, a, 1e-9, faces))[0]:
                found.add((min(f, g), max(f, g)))
    return sorted(found)


def crumpled(seed, amount, geometry=False):
    """An extracted 5^3 three-label mesh with its vertices moved at random: many
    faces through each other, some sharing a vertex. With ``geometry`` also its
    ``RegionGeometry`` (its sheet vertices and turned slots)."""
    lab = np.random.default_rng(seed).integers(1, 4, (5, 5, 5))
    mesh, regions = tc.interfaces_from_labels(lab)
    rng = np.random.default_rng(seed + 100)
    P = np.asarray(mesh.vertices) + rng.normal(0, amount, mesh.vertices.shape)
    faces = np.asarray(mesh.faces, dtype=np.int32)
    if geometry:
        return P, faces, tc.regions.RegionGeometry(mesh, regions)
    return P, faces


def no_disks(P, vf_faces):
    """The last three arguments of ``star_crossings`` for stars taken as they are."""
    slots = np.zeros(len(vf_faces), dtype=np.int32)
    return np.zeros(len(P), dtype=bool), slots, slots


def csr_stars(faces, n):
    order = np.argsort(faces.ravel(), kind="stable")
    vf_faces = (order // 3).astype(np.int32)
    vf_off = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(faces.ravel(), minlength=n), out=vf_off[1:])
    return vf_off, vf_faces


@pytest.mark.parametrize("seed,amount", [(0, 0.3), (1, 0.6), (2, 0.05)])
def test_star_crossings_agree_with_a_loop_on_both_backends(seed, amount):
    P, faces = crumpled(seed, amount)
    vf_off, vf_faces = csr_stars(faces, len(P))
    pairs = loop_star_crossings(P, faces)
    if amount >= 0.3:
        assert len(pairs) > 5  # the case has crossings to find
    flagged = np.unique(np.array(pairs, dtype=np.int64).ravel())
    backends = ["numpy"] + (["numba"] if tc.kernels.have_numba() else [])
    for name in backends:
        k = get_backend(name)
        flags = np.zeros(len(faces), dtype=np.int8)
        count = k.star_crossings(P, faces, vf_off, vf_faces,
                                 np.arange(len(P), dtype=np.int64), flags,
                                 *no_disks(P, vf_faces))
        assert count == len(pairs), name
        np.testing.assert_array_equal(np.flatnonzero(flags), flagged)
        # a part of the stars: only the pairs at those vertices
        some = np.arange(0, len(P), 3, dtype=np.int64)
        flags[:] = 0
        part = k.star_crossings(P, faces, vf_off, vf_faces, some, flags,
                                *no_disks(P, vf_faces))
        at = set(some.tolist())
        assert part == sum(1 for f, g in pairs if set(faces[f]) & set(faces[g]) & at)


@pytest.mark.parametrize("seed,amount,far", [(0, 0.3, 0), (1, 0.6, 0), (2, 0.05, 0),
                                             (3, 0.3, 60)])
def test_zone_crossings_agree_with_a_loop_on_both_backends(seed, amount, far):
    """Faces of a zone against every face that shares no vertex with them: both
    twins find the pairs a plain loop over every pair finds, each pair once (also
    with ``far`` vertices thrown far, a few of them very far: long faces, over half
    a grid cell in radius, which the compiled twin's grid keeps on a level of their
    own, and the longest of those in a list)."""
    P, faces = crumpled(seed, amount)
    if far:
        P = P.copy()
        rng = np.random.default_rng(seed)
        pick = rng.choice(len(P), far, replace=False)
        P[pick] *= rng.choice([3.0] * 6 + [40.0], far)[:, None]
        grid = get_backend("numba").face_grid(P, faces) if tc.kernels.have_numba() else None
        if grid is not None:  # many large faces on the second level, some listed
            cells = int(np.prod(grid[1][5]))
            assert len(grid[1][0]) > 20 and grid[1][1][cells + 1] > grid[1][1][cells]
    zone = np.arange(0, len(faces), 4, dtype=np.int64)
    in_zone = np.zeros(len(faces), dtype=bool)
    in_zone[zone] = True
    X = P[faces]
    # every pair, no candidates: a zone face with each face (zone pairs once)
    f, g = np.repeat(zone, len(faces)), np.tile(np.arange(len(faces)), len(zone))
    keep = (g != f) & ~(in_zone[g] & (g < f)) & ~(
        faces[f][:, :, None] == faces[g][:, None, :]).any(axis=(1, 2))
    f, g = f[keep], g[keep]
    cross = _edges_through(X, f, g, 1e-9) | _edges_through(X, g, f, 1e-9)
    pairs = list(zip(f[cross].tolist(), g[cross].tolist()))
    if amount >= 0.3:
        assert len(pairs) > 5  # the case has crossings to find
    flagged = np.unique(np.array(pairs, dtype=np.int64).ravel())
    # a grid of the faces where they were before some vertices moved, with the
    # faces that moved since marked stale (as the rounds of the untangling do)
    rng = np.random.default_rng(seed)
    before = P.copy()
    moved = rng.random(len(P)) < 0.2
    before[moved] += rng.normal(0.0, 2.0 * amount + 0.1, (moved.sum(), 3))
    stale = moved[faces].any(axis=1)
    assert stale.any() and not stale.all()
    for name in ["numpy"] + (["numba"] if tc.kernels.have_numba() else []):
        k = get_backend(name)
        for grid, marked in ((k.face_grid(P, faces), np.zeros(len(faces), dtype=bool)),
                             (k.face_grid(before, faces), stale)):
            flags = np.zeros(len(faces), dtype=np.int8)
            count = k.zone_crossings(P, faces, zone, in_zone, flags, grid, marked)
            assert count == len(pairs), name
            np.testing.assert_array_equal(np.flatnonzero(flags), flagged)


def grain_drift(out, regions, lab):
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    meshes = tc.region_meshes(out, regions)
    for m in meshes.values():
        assert m.is_watertight
    return max(abs(m.volume / counts[k] - 1) for k, m in meshes.items())


@needs_numba
@pytest.mark.parametrize("method", ["volume-node", "volume-edge", "tsur"])
def test_no_face_crosses_another_and_every_grain_is_exact(method):
    lab = voronoi(24, 30, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, method, regions=regions)
    s.run(10)
    out = s.to_trimesh()
    assert len(tc.checks.crossing_faces(out)) == 0
    assert grain_drift(out, regions, lab) < 1e-12 * 10
    assert all("crossings" in h for h in s.history)
    if method == "volume-node":  # its line moves cross faces there, and are undone
        assert sum(h["crossings"] for h in s.history) > 0
        assert not s.converged


@needs_numba
def test_without_the_guard_the_faces_cross():
    """The case above crosses without the guard: the check can fail."""
    lab = voronoi(24, 30, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, "volume-node", regions=regions, guard=False)
    s.run(10)
    assert "crossings" not in s.history[-1]
    assert len(tc.checks.crossing_faces(s.to_trimesh())) > 0


@needs_numba
def test_a_sweep_whose_crossings_stay_is_undone_bit_for_bit(monkeypatch):
    monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", 0)
    monkeypatch.setattr(untangling, "REDO", 0)
    lab = voronoi(24, 30, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, "volume-node", regions=regions)
    for _ in range(10):
        before = s.geometry.positions.copy()
        s.run(1)
        if s.history[-1]["undone"]:
            break
    entry = s.history[-1]
    assert entry["undone"] and entry["crossings"] > 0 and entry["max_move"] == 0.0
    np.testing.assert_array_equal(s.geometry.positions, before)
    assert not s.converged
    assert len(tc.checks.crossing_faces(s.to_trimesh())) == 0
    # the corners still crossing are held, so the run goes on with another sweep,
    # which does not move them
    assert entry["held"] > 0 and (s._held > 0).sum() == entry["held"]
    hold = s._held > len(s.history)
    s.run(1)
    assert len(s.history) >= 2 and s.history[-1] is not entry
    np.testing.assert_array_equal(s.geometry.positions[hold], before[hold])
    assert not (s.history[-1]["undone"] and not s.history[-1]["held"])


@needs_numba
def test_corners_that_stay_crossed_are_held_for_a_few_sweeps(monkeypatch):
    """No moves back: the sweep runs again without the crossing corners, which are
    then held for ``HOLD`` sweeps: they do not move."""
    monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", 0)
    lab = voronoi(14, 10, 2)
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, "volume-node", regions=regions)
    while s._held is None and len(s.history) < 10:
        s.run(1)
    assert s._held is not None and not s.history[-1]["undone"]
    done = len(s.history)
    held = np.flatnonzero(s._held == done - 1 + untangling.HOLD)
    assert len(held)
    at = s.geometry.positions[held].copy()
    s.run(untangling.HOLD - 1)
    still = s._held[held] == done - 1 + untangling.HOLD  # not held again since
    np.testing.assert_array_equal(s.geometry.positions[held][still], at[still])
    assert len(tc.checks.crossing_faces(s.to_trimesh())) == 0


@needs_numba
@pytest.mark.parametrize("method,options", [("volume-node", {}), ("volume-edge", {}),
                                            ("volume-edge", {"target_passes": 0})])
def test_a_sweep_run_again_without_the_crossing_corners_stays_exact(monkeypatch, method,
                                                                    options):
    """No moves back (0 rounds): every crossing sweep runs again from its start
    without the operations at the crossing faces' corners, and goes on."""
    monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", 0)
    # (volume-edge's two pair passes toward shared targets cross none on (14, 10, 2))
    lab = voronoi(16, 12, 3)
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, method, regions=regions, **options)
    s.run(8)
    assert sum(h["crossings"] for h in s.history) > 0 and not s.converged
    out = s.to_trimesh()
    assert len(tc.checks.crossing_faces(out)) == 0
    assert grain_drift(out, regions, lab) < 1e-12 * 8
    assert np.abs(s.geometry.positions - s.geometry._initial).max() > 0.1
    # and smooths about as far as with the moves back; with the shared targets
    # (volume-edge's default) more sweeps cross and hold corners: 3.55 deg against
    # 3.37 after 8 sweeps
    monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", 4)
    plain = make_smoother(mesh, method, regions=regions, **options).run(8)
    near = 1.05 if method == "volume-node" or options else 1.15
    assert s.geometry.roughness() < near * plain.geometry.roughness()


@needs_numba
def test_the_backends_untangle_alike():
    lab = voronoi(14, 10, 2)
    mesh, regions = tc.interfaces_from_labels(lab)
    runs = {}
    for name in ("numba", "numpy"):
        s = make_smoother(mesh, "volume-node", regions=regions, backend=name)
        s.run(6)
        runs[name] = s
    a, b = runs["numba"], runs["numpy"]
    assert [h["crossings"] for h in a.history] == [h["crossings"] for h in b.history]
    assert sum(h["crossings"] for h in a.history) > 0
    np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, atol=1e-10)


def test_a_star_of_many_faces_is_checked_too():
    """A fan of 80 faces around one vertex, wound twice: beyond the block the
    compiled check holds for one star (64 faces), checked as the loop says."""
    rng = np.random.default_rng(4)
    n = 80
    angle = np.linspace(0, 4 * np.pi, n, endpoint=False)  # wound twice: faces overlap
    # the first turn flat at radius 1, the second inside it at radius 0.6, up and down:
    # its rim edges pass through the first turn's faces
    radius = np.where(np.arange(n) < n // 2, 1.0, 0.6)
    height = np.where(np.arange(n) < n // 2, 0.0, rng.choice([-0.5, 0.5], n))
    rim = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), height])
    P = np.vstack([[0.0, 0.0, 0.0], rim])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)], dtype=np.int32)
    vf_off, vf_faces = csr_stars(faces, len(P))
    pairs = loop_star_crossings(P, faces)
    assert len(pairs) > 10
    for name in ["numpy"] + (["numba"] if tc.kernels.have_numba() else []):
        flags = np.zeros(len(faces), dtype=np.int8)
        # the centre's fan closes (each rim vertex once as a next and once as a prev
        # corner), but winds twice: it is tested pair by pair
        disk = np.zeros(len(P), dtype=bool)
        disk[0] = True
        count = get_backend(name).star_crossings(
            P, faces, vf_off, vf_faces, np.arange(len(P), dtype=np.int64), flags, disk,
            faces[vf_faces, 1], faces[vf_faces, 2])
        assert count == len(pairs), name
        np.testing.assert_array_equal(np.flatnonzero(flags),
                                      np.unique(np.array(pairs).ravel()))


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_stars_proved_embedded_have_no_crossing_pair(seed):
    """The compiled check skips the stars of sheet vertices that ``_embedded`` proves
    embedded (their fan, seen along its area vector, winds once with every face
    turned the same way): on region meshes moved at random by several amounts, no
    such star holds a crossing pair of the plain loop, most stars of a mesh moved a
    little are proved, and the counts and flags with the proof are the ones without
    it and the loop's."""
    from trimesh_conserve.kernels.apart_numba import _embedded

    proved_some = False
    for amount in (0.02, 0.1, 0.3, 0.6):
        P, faces, g = crumpled(seed, amount, geometry=True)
        pairs = loop_star_crossings(P, faces)
        crossed = set()
        for f, h in pairs:
            crossed |= set(faces[f].tolist()) & set(faces[h].tolist())
        sheet = np.flatnonzero(g.sheet)
        assert len(sheet) > 20
        proved = [v for v in sheet.tolist() if _embedded(
            P, v, g.vf_offsets[v], g.vf_offsets[v + 1], g.slot_next, g.slot_prev)]
        assert not crossed & set(proved), amount
        if amount == 0.02:
            assert len(proved) > 0.8 * len(sheet)
            proved_some = True
        counts = []
        for disk in (g.sheet, np.zeros(len(P), dtype=bool)):
            flags = np.zeros(len(faces), dtype=np.int8)
            counts.append((get_backend("numba").star_crossings(
                P, g.faces, g.vf_offsets, g.vf_faces, np.arange(len(P), dtype=np.int64),
                flags, disk, g.slot_next, g.slot_prev), np.flatnonzero(flags).tolist()))
        assert counts[0] == counts[1]
        assert counts[0][0] == len(pairs)
        assert counts[0][1] == np.unique(np.array(pairs, dtype=np.int64).ravel()).tolist()
    assert proved_some


def test_the_pairs_near_the_crossings_are_every_pair_edge_within_the_rings():
    """The moves back take the pair edges with both ends within two rings of the
    corners, found from the vertices' own edges: the same edges, in the same order,
    as a pass over every edge."""
    from trimesh_conserve.regions.geometry import RegionGeometry

    mesh, regions = tc.interfaces_from_labels(voronoi(20, 12, 0))
    g = RegionGeometry(mesh, regions)
    s = type("S", (), {"geometry": g})()
    rng = np.random.default_rng(0)
    pair = g.interface_edges | g.triple_edges | g.mixed_edges
    for k in (1, 5, 40):
        ring = untangling._rings(g, rng.integers(0, g.n_points, k), 2)
        every = np.flatnonzero(pair & ring[g.edges[:, 0]] & ring[g.edges[:, 1]])
        assert len(every) and np.array_equal(untangling._pairs_within(s, ring), every)
    assert not len(untangling._pairs_within(s, np.zeros(g.n_points, dtype=bool)))


@needs_numba
@pytest.mark.parametrize("method", ["volume-node", "volume-edge"])
def test_held_corners_stay_put_through_the_moves_back(method):
    """On a crop of a real volume of thin channels (``../shared/labels``), the corners
    held after crossings do not move while they are held, the moves back near other
    crossings included (their pair shifts once moved them by up to 0.18 voxel, which
    made new crossings, so that sweeps were undone), and no sweep is undone."""
    import os

    from _helpers import SHARED

    path = os.path.join(SHARED, "..", "labels", "channels_facies.npz")
    if not os.path.exists(path):
        pytest.skip("../shared/labels is absent")
    lab = np.load(path)["labels"][100:140, 100:140, 30:50]
    mesh, regions = tc.interfaces_from_labels(lab)
    s = make_smoother(mesh, method, regions=regions)
    orig, seen = untangling.untangle, []

    def spy(smoother, saved):
        held = smoother._held
        frozen = (held > len(smoother.history) if held is not None
                  else np.zeros(len(saved), dtype=bool))
        before = smoother.geometry.positions[frozen].copy()
        out = orig(smoother, saved)
        seen.append((int(frozen.sum()), smoother.geometry.positions[frozen] - before))
        return out

    untangling.untangle = spy
    try:
        s.run(8)
    finally:
        untangling.untangle = orig
    assert sum(1 for n, _ in seen if n) >= 5  # moves back with corners held
    assert not any(moved.any() for _, moved in seen)
    assert not any(h["undone"] for h in s.history)
    out = s.to_trimesh()
    assert grain_drift(out, regions, lab) < 1e-12 * 8
    assert len(tc.checks.crossing_faces(out)) == 0
    if method == "volume-edge":  # (volume-node does not take stair steps away)
        assert s.geometry.roughness() < 0.5 * s.geometry.roughness(s.geometry._initial)


@needs_numba
def test_moves_back_that_stall_settle_in_shorter_steps(monkeypatch):
    """On a Potts volume, the fifth sweep's crossings stay after 16 rounds of full
    steps back (every full step back of their cluster would turn a face), so the
    sweep runs again and holds corners; with the rounds of half and quarter steps
    after them it settles, holds none, and stays exact and apart. The first four
    sweeps settle within the full rounds and are the same, bit for bit."""
    lab = tc.potts_grains((24,) * 3, seeds=40, sweeps=3, seed=5)
    mesh, regions = tc.interfaces_from_labels(lab)
    runs = {}
    for rounds in (untangling.HALVE, untangling.UNTANGLE_ROUNDS):
        monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", rounds)
        s = make_smoother(mesh, "volume-edge", regions=regions)
        s.run(4)
        four = s.geometry.positions.copy()
        s.run(1)
        runs[rounds] = (four, s)
    (full4, full), (short4, short) = runs[untangling.HALVE], runs[24]
    np.testing.assert_array_equal(full4, short4)
    assert not any(h["held"] for h in full.history[:4])
    assert full.history[4]["held"] > 0 and not full.history[4]["undone"]
    assert short.history[4]["held"] == 0 and not short.history[4]["undone"]
    assert short.history[4]["crossings"] > 0
    out = short.to_trimesh()
    assert len(tc.checks.crossing_faces(out)) == 0
    assert grain_drift(out, regions, lab) < 1e-12 * 5
    assert np.abs(short.geometry.positions - short4).max() > 0.1
    # the numpy twins take the same shorter steps: the same counts, the same positions
    twin = make_smoother(mesh, "volume-edge", regions=regions, backend="numpy").run(5)
    keys = ("held", "crossings", "rejected", "skipped")
    assert ([[h[k] for k in keys] for h in twin.history]
            == [[h[k] for k in keys] for h in short.history])
    np.testing.assert_allclose(twin.geometry.positions, short.geometry.positions, atol=1e-9)


@needs_numba
def test_after_an_undone_sweep_the_targets_take_half_the_passes(monkeypatch):
    # no moves back and no second try: a sweep that crosses faces is undone
    monkeypatch.setattr(untangling, "UNTANGLE_ROUNDS", 0)
    monkeypatch.setattr(untangling, "REDO", 0)
    mesh, regions = tc.interfaces_from_labels(voronoi(24, 30, 0))
    s = make_smoother(mesh, "volume-edge", regions=regions)
    s.run(8)
    passes = [h["target_passes"] for h in s.history]
    undone = [h["undone"] for h in s.history]
    assert any(undone) and passes[0] == 6
    for k in range(1, len(passes)):  # halved after each undone sweep, to 1 at least
        assert passes[k] == (max(1, passes[k - 1] // 2) if undone[k - 1] else passes[k - 1])
    assert min(passes) < 6
    v = tc.region_volumes(s.to_trimesh(), regions)
    before = tc.region_volumes(mesh, regions)
    assert max(abs(v[k] / before[k] - 1) for k in before) < 1e-11
    # a sweep undone with nothing put on hold ends the run only when its passes
    # cannot be halved any more
    t = make_smoother(mesh, "volume-edge", regions=regions)
    t.passes = 1  # as after a sweep of 2 passes, undone
    assert not t._stuck({"undone": True, "held": 0, "target_passes": 2})
    assert t._stuck({"undone": True, "held": 0, "target_passes": 1})
    assert not t._stuck({"undone": False, "target_passes": 1})


def test_without_undone_sweeps_the_targets_keep_their_passes():
    mesh, regions = tc.interfaces_from_labels(voronoi(16, 8, 1))
    s = make_smoother(mesh, "volume-edge", regions=regions, target_passes=4)
    s.run(4)
    assert not any(h["undone"] for h in s.history)
    assert [h["target_passes"] for h in s.history] == [4] * 4
    own = make_smoother(mesh, "volume-edge", regions=regions, target_passes=0).run(1)
    assert "target_passes" not in own.history[0]
