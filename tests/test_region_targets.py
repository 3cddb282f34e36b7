"""
Region ``volume-edge`` toward shared targets (``target_passes``): the pairs of a
sweep move toward the positions after a few Jacobi passes of the region
Laplacian, with the same exact shift. Every grain keeps its volume (measured on its
own trimesh mesh), both backends give the same result and the same refused and
skipped counts, the surfaces get smoother sooner than with each class's own
targets, and 0 passes is the plain method.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import trimesh_conserve as tc
from trimesh_conserve.api import make_smoother
from trimesh_conserve.checks import _edges_through
from trimesh_conserve.kernels import get_backend
from trimesh_conserve.smoothers import regions as region_smoothers

from _helpers import needs_numba


def voronoi(n, grains, seed):
    rng = np.random.default_rng(seed)
    seeds = rng.random((grains, 3)) * n
    centres = np.stack(np.meshgrid(*(np.arange(n) + 0.5,) * 3, indexing="ij"), -1)
    return cKDTree(seeds).query(centres.reshape(-1, 3))[1].reshape(n, n, n)


def grain_drift(out, regions, lab):
    """The worst relative volume change of any grain, from trimesh's own volume of
    each grain's mesh against its voxel count."""
    counts = dict(zip(*np.unique(lab, return_counts=True)))
    meshes = tc.region_meshes(out, regions)
    assert set(meshes) == set(counts)
    for m in meshes.values():
        assert m.is_watertight
    return max(abs(m.volume / counts[k] - 1) for k, m in meshes.items())


@needs_numba
@pytest.mark.parametrize("weights", ["umbrella", "edge"])
@pytest.mark.parametrize("passes", [1, 3])
@pytest.mark.parametrize("grains", [(10, 12, 3), (12, 12, 0)])
def test_the_backends_agree_toward_shared_targets(passes, weights, grains):
    """On a volume whose sweeps make crossings to undo, and on one with split corners
    (a fragmented random volume has both, but with 3 passes its first sweep is undone
    and holds nearly every vertex)."""
    lab = voronoi(*grains)
    mesh, regions = tc.interfaces_from_labels(lab)
    runs = [make_smoother(mesh, "volume-edge", regions=regions, weights=weights,
                          target_passes=passes, backend=b).run(5) for b in ("numba", "numpy")]
    a, b = runs
    np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, atol=1e-10)
    assert ([(h["rejected"], h["skipped"]) for h in a.history]
            == [(h["rejected"], h["skipped"]) for h in b.history])
    assert np.abs(a.geometry.positions - a.geometry._initial).max() > 0.05


def jacobi_loop(P, V, g, lamb, weighted):
    """One pass of the region Laplacian, vertex by vertex, every step from ``P``."""
    out = P.copy()
    for v in V:
        if g.rank[v] == 2:
            t = 0.5 * (P[g.line_nb[v, 0]] + P[g.line_nb[v, 1]])
        else:
            nb = g.vv_indices[g.vv_offsets[v]:g.vv_offsets[v + 1]]
            w = (1.0 / np.maximum(np.linalg.norm(P[nb] - P[v], axis=1), 1e-300)
                 if weighted else np.ones(len(nb)))
            t = (w[:, None] * P[nb]).sum(axis=0) / max(w.sum(), 1e-300)
        d = np.where(g.box_axes[v], 0.0, lamb * (t - P[v]))
        if np.isfinite(d).all():
            out[v] = P[v] + d
    return out


@needs_numba
@pytest.mark.parametrize("weighted", [False, True])
def test_target_passes_are_jacobi_passes_in_both_twins(weighted):
    """Every vertex steps from the positions before the pass, toward the centroid of
    its ring (or the midpoint of its line neighbours), in its box planes: the same in
    any order of the vertices. A vertex beside a position that is not finite stays."""
    mesh, regions = tc.interfaces_from_labels(voronoi(10, 12, 3))
    g = make_smoother(mesh, "volume-edge", regions=regions).geometry
    rng = np.random.default_rng(1)
    P = g.positions + np.where(g.box_axes, 0.0, rng.normal(scale=0.1, size=g.positions.shape))
    V = np.flatnonzero(g.movable)
    P[V[7]] = np.nan
    expect = jacobi_loop(P, V, g, 0.9, weighted)
    beside = g.vv_indices[g.vv_offsets[V[7]]:g.vv_offsets[V[7] + 1]]
    assert np.array_equal(expect[beside], P[beside], equal_nan=True)
    assert (g.rank[V] == 2).any() and g.box_axes[V].any()
    for backend in ("numba", "numpy"):
        for order in (V, V[::-1].copy(), rng.permutation(V)):
            out = P.copy()
            get_backend(backend).region_laplacian_pass(
                P, out, order, g.vv_offsets, g.vv_indices, g.box_axes, g.rank, g.line_nb,
                0.9, weighted)
            np.testing.assert_allclose(out, expect, rtol=0, atol=1e-13)


