"""
Smoothing multi-region interface meshes: every region's volume exact, the outer box
kept, quadruple points fixed, triple lines straightened, no inverted faces.
"""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import samples
from trimesh_conserve.arrays import triangle_edges
from trimesh_conserve.regions import RegionGeometry
from trimesh_conserve.kernels import have_numba
from trimesh_conserve.kernels.tolerances import REF_SCALE
from trimesh_conserve.smoothers.regions import RegionEdgeSmoother

from _helpers import needs_numba, sheet_reference


def self_touching():
    """Region 1 touches itself across a voxel edge (two cubes sharing an edge)."""
    lab = np.zeros((6, 6, 4), dtype=int)
    lab[1:3, 1:3, :] = 1
    lab[3:5, 3:5, :] = 1
    lab[3:5, 1:3, :2] = 2
    return lab


CASES = {
    "potts-24": samples.potts_sample,
    "potts-small": lambda: tc.potts_grains((14, 12, 10), seeds=12, sweeps=10, seed=5),
    "potts-flat": lambda: tc.potts_grains((20, 18, 6), seeds=10, sweeps=10, seed=9),
    "t_junction": samples.t_junction,
    "checkerboard": samples.checkerboard,
    "ball": samples.label_ball,
    "self_touching": self_touching,
}


def face_normals(vertices, faces):
    v = np.asarray(vertices)
    return np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])


def triple_turning(g, P):
    """Mean turning angle (degrees) of the line vertices that have two line neighbours."""
    line = np.flatnonzero((g.rank == 2) & (g.line_nb[:, 1] >= 0))
    if len(line) == 0:
        return 0.0
    a = P[line] - P[g.line_nb[line, 0]]
    b = P[g.line_nb[line, 1]] - P[line]
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))).mean())


