import os

import numpy as np
import pytest
import trimesh

from trimesh_conserve import samples

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "sample_meshes")


@pytest.mark.parametrize("name", list(samples.SAMPLES))
def test_bundled_files_match_the_generator(name):
    factory, filename = samples.SAMPLES[name]
    path = os.path.join(HERE, filename)
    mem = factory()
    if filename.endswith(".ply"):
        disk = trimesh.load(path, force="mesh", process=False)
        assert np.array_equal(disk.vertices, mem.vertices)
        assert np.array_equal(disk.faces, mem.faces)
        assert mem.is_watertight and mem.is_winding_consistent and mem.volume > 0
    elif filename.endswith(".obj"):  # split at its UV seam: trimesh keeps the duplicates
        disk = trimesh.load(path, force="mesh")
        assert len(disk.vertices) == len(mem.vertices) > len(np.unique(mem.vertices, axis=0))
        assert not disk.is_watertight
        for m in (disk, mem):
            m.merge_vertices(merge_tex=True, merge_norm=True)
            assert m.is_watertight and m.volume > 0
        assert disk.volume == pytest.approx(mem.volume, rel=1e-12)
    else:
        disk = trimesh.load(path)
        assert disk.area == pytest.approx(mem.area, rel=1e-6)


def test_voxel_surface_volume_is_the_voxel_count():
    ball = samples._digital_ball(4.2)
    m = samples.voxel_surface(ball, spacing=(1.0, 2.0, 0.5))
    assert m.is_watertight
    assert m.volume == pytest.approx(ball.sum() * 1.0, rel=1e-12)


def test_pixel_outline_area_is_the_pixel_count():
    g = np.arange(-8, 8) + 0.5
    x, y = np.meshgrid(g, g)
    mask = x * x + y * y <= 7.3 ** 2
    pts = samples.pixel_outline(mask)
    d = np.roll(pts, -1, axis=0) - pts
    np.testing.assert_allclose(np.abs(d).sum(axis=1), 1.0)  # unit steps
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    assert area == pytest.approx(mask.sum())