@needs_numba
def test_every_grain_keeps_its_volume_and_gets_smoother_sooner():
    lab = voronoi(24, 30, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    sweeps = 10
    own = make_smoother(mesh, "volume-edge", regions=regions, target_passes=0).run(sweeps)
    shared = make_smoother(mesh, "volume-edge", regions=regions).run(sweeps)  # 6 passes
    assert grain_drift(shared.to_trimesh(), regions, lab) < 1e-12 * sweeps
    # the mean sheet dihedral after 10 sweeps: 2.43 against 2.83 degrees
    assert shared.geometry.roughness() < 0.97 * own.geometry.roughness()
    # the box stays a box
    P0, P1 = np.asarray(mesh.vertices), shared.positions
    for axis in range(3):
        for side in (P0[:, axis].min(), P0[:, axis].max()):
            on = P0[:, axis] == side
            np.testing.assert_array_equal(P1[on, axis], side)


@needs_numba
def test_the_second_pair_pass_spreads_the_shifts(monkeypatch):
    """Two passes of the pairs toward one sweep's targets (the default): each stays
    exact, and the first sweep ends far smoother than with one pass (on this volume
    4.72 against 9.87 deg, 3.12 against 4.49 after two)."""
    lab = voronoi(24, 30, 0)
    mesh, regions = tc.interfaces_from_labels(lab)
    rough = {}
    for passes in (1, 2):
        monkeypatch.setattr(region_smoothers, "PAIR_PASSES", passes)
        s = make_smoother(mesh, "volume-edge", regions=regions)
        rough[passes] = [s.run(1).geometry.roughness() for _ in range(2)]
        assert grain_drift(s.to_trimesh(), regions, lab) < 1e-12 * 2
    assert rough[2][0] < 0.6 * rough[1][0] and rough[2][1] < 0.8 * rough[1][1]


def test_six_passes_are_the_default_and_none_the_plain_method():
    lab = voronoi(10, 6, 2)
    mesh, regions = tc.interfaces_from_labels(lab)
    a = tc.smooth(mesh, regions=regions, sweeps=3)
    b = tc.smooth(mesh, regions=regions, sweeps=3, target_passes=6)
    c = tc.smooth(mesh, regions=regions, sweeps=3, target_passes=0)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert not np.allclose(a.vertices, c.vertices)
    for out in (a, c):
        assert grain_drift(out, regions, lab) < 1e-12 * 3


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_target_passes_is_checked(bad):
    mesh, regions = tc.interfaces_from_labels(voronoi(6, 3, 0))
    with pytest.raises(ValueError, match="`target_passes` must be a whole number >= 0"):
        make_smoother(mesh, "volume-edge", regions=regions, target_passes=bad)


def test_other_methods_refuse_target_passes():
    mesh, regions = tc.interfaces_from_labels(voronoi(6, 3, 0))
    with pytest.raises(ValueError, match="takes no option 'target_passes'"):
        tc.smooth(mesh, "volume-node", regions=regions, sweeps=1, target_passes=3)


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True)


def test_the_command_line_takes_target_passes(tmp_path):
    import json

    src = tmp_path / "v.npy"
    np.save(src, voronoi(10, 6, 1))
    recs = {}
    for passes in ("0", "3"):
        out, rep = tmp_path / f"g{passes}.ply", tmp_path / f"r{passes}.json"
        proc = _cli("labels", str(src), str(out), "--sweeps", "3", "--target-passes", passes,
                    "--report", str(rep))
        assert proc.returncode == 0, proc.stderr
        recs[passes] = json.loads(rep.read_text())["files"][0]
        assert recs[passes]["drift"] < 3e-12
        assert recs[passes]["roughness_after"] < recs[passes]["roughness_before"]
    assert recs["3"]["roughness_after"] != recs["0"]["roughness_after"]
    ball = tmp_path / "ball.ply"
    import trimesh

    trimesh.creation.icosphere(2).export(ball)
    proc = _cli("smooth", str(ball), str(tmp_path / "o.ply"), "--method", "volume-edge",
                "--target-passes", "3")
    assert proc.returncode != 0
    assert "target_passes" in proc.stderr and not (tmp_path / "o.ply").exists()