@pytest.mark.parametrize("method", ["volume-edge", "volume-node", "tsur"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_region_keeps_its_volume(case, method):
    lab = CASES[case]()
    mesh, regions = tc.interfaces_from_labels(lab)
    sweeps = 8
    s = tc.REGISTRY[(method, "regions")](mesh, regions=regions)
    g = s.geometry
    s.run(sweeps=sweeps)
    out = s.to_trimesh()
    before = tc.region_volumes(mesh, regions)
    after = tc.region_volumes(out, regions)
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    for k, v in before.items():
        assert v == pytest.approx(counts[k], rel=1e-14)
        assert abs(after[k] / v - 1) < 1e-12 * sweeps, (k, after[k], v)
    # the history's drift is the worst region's, by the sigma-sum
    assert s.history[-1]["drift"] < 1e-12 * sweeps
    # the outer box stays a box: box vertices stay in their planes
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    for a in range(3):
        on = np.isclose(mesh.vertices[:, a], lo[a]) | np.isclose(mesh.vertices[:, a], hi[a])
        assert np.array_equal(out.vertices[on, a], mesh.vertices[on, a])
    # box corners do not move; junctions (rank 3) move only in pairs with a line
    # neighbour (volume-edge's pairs of two classes)
    corner = g.box_axes.all(axis=1)
    assert corner.any()
    assert np.array_equal(out.vertices[corner], mesh.vertices[corner])
    stay = g.rank == 3
    if method == "volume-edge":
        stay &= ~np.isin(np.arange(g.n_points), g.edges[g.mixed_edges])
    assert np.array_equal(out.vertices[stay], mesh.vertices[stay])
    # no face turned against the input orientation of its sheet around it (the
    # corners' rings, as for single surfaces), and almost none against its voxel face
    ref = sheet_reference(mesh.vertices, mesh.faces, regions)
    n0 = face_normals(mesh.vertices, mesh.faces)
    n1 = face_normals(out.vertices, out.faces)
    assert (np.einsum("ij,ij->i", n0, ref) > 0).all()
    assert (np.einsum("ij,ij->i", n1, ref) > 0).all()
    assert (np.einsum("ij,ij->i", n0, n1) <= 0).mean() < 0.01


@pytest.mark.parametrize("case", ["potts-24", "potts-small", "ball"])
def test_interfaces_smooth_and_triple_lines_straighten(case):
    mesh, regions = tc.interfaces_from_labels(CASES[case]())
    s = RegionEdgeSmoother(mesh, regions=regions)
    g = s.geometry
    r0, t0 = g.roughness(), triple_turning(g, g.positions)
    s.run(sweeps=10)
    assert g.roughness() < 0.8 * r0
    if t0:
        assert triple_turning(g, g.positions) < t0
    moved = np.linalg.norm(g.positions - g._initial, axis=1) > 1e-9
    # triple lines (not the straight box edges, which have nothing to smooth)
    line = (g.rank == 2) & g.movable & (g.box_axes.sum(axis=1) < 2)
    if line.any():
        assert moved[line].mean() > 0.2


@pytest.mark.parametrize("method", ["volume-edge", "volume-node"])
def test_far_from_the_origin_is_the_same_result_translated(method):
    lab = samples.potts_sample()
    near = tc.interfaces_from_labels(lab)
    far = tc.interfaces_from_labels(lab, origin=(1e6, -1e6, 1e6))
    a = tc.smooth(near[0], method, regions=near[1], sweeps=5)
    b = tc.smooth(far[0], method, regions=far[1], sweeps=5)
    np.testing.assert_allclose(b.vertices - [1e6, -1e6, 1e6], a.vertices, rtol=0,
                               atol=1e-8)
    vb = tc.region_volumes(b, far[1])
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    assert max(abs(vb[k] / counts[k] - 1) for k in counts) < 1e-9


def test_backend_auto_is_numba_or_numpy():
    mesh, regions = tc.interfaces_from_labels(samples.t_junction(8))
    a = tc.smooth(mesh, regions=regions, sweeps=4, backend="numpy")
    b = tc.smooth(mesh, regions=regions, sweeps=4, backend="auto")
    np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=1e-12)


def test_classes_of_the_t_junction():
    g = RegionGeometry(*tc.interfaces_from_labels(samples.t_junction(12)))
    # two quadruple points where the T line meets the box, eight box corners; the
    # rest of the T line, the lines where slabs meet the box and the box edges: rank 2
    assert g.quadruple_points >= 2
    # 8 corners, 2 ends of the T line, and where the two interface planes meet box
    # edges: 4 (the y = 6 plane) + 2 (the x = 6 half plane)
    assert np.count_nonzero(g.rank == 3) == 8 + 2 + 4 + 2
    assert g.stuck == 0


def test_the_baselines_shrink_small_grains():
    lab = samples.potts_sample()
    mesh, regions = tc.interfaces_from_labels(lab)
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    for method in ("laplacian", "taubin"):
        out = tc.smooth(mesh, method, regions=regions, sweeps=10)
        after = tc.region_volumes(out, regions)
        change = {k: after[k] / counts[k] - 1 for k in counts}
        assert max(abs(c) for c in change.values()) > 1e-3
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
        assert np.allclose(out.vertices.min(axis=0), lo)
        assert np.allclose(out.vertices.max(axis=0), hi)
    ours = tc.region_volumes(tc.smooth(mesh, regions=regions, sweeps=10), regions)
    assert max(abs(ours[k] / counts[k] - 1) for k in counts) < 1e-11


def test_region_smoothing_errors():
    mesh, regions = tc.interfaces_from_labels(samples.t_junction(6))
    with pytest.raises(ValueError, match="shape"):
        tc.smooth(mesh, regions=regions[:-2])
    with pytest.raises(ValueError, match="smooths"):
        tc.smooth(mesh, "area-edge", regions=regions)
    path = trimesh.load_path(np.array([[0, 0], [1, 0], [1, 1], [0, 0]], float))
    with pytest.raises(ValueError, match="entity of the path"):
        tc.smooth(path, regions=regions)
    with pytest.raises(ValueError, match="takes no option"):
        tc.smooth(mesh, regions=regions, feature_angle=30)
    broken = trimesh.Trimesh(mesh.vertices[:-1], mesh.faces, process=False)
    with pytest.raises(ValueError, match="index vertices outside"):
        tc.smooth(broken, regions=regions)
    collapsed = mesh.faces.copy()
    collapsed[collapsed == collapsed[10, 1]] = collapsed[10, 0]  # an edge merged
    with pytest.raises(ValueError, match="repeat a vertex"):
        tc.smooth(trimesh.Trimesh(mesh.vertices, collapsed, process=False), regions=regions)


def test_the_channels_facies_volume():
    import os

    from _helpers import SHARED
    from trimesh_conserve.regions import label_counts, load_labels

    path = os.path.join(SHARED, "..", "labels", "channels_facies.npz")
    if not os.path.exists(path):
        pytest.skip("../shared/labels is absent")
    lab, spacing, _ = load_labels(path)
    mesh, regions = tc.interfaces_from_labels(lab, spacing=spacing)
    counts = label_counts(lab)
    vols = tc.region_volumes(mesh, regions)
    assert all(vols[k] == counts[k] * np.prod(spacing) for k in counts)
    # a crop with thin channels touching along edges and corners
    crop = lab[100:140, 100:140, 30:50]
    mesh, regions = tc.interfaces_from_labels(crop)
    s = RegionEdgeSmoother(mesh, regions=regions)
    s.run(sweeps=3)
    out = s.to_trimesh()
    before, after = tc.region_volumes(mesh, regions), tc.region_volumes(out, regions)
    assert max(abs(after[k] / before[k] - 1) for k in before) < 3e-12
    ref = sheet_reference(mesh.vertices, mesh.faces, regions)
    n0 = face_normals(mesh.vertices, mesh.faces)
    n1 = face_normals(out.vertices, out.faces)
    good = np.einsum("ij,ij->i", n0, ref) > 0
    assert good.mean() > 0.999
    assert (np.einsum("ij,ij->i", n1[good], ref[good]) > 0).all()
    assert (np.einsum("ij,ij->i", n0, n1) <= 0).mean() < 0.01
    # where the channels touch themselves, the split corners' copies move, and no
    # faces cross (the whole-mesh check, faces that share no vertex included)
    copies = s.geometry.copies
    assert copies.any()
    assert np.abs(out.vertices[copies] - mesh.vertices[copies]).max() > 0.01
    assert len(tc.checks.crossing_faces(out)) == 0


@pytest.mark.parametrize("method", ["volume-edge", "volume-node", "tsur"])
@pytest.mark.parametrize("case", ["t_junction", "ball", "potts-small", "potts-24"])
@needs_numba
def test_numba_and_numpy_agree(case, method):
    mesh, regions = tc.interfaces_from_labels(CASES[case]())
    cls = tc.REGISTRY[(method, "regions")]
    outs, counts = [], []
    for backend in ("numba", "numpy"):
        s = cls(mesh, regions=regions, backend=backend)
        s.run(sweeps=10)
        v = tc.region_volumes(s.to_trimesh(), regions)
        before = tc.region_volumes(mesh, regions)
        assert max(abs(v[k] / before[k] - 1) for k in before) < 1e-11
        outs.append(s.to_trimesh().vertices)
        counts.append([(h["rejected"], h["skipped"]) for h in s.history])
    # the compiled sweeps take the single-surface moves on the sheets (one
    # constraint), the numpy twin the general rows: the same moves and decisions
    assert s.geometry.sheet_edges.any() and s.geometry.sheet.any()
    np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-10)
    assert counts[0] == counts[1]


