import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import trimesh_conserve as tc
from reference import shoelace, surface_tables

from _helpers import needs_numba, open_hemisphere


def _meshes():
    box = trimesh.creation.box().subdivide()
    box.merge_vertices()
    return {
        "icosphere": trimesh.creation.icosphere(1),
        "box": box,
        "hemisphere": open_hemisphere(1),
        "torus": trimesh.creation.torus(major_radius=1, minor_radius=0.3,
                                        major_sections=8, minor_sections=6),
    }


def check_against_reference(faces, n, backend="auto"):
    t = tc.SurfaceTable(faces, n, backend=backend)
    ref = surface_tables(faces, n)
    # twins
    for h in range(3 * len(faces)):
        assert t.twin[h] == ref["twin"][h]
    # unique edges, sorted, and their wings
    assert [tuple(e) for e in t.edges] == sorted(tuple(e) for e in t.edges)
    assert sorted(tuple(map(int, e)) for e in t.edges) == ref["edges"]
    for e, (a, b) in enumerate(t.edges):
        assert tuple(t.edge_wings[e]) == ref["wings"][(a, b)]
        assert t.boundary_edges[e] == (-1 in ref["wings"][(a, b)])
        f0, f1 = t.edge_faces[e]
        for f, w in ((f0, t.edge_wings[e, 0]), (f1, t.edge_wings[e, 1])):
            if f >= 0:
                assert w in faces[f] and a in faces[f] and b in faces[f]
    # half-edge -> edge
    for h in range(3 * len(faces)):
        a, b = faces[h // 3, h % 3], faces[h // 3, (h % 3 + 1) % 3]
        assert tuple(t.edges[t.halfedge_edge[h]]) == (min(a, b), max(a, b))
    # CSR
    for i in range(n):
        slots = range(t.vf_offsets[i], t.vf_offsets[i + 1])
        got = sorted((int(t.vf_faces[s]), int(t.vf_next[s]), int(t.vf_prev[s])) for s in slots)
        assert got == sorted(ref["vf"][i])
        nb = t.vv_indices[t.vv_offsets[i]:t.vv_offsets[i + 1]]
        assert list(nb) == sorted(ref["vv"][i])
    assert set(np.flatnonzero(t.boundary_vertices)) == ref["boundary"]
    return t


@pytest.mark.parametrize("name", list(_meshes()))
@pytest.mark.parametrize("method", ["numpy", "auto"])
def test_surface_table_matches_loop_reference(name, method):
    m = _meshes()[name]
    t = check_against_reference(np.asarray(m.faces), len(m.vertices), method)
    assert t.is_closed == (name != "hemisphere")
    for a in (t.twin, t.edges, t.vv_indices, t.vf_offsets, t.edge_wings):
        assert not a.flags.writeable
        assert a.dtype == np.int32


@settings(max_examples=25, deadline=None)
@given(st.lists(st.booleans(), min_size=80, max_size=80), st.integers(0, 3))
def test_surface_table_on_random_open_patches(keep, roll):
    m = trimesh.creation.icosphere(1)
    mask = np.array(keep)
    if not mask.any():
        mask[0] = True
    faces = np.roll(m.faces[mask], roll, axis=1)
    check_against_reference(faces, len(m.vertices), "numpy")
    check_against_reference(faces, len(m.vertices), "auto")


def test_area_vector_identity():
    # A_i from faces equals twice the sum of incident face area vectors
    m = open_hemisphere(2)
    t = tc.SurfaceTable(m.faces, len(m.vertices))
    v = m.vertices
    A = np.zeros_like(v)
    rows = np.repeat(np.arange(len(v)), np.diff(t.vf_offsets))
    np.add.at(A, rows, np.cross(v[t.vf_next] - v[rows], v[t.vf_prev] - v[rows]))
    face_area_vec = 0.5 * np.cross(v[m.faces[:, 1]] - v[m.faces[:, 0]],
                                   v[m.faces[:, 2]] - v[m.faces[:, 0]])
    B = np.zeros_like(v)
    for k in range(3):
        np.add.at(B, m.faces[:, k], face_area_vec)
    np.testing.assert_allclose(A, 2 * B, atol=1e-14)


def test_creases_on_a_box():
    box = trimesh.creation.box().subdivide().subdivide()
    box.merge_vertices()
    t = tc.SurfaceTable(box.faces, len(box.vertices))
    crease = t.crease_edges(box.vertices, 30.0)
    count = t.crease_vertices(crease)
    # 12 cube edges, each split into 4 segments
    assert crease.sum() == 12 * 4
    corners = np.flatnonzero(count == 3)
    assert len(corners) == 8
    np.testing.assert_allclose(np.abs(box.vertices[corners]), 0.5)
    v, nb = t.crease_neighbors(crease)
    assert len(v) == 12 * 3
    # both crease neighbours are along the same axis line
    d0 = box.vertices[nb[:, 0]] - box.vertices[v]
    d1 = box.vertices[nb[:, 1]] - box.vertices[v]
    np.testing.assert_allclose(np.cross(d0, d1), 0.0, atol=1e-12)
    angles = t.dihedral_angles(box.vertices)
    np.testing.assert_allclose(angles[crease], 90.0)
    np.testing.assert_allclose(angles[~crease], 0.0, atol=1e-6)


def test_table_errors():
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ValueError, match="no faces"):
        tc.SurfaceTable(np.zeros((0, 3), int), 3)
    with pytest.raises(ValueError, match="must lie in"):
        tc.SurfaceTable(faces, 3)
    with pytest.raises(ValueError, match="must lie in"):
        tc.SurfaceTable(-faces, 4)
    with pytest.raises(ValueError, match="repeat a vertex"):
        tc.SurfaceTable(np.array([[0, 1, 1]]), 3)
    with pytest.raises(ValueError, match="shape"):
        tc.SurfaceTable(np.array([0, 1, 2]), 3)
    with pytest.raises(ValueError, match="more than two faces"):
        tc.SurfaceTable(np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]), 5)
    with pytest.raises(ValueError, match="fix_normals"):
        tc.SurfaceTable(np.array([[0, 1, 2], [0, 1, 3]]), 4)


