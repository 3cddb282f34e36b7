"""
The surface guard's step budgets: the bound they rest on, the decisions they give
(the same as checking every move exactly) and when they are taken again; and the
faces the region guard checks for a pair move.
"""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.api import make_smoother
from trimesh_conserve.kernels import get_backend, have_numba, regions_numpy
from trimesh_conserve.kernels.tolerances import TINY
from trimesh_conserve.regions import RegionGeometry
from trimesh_conserve.samples import noisy_box

from _helpers import needs_numba, noisy_sphere, open_hemisphere

BACKENDS = ["numpy"] + (["numba"] if have_numba() else [])
METHODS = ["volume-node", "volume-edge", "tsur", "bilateral"]


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _normals(P, faces):
    return np.cross(P[faces[:, 1]] - P[faces[:, 0]], P[faces[:, 2]] - P[faces[:, 0]])


def _moves_inside(rho, rng):
    """Random moves of every vertex to between half and all of its budget radius."""
    d = rng.normal(size=(len(rho), 3))
    return d * (0.999 * rho * rng.uniform(0.5, 1.0, len(rho)) / np.linalg.norm(d, axis=1))[:, None]


def _worst_normals(P, f, ref, rho):
    """The normals of the faces after the worst moves for each: every corner at the
    edge of its budget, against the gradient of o . r
    (d_a x (b - c) + d_b x (c - a) + d_c x (a - b))."""
    a, b, c = P[f[:, 0]], P[f[:, 1]], P[f[:, 2]]
    moved = []
    for k, g in enumerate((np.cross(b - c, ref), np.cross(c - a, ref), np.cross(a - b, ref))):
        unit = g / np.maximum(np.linalg.norm(g, axis=1), 1e-300)[:, None]
        moved.append(P[f[:, k]] - 0.999 * rho[f[:, k], None] * unit)
    return np.cross(moved[1] - moved[0], moved[2] - moved[0])


def _budgets(mesh, backend):
    s = make_smoother(mesh, "volume-edge", backend=backend)
    t = s.geometry.table
    P = s.geometry.positions.copy()
    G = np.zeros((len(P), 4))
    s.kernels.guard_budgets(P, t.faces, s.face_ref, t.vf_offsets, t.vf_faces, G)
    return s, P, t.faces, s.face_ref.astype(np.float64), G


def _meshes():
    return {"noisy sphere": noisy_sphere(3, 0.5, seed=3),
            "noisy box": noisy_box(),
            "open hemisphere": open_hemisphere(3, 0.3)}


def _union_verdict(faces, P, X, i, j, star, turned):
    """A loop over the faces of both ends' stars (``star``: (face, reference) pairs)
    from positions P to X: (any face ``turned(old, new, ref)``, only wings of the
    edge (i, j) so)."""
    wing = other = False
    for f, ref in star:
        a, b, c = faces[f]
        old = np.cross(P[b] - P[a], P[c] - P[a])
        now = np.cross(X[b] - X[a], X[c] - X[a])
        if turned(old, now, ref):
            if i in (a, b, c) and j in (a, b, c):
                wing = True
            else:
                other = True
    return wing or other, wing and not other


@pytest.mark.parametrize("name", ["noisy sphere", "noisy box", "open hemisphere"])
def test_budgets_agree_between_backends(name):
    mesh = _meshes()[name]
    G = [_budgets(mesh, b)[4] for b in BACKENDS]
    for other in G[1:]:
        np.testing.assert_array_equal(other[:, :3], G[0][:, :3])
        finite = np.isfinite(G[0][:, 3])
        np.testing.assert_array_equal(np.isfinite(other[:, 3]), finite)
        np.testing.assert_allclose(other[finite, 3], G[0][finite, 3], rtol=1e-12)