def test_sheet_slots_give_every_sheet_vertex_its_region_normal():
    """The turned slots of a sheet vertex sum to N_A (A its smaller region) and the
    wings of a sheet edge are the third corners of its two faces."""
    mesh, regions = tc.interfaces_from_labels(CASES["potts-24"]())
    g = RegionEdgeSmoother(mesh, regions=regions).geometry
    P, f = g.positions, g.faces
    owner = np.repeat(np.arange(g.n_points), np.diff(g.vf_offsets))
    v = P[owner]
    turned = np.cross(P[g.slot_next] - v, P[g.slot_prev] - v)
    lo = g.vr_labels[g.vr_offsets[:-1].clip(max=len(g.vr_labels) - 1)]
    A = np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]])
    sigma = np.where(g.ridx[g.vf_faces, 1] == lo[owner], 1.0, -1.0)
    for k in range(3):
        via_slots = np.bincount(owner, weights=turned[:, k], minlength=g.n_points)
        direct = np.bincount(owner, weights=sigma * A[g.vf_faces, k], minlength=g.n_points)
        np.testing.assert_allclose(via_slots[g.sheet], direct[g.sheet], rtol=0, atol=1e-9)
    faces = {tuple(sorted(t)) for t in f.tolist()}
    for e in np.flatnonzero(g.sheet_edges)[::7]:
        i, j = g.edges[e]
        for w in g.wings[e]:
            assert tuple(sorted((i, j, w))) in faces
        assert g.wings[e, 0] != g.wings[e, 1]
    assert g.sheet.sum() > 0.3 * g.movable.sum()  # all but the box and the lines