# ------------------------------------------------------------ crossing faces


def _segment_through(p, q, A, B, C, eps=1e-9):
    """One segment against one triangle, plainly (Moller-Trumbore, strict)."""
    d = q - p
    e1, e2 = B - A, C - A
    h = np.cross(d, e2)
    det = float(e1 @ h)
    if abs(det) <= 1e-14 * np.sqrt((e1 @ e1) * (d @ d) * (e2 @ e2)):
        return False
    w = p - A
    u = (w @ h) / det
    qv = np.cross(w, e1)
    v = (d @ qv) / det
    r = (e2 @ qv) / det
    return u > eps and v > eps and u + v < 1 - eps and eps < r < 1 - eps


def test_crossing_faces_agrees_with_a_plain_loop_over_every_pair():
    import trimesh

    rng = np.random.default_rng(5)
    P = rng.random((90, 3))
    P[87:] = P[87:] * 6.0 - 2.5  # one large face among small ones
    faces = np.arange(90).reshape(30, 3)
    faces[5] = [0, 1, 2]  # sharing an edge with face 0: not compared
    faces[6] = [0, 19, 20]  # sharing a vertex: compared
    faces[7] = [3, 22, 23]
    faces[8] = [3, 4, 24]
    m = trimesh.Trimesh(P, faces, process=False)
    want = []
    for a in range(len(faces)):
        for b in range(a + 1, len(faces)):
            if len(set(faces[a]) & set(faces[b])) >= 2:
                continue
            X, Y = P[faces[a]], P[faces[b]]
            # an edge with an end at a corner of the other face meets it there
            free_a = [not {faces[a][k], faces[a][(k + 1) % 3]} & set(faces[b])
                      for k in range(3)]
            free_b = [not {faces[b][k], faces[b][(k + 1) % 3]} & set(faces[a])
                      for k in range(3)]
            if any(free_a[k] and _segment_through(X[k], X[(k + 1) % 3], *Y)
                   for k in range(3)) or any(
                    free_b[k] and _segment_through(Y[k], Y[(k + 1) % 3], *X)
                    for k in range(3)):
                want.append((a, b))
    for chunk in (1, 7, 20000):  # several pieces, or one
        got = tc.checks.crossing_faces(m, chunk=chunk)
        assert [tuple(x) for x in got] == want
    assert len(want) > 10
    with pytest.raises(ValueError, match="`chunk` must be a whole number >= 1"):
        tc.checks.crossing_faces(m, chunk=0)


def test_crossing_faces_on_grains():
    import trimesh

    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],
                  [0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [0.9, 0.9, 0.5]], dtype=float)
    two = trimesh.Trimesh(P, [[0, 1, 2], [3, 4, 5]], process=False)
    np.testing.assert_array_equal(tc.checks.crossing_faces(two), [[0, 1]])
    P[3:, 2] += 1.0
    assert len(tc.checks.crossing_faces(trimesh.Trimesh(P, two.faces, process=False))) == 0
    # a face through another from the vertex they share: the opposite edge pierces it
    Q = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, -1], [0.3, 0.3, 1]], float)
    fan = trimesh.Trimesh(Q, [[0, 1, 2], [0, 3, 4]], process=False)
    np.testing.assert_array_equal(tc.checks.crossing_faces(fan), [[0, 1]])
    # a sliver (corners in a line to 3e-8, as a triple line straightened leaves a
    # face along it) beside a face at their shared corner: the edge that ends there is
    # not tested (round-off put the corner inside the sliver: a crossing reported)
    S = np.array([[0.0, 0.0, 0.0],
                  [0.46548718350532425, 0.7948868488210419, 0.03476968532114633],
                  [0.9309743414929557, 1.5897737281190398, 0.06953932986861666],
                  [-0.4363954596472155, -0.25133833851123377, -0.3638725366636848],
                  [-0.21106316571469108, 0.649154494310908, -0.6821428670685901]])
    F = np.array([[0, 1, 2], [3, 4, 0]])
    one, zero = np.array([1]), np.array([0])
    assert _edges_through(S[F], one, zero, 1e-9)  # without the faces: round-off
    assert not _edges_through(S[F], one, zero, 1e-9, F)
    assert len(tc.checks.crossing_faces(trimesh.Trimesh(S, F, process=False))) == 0
    # labels as extracted: closed grains that touch, nothing crossing
    lab = np.random.default_rng(0).integers(1, 4, (8, 8, 8))
    mesh, regions = tc.interfaces_from_labels(lab)
    assert len(tc.checks.crossing_faces(mesh)) == 0
