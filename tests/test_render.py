"""Real renderings, headless: solid pictures of big meshes, label volumes that show
their regions with the background hidden, before and after that differ where the
mesh moved, and the command line's --plot."""

import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc

vtk = pytest.importorskip("vtk")
render = pytest.importorskip("trimesh_conserve.render")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _noisy(m, scale, seed=0):
    rng = np.random.default_rng(seed)
    out = m.copy()
    out.vertices = m.vertices + m.vertex_normals * rng.normal(
        0, scale * m.edges_unique_length.mean(), (len(m.vertices), 1))
    return out


def _share(image, colour, tol=0.03):
    """The share of the pixels whose colour is ``colour`` up to its brightness (lit)."""
    px = image.reshape(-1, 3).astype(np.float64)
    norm = np.linalg.norm(px, axis=1)
    lit = (norm > 60) & (px.min(axis=1) < 250)  # not the white background, not lines
    c = np.asarray(colour, dtype=np.float64)
    close = np.linalg.norm(px[lit] / norm[lit, None] - c / np.linalg.norm(c), axis=1) < tol
    return np.count_nonzero(close) / max(np.count_nonzero(lit), 1)


def test_a_300k_face_mesh_is_a_solid_rendering(tmp_path):
    sphere = trimesh.creation.icosphere(7)  # 327,680 faces
    out = tc.smooth(_noisy(sphere, 0.05), sweeps=3)
    image = render.render(out, tmp_path / "s.png")
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    drawn = np.abs(image.astype(int) - 255).max(axis=2) > 8
    assert drawn.mean() > 0.15  # the sphere fills the picture, every face drawn
    assert render.isolated_fraction(image) < 0.03


def test_before_and_after_differ_where_the_mesh_moved():
    sphere = trimesh.creation.icosphere(5)
    noisy = _noisy(sphere, 0.3)
    out = tc.smooth(noisy, sweeps=5)
    moved = render.render(out, before=noisy, size=(600, 500))
    still = render.render(noisy, before=noisy, size=(600, 500))
    h, w = moved.shape[0] // 2, moved.shape[1] // 2
    # the close-ups (bottom row, above their captions): the same panel twice when
    # nothing moved
    same = np.abs(still[h:-40, :w].astype(int) - still[h:-40, w:].astype(int)).max(axis=2)
    assert (same > 20).mean() < 0.001
    diff = np.abs(moved[h:-40, :w].astype(int) - moved[h:-40, w:].astype(int)).max(axis=2)
    assert (diff > 20).mean() > 0.05
    # the noise shows before and not after
    assert render.isolated_fraction(moved[:h, :w]) > 2 * render.isolated_fraction(moved[:h, w:])


def _segmentation():
    i, j, k = np.indices((36, 36, 36))
    lab = np.zeros((36, 36, 36), dtype=int)  # the background, 0
    centres = [(10, 10, 10), (26, 10, 12), (18, 26, 18), (10, 26, 26), (26, 26, 26),
               (18, 14, 28), (28, 18, 8)]
    for n, c in enumerate(centres):
        lab[((i - c[0]) ** 2 + (j - c[1]) ** 2 + (k - c[2]) ** 2) < 30] = n + 1
    return lab


def test_labels_show_their_regions_with_the_background_hidden():
    mesh, regions = tc.interfaces_from_labels(_segmentation())
    assert render.background_label(mesh, regions) == 0
    shown = render.render_regions(mesh, regions, hide=[], cutaway=False)
    hidden = render.render_regions(mesh, regions)
    background = render.PALETTE[0]  # label 0 is the first: its colour
    assert _share(shown, background) > 0.05
    assert _share(hidden, background) < 0.002
    present = [k for k in range(1, 8) if _share(hidden, render.PALETTE[k]) > 0.002]
    assert len(present) >= 6, present


def test_a_grain_volume_is_cut_open_and_shows_many_regions(tmp_path):
    lab = tc.potts_grains((20, 20, 20), seeds=12, sweeps=10, backend="numpy")
    mesh, regions = tc.interfaces_from_labels(lab)
    assert render.background_label(mesh, regions) is None  # grains: none is hidden
    image = render.render_regions(tc.smooth(mesh, regions=regions, sweeps=3), regions,
                                  tmp_path / "g.png", before=mesh)
    colours = sum(_share(image, c) > 0.002 for c in render.PALETTE)
    assert colours >= 6
    assert (tmp_path / "g.png").exists()


def test_without_vtk_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "vtk", None)
    with pytest.raises(ValueError, match=r"trimesh-conserve\[plot\]"):
        render.render(trimesh.creation.box())


def run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=cwd)


def test_the_command_line_plots_meshes_labels_and_batches(tmp_path):
    pytest.importorskip("matplotlib")
    _noisy(trimesh.creation.icosphere(4), 0.2).export(tmp_path / "a.ply")
    np.save(tmp_path / "lab.npy", _segmentation())
    proc = run("smooth", "a.ply", "a_out.ply", "--plot", "a.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    proc = run("labels", "lab.npy", "lab.ply", "--sweeps", "3", "--plot", "lab.png",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    os.mkdir(tmp_path / "in")
    for name in ("a.ply", "lab.npy"):
        os.replace(tmp_path / name, tmp_path / "in" / name)
    proc = run("batch", "in", "--out-dir", "out", "--plot", "b.png", "--jobs", "1",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for png in ("a.png", "lab.png", "b.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