def test_history_has_the_worst_drift_and_region_volumes_on_request():
    mesh, regions = tc.interfaces_from_labels(samples.t_junction(8))
    s = RegionEdgeSmoother(mesh, regions=regions)
    s.run(sweeps=3, callback=lambda entry, sm: entry.update(regions=sm.region_volumes()))
    for h in s.history:
        assert {"drift", "max_move", "rejected", "skipped", "regions"} <= set(h)
        assert set(h["regions"]) == {0, 1, 2}
    assert s.history[-1]["regions"][0] == pytest.approx(256.0, rel=1e-14)


@pytest.mark.parametrize("method", ["volume-edge", "volume-node", "tsur"])
def test_edge_weights_with_regions(method):
    lab = CASES["potts-small"]()
    mesh, regions = tc.interfaces_from_labels(lab, spacing=(1.0, 0.5, 2.0))
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    outs = []
    for backend in ["numpy"] + (["numba"] if have_numba() else []):
        out = tc.smooth(mesh, method, regions=regions, weights="edge", sweeps=6,
                        backend=backend)
        after = tc.region_volumes(out, regions)
        assert max(abs(after[k] / counts[k] - 1) for k in counts) < 6e-12
        outs.append(out.vertices)
    if len(outs) == 2:
        np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-10)
    umbrella = tc.smooth(mesh, method, regions=regions, sweeps=6)
    assert not np.allclose(umbrella.vertices, outs[0])
    with pytest.raises(ValueError, match="weights"):
        tc.smooth(mesh, method, regions=regions, weights="cotangent")


@needs_numba
def test_coincident_vertices_twins_agree():
    """Exactly coincident vertices, found by the compiled hash table and by the
    numpy twin's sort alike: -0.0 is 0.0, a point one ulp away is not the same."""
    from trimesh_conserve.kernels import layer

    rng = np.random.default_rng(3)
    P = np.round(rng.random((20000, 3)) * 40) / 4  # many exact repeats on a grid
    P[:5] = [[0.0, 1.0, 2.0], [-0.0, 1.0, 2.0], [0.0, 1.0, np.nextafter(2.0, 3.0)],
             [7.0, 7.0, 7.0], [7.0, 7.0, 7.0]]
    expected = np.zeros(len(P), bool)
    _, inverse, counts = np.unique(P + 0.0, axis=0, return_inverse=True, return_counts=True)
    expected[counts[inverse.reshape(-1)] > 1] = True
    for backend in ("numba", "numpy"):
        out = np.zeros(len(P), bool)
        layer("rows", backend).coincident(P, out)
        np.testing.assert_array_equal(out, expected)
    assert expected[[0, 1, 3, 4]].all() and 0 < expected.sum() < len(P)