def test_curve_table():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    hole = sq[::-1] * 0.5 + 0.25
    line = np.array([[3, 0], [4, 1], [5, 0]], float)
    pts = np.vstack((sq, hole, line))
    c = tc.CurveTable(pts, [0, 4, 8, 11], [True, True, False])
    assert list(c.prev[:4]) == [3, 0, 1, 2]
    assert list(c.next[:4]) == [1, 2, 3, 0]
    assert list(c.prev[8:]) == [-1, 8, 9]
    assert list(c.next[8:]) == [9, 10, -1]
    assert list(np.flatnonzero(c.endpoints)) == [8, 10]
    areas = c.signed_areas()
    np.testing.assert_allclose(areas, [shoelace(sq), shoelace(hole), shoelace(line)])
    np.testing.assert_allclose(areas[:2], [1.0, -0.25])
    off, idx = c.neighbors_csr()
    assert list(idx[off[8]:off[9]]) == [9]
    assert sorted(idx[off[0]:off[1]]) == [1, 3]


def test_curve_table_errors():
    with pytest.raises(ValueError, match="NaN"):
        tc.CurveTable([[0, 0], [1, np.nan], [1, 1]], [0, 3], [True])
    with pytest.raises(ValueError, match="too few points"):
        tc.CurveTable([[0, 0], [1, 0]], [0, 2], [True])
    with pytest.raises(ValueError, match="offsets"):
        tc.CurveTable([[0, 0], [1, 0], [1, 1]], [0, 2], [True])
    with pytest.raises(ValueError, match="shape"):
        tc.CurveTable(np.zeros((3, 4)), [0, 3], [True])