@pytest.mark.parametrize("name", ["noisy sphere", "noisy box", "open hemisphere"])
def test_no_face_turns_while_every_vertex_stays_in_its_budget(name):
    s, P, f, ref, G = _budgets(_meshes()[name], "auto")
    rho = np.sqrt(G[:, 3])
    rho = np.where(np.isfinite(rho), rho, 0.0)  # a vertex of folded faces only: keep it
    o = _normals(P, f)
    good = _dot(o, ref) > 0
    # the corners of folded faces have none (at this noise, 17 % of the faces)
    assert good.mean() > 0.8 and (rho > 0).mean() > 0.3
    rng = np.random.default_rng(1)
    previous = o
    for _ in range(30):  # random moves to the edge of every budget at once
        new = _normals(P + _moves_inside(rho, rng), f)
        assert np.all(_dot(new, ref)[good] > 0)
        assert np.all(_dot(new, o)[good] > 0)
        assert np.all(_dot(new, previous)[good] > 0)  # between two such positions too
        previous = new
    worst = _worst_normals(P, f, ref, rho)  # the worst moves for each face
    assert np.all(_dot(worst, ref)[good] > 0)
    assert np.all(_dot(worst, o)[good] > 0)
    # and the bound is not loose by orders of magnitude: the worst case uses a good
    # part of the margin somewhere
    assert np.min((_dot(worst, ref) / _dot(o, ref))[good]) < 0.7


@pytest.mark.parametrize("seed", [2, 3])
def test_a_folded_face_gives_its_corners_no_budget(seed):
    # without a budget every move of a corner is checked exactly: an unchecked move
    # could unfold the face and a second fold it back, which the exact check refuses
    for backend in BACKENDS:
        s, P, f, ref, G = _budgets(noisy_sphere(3, 0.5, seed=seed), backend)
        folded = _dot(_normals(P, f), ref) <= 0
        assert folded.any()
        assert np.all(G[f[folded].ravel(), 3] == 0)
        assert np.all(G[np.setdiff1d(np.arange(len(P)), f[folded]), 3] > 0)


@needs_numba
def test_the_twins_decide_alike_from_the_same_positions():
    # each sweep from the numba run's positions: on this sphere the budgets once gave a
    # folded face none of its checks, and the compiled sweep took a move (sweep 6) that
    # folded it back, which the numpy twin refused
    runs = [make_smoother(noisy_sphere(3, 0.5, seed=2), "bilateral", backend=b)
            for b in ("numpy", "numba")]
    for _ in range(7):
        runs[0].geometry.positions[...] = runs[1].geometry.positions
        h = [r.sweep() for r in runs]
        assert h[0]["rejected"] == h[1]["rejected"]
        np.testing.assert_allclose(runs[1].geometry.positions, runs[0].geometry.positions,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
@needs_numba
def test_budgets_give_the_decisions_of_the_exact_check(method):
    mesh = noisy_sphere(3, 0.5, seed=3)
    runs = [make_smoother(mesh, method, backend=b) for b in ("numpy", "numba")]
    for _ in range(6):
        h = [r.sweep() for r in runs]
        assert h[0]["rejected"] == h[1]["rejected"]
        np.testing.assert_allclose(runs[1].geometry.positions, runs[0].geometry.positions,
                                   rtol=0, atol=1e-12)
    assert sum(x["rejected"] for x in runs[1].history) > 0  # the guard had work to do


@pytest.mark.parametrize("backend", BACKENDS)
def test_fingerprint_sees_any_change(backend):
    k = get_backend(backend)
    P = np.random.default_rng(0).normal(size=(500, 3))
    G = np.full((500, 4), -1.0)
    G[::7, 3] = 1.0
    mark, spent = k.guard_state(P, G)
    assert spent == 500 - len(range(0, 500, 7))
    assert k.guard_state(P.copy(), G)[0] == mark
    for i, c in [(0, 0), (17, 1), (499, 2)]:
        Q = P.copy()
        Q[i, c] = np.nextafter(Q[i, c], np.inf)  # one bit
        assert k.guard_state(Q, G)[0] != mark
    Q = P.copy()
    Q[[3, 4]] = Q[[4, 3]]  # a swap keeps the sum of the coordinates
    assert k.guard_state(Q, G)[0] != mark
    if have_numba() and backend == "numba":
        assert get_backend("numpy").guard_state(P, G) == (mark, spent)


def test_budgets_are_taken_again_when_the_positions_change_outside(monkeypatch):
    s = make_smoother(noisy_sphere(3, 0.3, seed=2), "volume-edge")
    calls = []
    take = s.kernels.guard_budgets

    def counted(*args):
        calls.append(1)
        return take(*args)

    monkeypatch.setattr(s.kernels, "guard_budgets", counted)
    s.run(12)
    assert 1 <= len(calls) < 12  # taken when many are spent, not before every sweep
    n = len(calls)
    s.sweep()
    s.sweep()
    steady = len(calls) - n
    # a move from outside (a user, an undone sweep): the next sweep takes them again
    s.geometry.positions[5] += 0.3 * s.geometry.mean_edge_length
    before = len(calls)
    s.sweep()
    assert len(calls) == before + 1, (steady, calls)


def test_an_outside_move_that_leaves_a_face_near_flipping_is_still_guarded():
    # after some sweeps the budgets are valid; then a vertex is pushed almost onto its
    # neighbours' plane from outside. The next sweeps must still invert no face.
    mesh = noisy_sphere(3, 0.2, seed=4)
    s = make_smoother(mesh, "volume-edge")
    s.run(5)
    P = s.geometry.positions
    f = s.geometry.table.faces
    ref = s.face_ref
    i = 40
    centre = P.mean(axis=0)
    P[i] = centre + (P[i] - centre) * 0.93  # pushed in along the radius
    good = _dot(_normals(P, f), ref) > 0
    for _ in range(5):
        s.sweep()
        assert not np.any(good & (_dot(_normals(s.geometry.positions, f), ref) <= 0))


def test_monotone_undo_keeps_the_guard_valid():
    # an undone sweep restores positions behind the budgets' back
    mesh = noisy_sphere(3, 0.5, seed=3)
    s = make_smoother(mesh, "bilateral", monotone=True)
    f = s.geometry.table.faces
    ref = s.face_ref
    good = _dot(_normals(s.geometry.positions, f), ref) > 0
    s.run(15)
    assert not np.any(good & (_dot(_normals(s.geometry.positions, f), ref) <= 0))
    assert abs(trimesh.Trimesh(s.geometry.positions, f, process=False).volume
               / trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).volume - 1) < 1e-11