@needs_numba
@pytest.mark.parametrize("case", ["potts-24", "ball"])
def test_set_up_and_measure_twins_agree(case):
    """The compiled set-up tables and measures (kernels/rows_*) and their numpy twins."""
    from trimesh_conserve.kernels import layer

    mesh, regions = tc.interfaces_from_labels(CASES[case]())
    g = RegionGeometry(mesh, regions)
    built = [layer("tables", b).build_region_tables(g.faces, g.ridx, g.n_points, len(g.labels))
             for b in ("numba", "numpy")]
    for a, b in zip(*built):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(built[0][3], g.edges)
    np.testing.assert_array_equal(built[0][9], g.vr_labels)
    # the regions of every vertex, from its faces one by one
    for v in range(0, g.n_points, 97):
        star = g.ridx[g.vf_faces[g.vf_offsets[v]:g.vf_offsets[v + 1]]].ravel()
        np.testing.assert_array_equal(g.vr_labels[g.vr_offsets[v]:g.vr_offsets[v + 1]],
                                      np.unique(star[star != len(g.labels)]))
    nb, npy = layer("rows", "numba"), layer("rows", "numpy")
    refs = []
    crumpled = g.positions + np.random.default_rng(1).normal(size=g.positions.shape) * 0.3
    for P in (g.positions, crumpled):
        for k in (nb, npy):
            out = np.zeros((len(g.faces), 3), dtype=np.float32)
            k.sheet_references(P, g.faces, g.ridx, g.vf_offsets, g.vf_faces, out)
            refs.append(out)
    np.testing.assert_allclose(refs[0], refs[1], atol=1e-6)
    np.testing.assert_allclose(refs[2], refs[3], atol=1e-6)
    sign = np.where(g.slot_codes[:, 2] != 0, -REF_SCALE, REF_SCALE)[:, None]
    stored = np.rint(sign * refs[0][g.vf_faces]).astype(np.int16)
    np.testing.assert_array_equal(g.slot_ref, stored)
    for k in (nb, npy):  # the turned references of both twins, bit for bit
        out = np.zeros((len(g.vf_faces), 3), dtype=np.int16)
        k.turned_references(refs[0], g.vf_faces, g.slot_codes, out)
        np.testing.assert_array_equal(out, stored)
    np.testing.assert_allclose(g.face_references(), refs[0], rtol=0, atol=2e-5)
    assert not np.allclose(refs[0], refs[2], atol=1e-3)  # the positions are read
    # the closing checksums, on the regions and with one face's sides swapped
    _, he, _, _ = triangle_edges(g.faces, g.n_points)
    swapped = g.regions.copy()
    swapped[7] = swapped[7, ::-1]
    relabelled = g.regions.copy()  # a few faces given another region on one side
    relabelled[[3, 50, 51, 400], 0] = relabelled[[9, 9, 700, 1], 1]
    for r in (g.regions, swapped, relabelled):
        bad = [np.ones(len(g.edges), bool), np.ones(len(g.edges), bool)]
        for k, out in zip((nb, npy), bad):
            k.open_edges(g.faces, r, he, out)
        np.testing.assert_array_equal(bad[0], bad[1])
        if r is g.regions:
            assert not bad[0].any()
        elif r is swapped:
            assert bad[0].sum() == 3
        else:
            assert bad[0].sum() >= 6
    cones = []
    for k in (nb, npy):
        out = np.zeros(len(g.faces))
        k.face_cones(g.positions, g.faces, out)
        cones.append(out)
    np.testing.assert_allclose(cones[0], cones[1], rtol=0, atol=1e-9)
    tables = []
    nreg = np.diff(g.vr_offsets)
    candidate = (nreg >= 1) & g.movable
    _, halfedge_edge, _, _ = triangle_edges(g.faces, g.n_points)
    corner = np.argsort(g.faces.ravel(), kind="stable")
    for k in (nb, npy):
        turned = (np.zeros(len(g.vf_faces), np.int32), np.zeros(len(g.vf_faces), np.int32),
                  np.zeros((len(g.vf_faces), 3), np.uint8))
        k.turned_slots(g.faces, g.ridx, g.vf_offsets, g.vf_faces, corner, g.vr_offsets,
                       g.vr_labels, *turned)
        out = (np.zeros(g.n_points, bool), np.full((len(g.edges), 2), -1, np.int32))
        k.sheet_slots(g.vf_offsets, g.vf_faces, corner, candidate, halfedge_edge,
                      g.edges, *turned, *out)
        tables.append(turned + out)
    for a, b in zip(*tables):
        np.testing.assert_array_equal(a, b)
    assert tables[0][3].any()
    # every slot's codes name its turned front and back among its vertex's regions
    owner = np.repeat(np.arange(g.n_points), np.diff(g.vf_offsets))
    codes = tables[0][2].astype(np.int64)
    lo = g.vr_labels[g.vr_offsets[:-1].clip(max=len(g.vr_labels) - 1)][owner]
    flip = g.ridx[g.vf_faces, 1] != lo
    np.testing.assert_array_equal(codes[:, 2], flip)
    for side in range(2):
        lab = np.where(flip, g.ridx[g.vf_faces, 1 - side], g.ridx[g.vf_faces, side])
        real = lab != len(g.labels)
        assert np.all(codes[~real, side] == 255)
        at = g.vr_offsets[owner[real]] + codes[real, side]
        np.testing.assert_array_equal(g.vr_labels[at], lab[real])
    f0, f1, sign = g._sheet_pairs()
    P = g.positions + 0.1 * np.sin(7 * g.positions)
    assert nb.sheet_dihedral(P, g.faces, f0, f1, sign) == pytest.approx(
        npy.sheet_dihedral(P, g.faces, f0, f1, sign), rel=1e-12)