ARRAYS = ("faces", "twin", "halfedge_edge", "edges", "edge_wings", "edge_faces",
          "boundary_edges", "boundary_vertices", "nonmanifold_edges", "nonmanifold_vertices",
          "vf_offsets", "vf_faces", "vf_next", "vf_prev", "vv_offsets", "vv_indices")


@needs_numba
def test_compiled_and_numpy_tables_are_identical():
    bowtie = trimesh.Trimesh(
        np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float),
        np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]), process=False)
    # an edge run twice in one direction beside an edge with three faces: with "pin"
    # both backends accept it (whatever comes first in edge order) and hold it
    folded = trimesh.Trimesh(
        np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [2, 2, 2]], float),
        np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 5], [2, 1, 5]]),  # 2-1: twice
        process=False)
    misoriented = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 4], [2, 0, 4], [1, 3, 4],
                            [3, 0, 4]])
    cases = ([(m, "raise") for m in _meshes().values()] + [(bowtie, "pin"), (folded, "pin")]
             + [(trimesh.Trimesh(np.eye(5, 3), misoriented, process=False), "pin")])
    for mesh, mode in cases:
        a = tc.SurfaceTable(mesh.faces, len(mesh.vertices), non_manifold=mode, backend="numba")
        b = tc.SurfaceTable(mesh.faces, len(mesh.vertices), non_manifold=mode, backend="numpy")
        for name in ARRAYS:
            x, y = getattr(a, name), getattr(b, name)
            assert x.dtype == y.dtype and np.array_equal(x, y), name
    with pytest.raises(ValueError, match="non-manifold"):
        tc.SurfaceTable(bowtie.faces, 5, backend="numba")
    with pytest.raises(ValueError, match="fix_normals"):
        tc.SurfaceTable(np.array([[0, 1, 2], [0, 1, 3]]), 4, backend="numba")


@needs_numba
@pytest.mark.parametrize("dtype", [np.int32, np.int64])
def test_compiled_and_numpy_region_tables_are_identical(dtype):
    # random face soups (any number of faces at an edge, unreferenced vertices) with
    # two different label indices per face, index L being `outside`
    from trimesh_conserve.kernels import layer

    rng = np.random.default_rng(0)
    twins = [layer("tables", b).build_region_tables for b in ("numba", "numpy")]
    cases = [(np.zeros((0, 3), dtype), np.zeros((0, 2), np.int32), 5, 2)]
    for _ in range(40):
        n, m, L = int(rng.integers(3, 30)), int(rng.integers(1, 40)), int(rng.integers(1, 5))
        faces = np.array([rng.choice(n, 3, replace=False) for _ in range(m)], dtype=dtype)
        ridx = np.array([rng.choice(L + 1, 2, replace=False) for _ in range(m)], np.int32)
        cases.append((faces, ridx, n, L))
    for faces, ridx, n, L in cases:
        built = [twin(faces, ridx, n, L) for twin in twins]
        for a, b in zip(*built):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
        vr_off, vr_lab = built[0][8], built[0][9]
        for v in range(n):  # every vertex's real regions, from its faces
            mine = ridx[(faces == v).any(axis=1)].ravel()
            np.testing.assert_array_equal(vr_lab[vr_off[v]:vr_off[v + 1]],
                                          np.unique(mine[mine != L]))