@pytest.mark.parametrize("method", METHODS)
@needs_numba
def test_a_vertex_outside_its_budget_has_spent_its_faces(method):
    # the invariant the unchecked moves rest on, after every compiled kernel: a vertex
    # that has left its budget has spent it, and so has every one of its neighbours
    s = make_smoother(noisy_sphere(3, 0.5, seed=3), method, backend="numba")
    t = s.geometry.table
    nb = np.repeat(np.arange(t.n_vertices), np.diff(t.vv_offsets))
    for sweep in range(8):
        s.sweep()
        G, P = s._G, s.geometry.positions
        # the budgets as taken (spending zeroes them): they depend on the anchors only
        G0 = np.zeros_like(G)
        s.kernels.guard_budgets(np.ascontiguousarray(G[:, :3]), t.faces, s.face_ref,
                                t.vf_offsets, t.vf_faces, G0)
        d2 = np.sum((P - G[:, :3]) ** 2, axis=1)
        outside = (d2 >= G0[:, 3]) & (d2 > 0)  # moved out of its budget as taken
        held = G0[:, 3] > 0  # a zero budget is never marked: every move spends it
        assert np.all(G[outside & held, 3] < 0)  # spent
        assert np.all(G[t.vv_indices[outside[nb]], 3][held[t.vv_indices[outside[nb]]]] < 0)
        spent = G[:, 3] < 0  # a spent budget keeps its value, as -b
        np.testing.assert_array_equal(-G[spent, 3], G0[spent, 3])
        assert np.all((G[:, 3] == G0[:, 3]) | spent)
        if sweep == 0:
            assert outside.sum() > 0.5 * t.n_vertices  # the first sweep leaves most