def test_pairs_of_two_classes_move_junctions_and_smooth_more(monkeypatch):
    """A line vertex pairs with its sheet neighbours and its junctions (a quadruple
    point and a line neighbour share the one common shift that keeps their four
    regions): the junctions move, every region stays exact, and the sheets end
    smoother than with line vertices paired only along their lines."""
    from trimesh_conserve.regions import geometry

    lab = tc.potts_grains((20, 18, 16), seeds=12, sweeps=10, seed=5)
    mesh, regions = tc.interfaces_from_labels(lab)
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    rough = {}
    for pairs in (False, True):
        monkeypatch.setattr(geometry, "MIXED_PAIRS", pairs)
        s = RegionEdgeSmoother(mesh, regions=regions).run(10)
        g = s.geometry
        junction = (g.rank == 3) & ~g.box_axes.all(axis=1)
        moved = np.linalg.norm(g.positions - g._initial, axis=1) > 1e-9
        assert junction.sum() > 20
        if pairs:
            assert moved[junction].mean() > 0.9
            kinds = g.rank[g.edges[g.mixed_edges]]
            assert ((kinds == 1) & (kinds == 2)[:, ::-1]).any()  # a sheet and a line
            assert ((kinds == 3) & (kinds == 2)[:, ::-1]).any()  # a junction and a line
        else:
            assert not moved[junction].any() and not g.mixed_edges.any()
        v = tc.region_volumes(s.to_trimesh(), regions)
        assert max(abs(v[k] / counts[k] - 1) for k in counts) < 1e-12 * 10
        rough[pairs] = g.roughness()
    assert rough[True] < 0.9 * rough[False], rough


@needs_numba
def test_guard_twins_agree_on_a_face_collapsed_to_round_off():
    """A face whose vertex lies on the line through its other corners (to round-off)
    reads as turned or not by the corner its area is taken from: both twins take it
    from the moving vertex's corner, so they decide alike (the numba guard from that
    vertex's turned slot)."""
    from trimesh_conserve.kernels import guard_numba, regions_numpy

    lab = np.ones((3, 3, 3), int)
    lab[1:] = 2
    g = RegionGeometry(*tc.interfaces_from_labels(lab))
    owner = np.repeat(np.arange(g.n_points), np.diff(g.vf_offsets))
    rng = np.random.default_rng(0)
    cases = 0
    for _ in range(20000):
        s = rng.integers(len(g.vf_faces))
        v, f = owner[s], g.vf_faces[s]
        a, b, c = g.faces[f]
        if v == a or not g.movable[v]:
            continue
        P = g.positions.copy()
        o0, o1 = [x for x in (a, b, c) if x != v]
        P[v] = P[o0] + rng.uniform(-1, 2) * (P[o1] - P[o0]) + rng.normal(size=3) * 1e-17
        ref = g.face_references()[f]
        at_a = np.cross(P[b] - P[a], P[c] - P[a]) @ ref
        at_v = np.cross(P[g.slot_next[s]] - P[v], P[g.slot_prev[s]] - P[v]) @ (
            -ref if g.slot_codes[s, 2] else ref)
        if (at_a > 0) == (at_v > 0):
            continue  # the corner does not matter here
        side = np.cross(ref, P[o1] - P[o0])
        for sign in (1.0, -1.0):  # a move across the line: it turns the face
            new = P[v] + 0.1 * sign * side / np.linalg.norm(side)
            X = np.array([new if x == v else P[x] for x in (a, b, c)])
            if np.cross(X[1] - X[0], X[2] - X[0]) @ ref < 0:
                break
        compiled = guard_numba._turns(P, g.vf_offsets, g.slot_next, g.slot_prev, g.slot_ref,
                                      v, v, *new, -1, 0.0, 0.0, 0.0, -1)
        plain = regions_numpy._turned(P, np.array([v]), [(np.array([v]), new[None])],
                                      g.vf_offsets, g.slot_next, g.slot_prev, g.slot_ref)[0]
        assert compiled == plain
        cases += 1
        if cases == 5:
            break
    assert cases >= 3