def _loop_edge_classes(edges, movable, rank, line_nb, line_edge, free3, pinned, mixed_pairs):
    """The region pair classes edge by edge, as RegionGeometry documents them."""
    beside = pinned.copy()
    for a, b in edges:
        beside[a] |= pinned[b]
        beside[b] |= pinned[a]
    out = np.zeros((4, len(edges)), dtype=np.int64)
    for e, (a, b) in enumerate(edges):
        both = movable[a] and movable[b]
        along = b in line_nb[a] and a in line_nb[b]
        out[0, e] = both and rank[a] == rank[b] == 1 and not line_edge[e]
        out[1, e] = both and rank[a] == rank[b] == 2 and line_edge[e] and along
        junction = ((free3[a] and movable[b] and rank[b] == 2 and a in line_nb[b])
                    or (free3[b] and movable[a] and rank[a] == 2 and b in line_nb[a]))
        line_sheet = both and not line_edge[e] and {rank[a], rank[b]} == {1, 2}
        out[2, e] = (mixed_pairs and not beside[a] and not beside[b]
                     and ((line_edge[e] and junction) or line_sheet))
        out[3, e] = 2 if out[2, e] else out[1, e]
    return out


@pytest.mark.parametrize("backend", [pytest.param("numba", marks=needs_numba), "numpy"])
@pytest.mark.parametrize("mixed_pairs", [True, False])
def test_edge_classes_against_a_loop(backend, mixed_pairs):
    """The pair classes of the region sweeps from either twin, on random edges with
    every class present (line neighbours drawn from the edges themselves, pinned
    vertices beside some pairs), against a plain loop."""
    from trimesh_conserve.kernels import layer

    rng = np.random.default_rng(7)
    n = 300
    edges = np.unique(np.sort(rng.integers(0, n, (1500, 2)), axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]].astype(np.int32)
    rank = rng.integers(1, 4, n).astype(np.int8)
    movable = (rank < 3) & (rng.random(n) < 0.9)
    line_edge = rng.random(len(edges)) < 0.4
    line_nb = np.full((n, 2), -1, dtype=np.int32)
    for a, b in edges[line_edge]:
        for v, w in ((a, b), (b, a)):
            free = np.flatnonzero(line_nb[v] < 0)
            if len(free):
                line_nb[v, free[0]] = w
    free3 = (rank == 3) & (rng.random(n) < 0.7)
    pinned = rng.random(n) < 0.03
    vv = [[] for _ in range(n)]
    for a, b in edges:
        vv[a].append(b)
        vv[b].append(a)
    vv_off = np.concatenate(([0], np.cumsum([len(x) for x in vv]))).astype(np.int64)
    vv_idx = np.array([w for x in vv for w in sorted(x)], dtype=np.int32)
    got = layer("tables", backend).edge_classes(edges, movable, rank, line_nb, line_edge, free3,
                                                pinned, vv_off, vv_idx, mixed_pairs)
    want = _loop_edge_classes(edges, movable, rank, line_nb, line_edge, free3, pinned,
                              mixed_pairs)
    assert [x.dtype for x in got] == [np.bool_, np.bool_, np.bool_, np.int8]
    for k in range(4):
        np.testing.assert_array_equal(got[k].astype(np.int64), want[k])
    assert want[0].any() and want[1].any() and (want[2].any() or not mixed_pairs)


@pytest.mark.parametrize("backend", [pytest.param("numba", marks=needs_numba), "numpy"])
def test_box_planes_against_a_loop(backend):
    """The outer box plane of every box face (the largest component of its area
    vector, the first of equal ones) marked at its corners, from either twin,
    against a plain loop; axis-aligned faces with equal components included."""
    from trimesh_conserve.kernels import layer

    rng = np.random.default_rng(3)
    P = np.round(rng.random((200, 3)) * 4) / 2  # a coarse grid: many equal components
    faces = rng.integers(0, 200, (600, 3)).astype(np.int32)
    on_box = rng.random(600) < 0.5
    want = np.zeros((200, 3), dtype=bool)
    for f in np.flatnonzero(on_box):
        a, b, c = P[faces[f]]
        area = np.abs(np.cross(b - a, c - a))
        axis = int(np.flatnonzero(area == area.max())[0])
        want[faces[f], axis] = True
    got = np.zeros((200, 3), dtype=bool)
    layer("tables", backend).box_planes(P, faces, on_box, got)
    np.testing.assert_array_equal(got, want)