def test_compiled_cache_is_dropped_when_a_helper_module_changes(tmp_path):
    # numba checks only the file of the cached function; the sweeps inline helpers
    # from other modules, so a changed helper must drop every cached kernel
    from trimesh_conserve.kernels import _refresh_compiled_cache

    (tmp_path / "guard_numba.py").write_text("x = 1\n")
    (tmp_path / "surface_numba.py").write_text("y = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def cached():
        for name in ("surface_numba.sweep-1.py311.nbi", "surface_numba.sweep-1.py311.1.nbc"):
            (cache / name).write_text("compiled")

    cached()
    _refresh_compiled_cache(str(tmp_path))  # first sight: no digest yet
    assert not list(cache.glob("*.nb*"))
    cached()
    _refresh_compiled_cache(str(tmp_path))  # nothing changed: kept
    assert len(list(cache.glob("*.nb*"))) == 2
    (tmp_path / "guard_numba.py").write_text("x = 2\n")  # a helper changed
    _refresh_compiled_cache(str(tmp_path))
    assert not list(cache.glob("*.nb*"))
    assert (cache / "kernels.digest").exists()


@pytest.mark.parametrize("backend", BACKENDS)
def test_region_budgets_keep_every_face_past_the_exact_check(backend):
    # the region sweeps take larger budgets (factor 0.75): inside them o . r must stay
    # above TINY |o| for every face whose corners have a budget (the exact check
    # refuses the rest), between any two positions inside them and in the worst case
    import trimesh_conserve as tc
    from trimesh_conserve.kernels.tolerances import TINY
    from trimesh_conserve.smoothers.regions import _FLOOR, BUDGET

    labels = np.random.default_rng(4).integers(1, 4, (7, 7, 7))
    mesh, regions = tc.interfaces_from_labels(labels)
    s = make_smoother(mesh, "volume-edge", regions=regions, backend=backend)
    s.run(2)  # off the voxel planes
    g = s.geometry
    P = g.positions.copy()
    G = np.zeros((len(P), 4))
    s.kernels.slot_budgets(P, g.vf_offsets, g.slot_next, g.slot_prev, g.slot_ref, G, _FLOOR,
                           BUDGET)
    f, ref = g.faces, g.face_references()
    rho = np.sqrt(np.where(np.isfinite(G[:, 3]), G[:, 3], 0.0))
    held = (rho[f] > 0).all(axis=1)  # faces whose corners all move unchecked
    assert held.mean() > 0.5
    rng = np.random.default_rng(2)
    previous = _normals(P, f)
    for _ in range(30):
        new = _normals(P + _moves_inside(rho, rng), f)
        norm = np.linalg.norm(previous, axis=1)
        assert np.all(_dot(new, ref)[held] > TINY * norm[held])
        previous = new
    worst = _worst_normals(P, f, ref, rho)
    o = _normals(P, f)
    assert np.all(_dot(worst, ref)[held] > 0.087 * _dot(o, ref)[held])  # the bound


@needs_numba
def test_region_pair_guard_checks_the_union_of_both_stars():
    """The region guard of a pair move checks the faces of the two ends' stars, the
    edge's wings once (around the first end): with no budget to skip on, it refuses
    exactly the moves after which a face of either star, well turned before, is
    turned past its reference (a loop over the union), also the moves that turn a
    wing only; the numpy twin decides alike."""
    from trimesh_conserve.kernels import guard_numba  # needs numba: here, not at the top

    lab = np.ones((4, 4, 4), int)
    lab[2:] = 2
    lab[:, 2:, 2:] = 3
    g = RegionGeometry(*tc.interfaces_from_labels(lab))
    rng = np.random.default_rng(3)
    edges = g.edges[g.interface_edges | g.triple_edges]
    refused = wing_only = 0
    refs = g.face_references()
    for _ in range(400):
        i, j = edges[rng.integers(len(edges))]
        P = g.positions.copy()
        new_i = P[i] + rng.normal(size=3) * rng.choice([0.05, 0.4, 1.0])
        new_j = P[j] + rng.normal(size=3) * rng.choice([0.05, 0.4, 1.0])
        X = P.copy()
        X[i], X[j] = new_i, new_j
        star = np.unique(g.vf_faces[np.r_[g.vf_offsets[i]:g.vf_offsets[i + 1],
                                          g.vf_offsets[j]:g.vf_offsets[j + 1]]])
        bad, only_wings = _union_verdict(
            g.faces, P, X, i, j, [(f, refs[f]) for f in star],
            lambda old, now, r: old @ r > 0 and now @ r <= TINY * np.linalg.norm(old))
        G = np.zeros((g.n_points, 4))  # no budgets: every move checked exactly
        allowed = guard_numba._allowed(P, G, g.vf_offsets, g.slot_next, g.slot_prev,
                                       g.slot_ref, g.vv_offsets, g.vv_indices, i, *new_i, j,
                                       *new_j)
        mv = [(np.array([i]), new_i[None]), (np.array([j]), new_j[None])]
        plain = (regions_numpy._turned(P, np.array([i]), mv, g.vf_offsets, g.slot_next,
                                       g.slot_prev, g.slot_ref)
                 | regions_numpy._turned(P, np.array([j]), mv, g.vf_offsets, g.slot_next,
                                         g.slot_prev, g.slot_ref, np.array([i])))[0]
        assert allowed == (not bad)
        assert plain == bad
        refused += bad
        wing_only += only_wings
    assert 40 < refused < 360
    assert wing_only >= 3


@needs_numba
def test_surface_pair_guard_checks_the_union_of_both_stars():
    """The surface guard of a pair move checks every face of the two ends' stars, the
    edge's wings once (around the first end): with no budget to skip on, it refuses
    exactly the moves after which a face of either star, well oriented before, flips
    or collapses (a loop over the union), also the moves that flip a wing only; the
    numpy twin decides alike."""
    from trimesh_conserve.kernels import guard_numba, guard_numpy  # numba: not at the top

    s = make_smoother(noisy_sphere(2, 0.2, seed=5), "volume-edge")
    t, ref = s.geometry.table, s.vf_ref
    P = s.geometry.positions.copy()
    G = np.zeros((len(P), 4))  # no budgets: every move checked exactly
    rng = np.random.default_rng(7)
    refused = wing_only = 0
    for _ in range(400):
        i, j = t.edges[rng.integers(len(t.edges))]
        new_i = P[i] + rng.normal(size=3) * rng.choice([0.02, 0.1, 0.3])
        new_j = P[j] + rng.normal(size=3) * rng.choice([0.02, 0.1, 0.3])
        X = P.copy()
        X[i], X[j] = new_i, new_j
        slots = np.r_[t.vf_offsets[i]:t.vf_offsets[i + 1], t.vf_offsets[j]:t.vf_offsets[j + 1]]
        star = zip(*np.unique(t.vf_faces[slots], return_index=True))
        bad, only_wings = _union_verdict(
            t.faces, P, X, i, j, [(f, ref[slots[k]].astype(np.float64)) for f, k in star],
            lambda old, now, r: old @ r > 0 and (now @ old <= 0 or now @ r <= 0))
        allowed = guard_numba._pair_allowed(P, G, i, j, *new_i, *new_j, True, t.vf_offsets,
                                            t.vf_next, t.vf_prev, ref)
        ii, jj = np.array([i]), np.array([j])
        plain = (guard_numpy._faces_flip(P, ii, new_i[None], jj, new_j[None], t.vf_offsets,
                                         t.vf_next, t.vf_prev, ref)
                 | guard_numpy._faces_flip(P, jj, new_j[None], ii, new_i[None], t.vf_offsets,
                                           t.vf_next, t.vf_prev, ref, True))[0]
        assert allowed == (not bad)
        assert plain == bad
        refused += bad
        wing_only += only_wings
    assert 40 < refused < 360
    assert wing_only >= 3


@needs_numba
def test_region_slot_budgets_agree_between_backends():
    """The region budgets (``slot_budgets``) of both twins, bit for bit, on the
    extracted staircase and after sweeps (the numpy sweeps do not read them, so
    only this compares them)."""
    import trimesh_conserve as tc
    from trimesh_conserve.kernels import layer
    from trimesh_conserve.smoothers.regions import _FLOOR, BUDGET

    labels = np.random.default_rng(6).integers(1, 5, (8, 8, 8))
    mesh, regions = tc.interfaces_from_labels(labels)
    s = make_smoother(mesh, "volume-edge", regions=regions)
    g = s.geometry
    for sweeps in (0, 2):
        s.run(sweeps)
        out = []
        for b in ("numba", "numpy"):
            G = np.zeros((g.n_points, 4))
            layer("guard", b).slot_budgets(g.positions, g.vf_offsets, g.slot_next,
                                           g.slot_prev, g.slot_ref, G, _FLOOR, BUDGET)
            out.append(G)
        np.testing.assert_array_equal(out[0], out[1])
        budget = out[0][:, 3]
        assert (budget == 0).any() and (budget > 0).mean() > 0.3  # both kinds present
