"""
Labelled volumes -> interface meshes with regions: exact staircase volumes, orientation,
checkerboards, files, readers, the command line and bad input.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import samples
from trimesh_conserve.regions import check_regions, junctions, label_counts, load_labels
from _helpers import needs_numba

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def random_labels(shape=(7, 6, 5), k=4, seed=0):
    return np.random.default_rng(seed).integers(0, k, shape)


def loop_interfaces(labels, outside=-1):
    """Per-voxel loop: every face as (sorted corners, front, back), for a cross-check."""
    nx, ny, nz = labels.shape
    out = set()

    def lab(i, j, k):
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            return int(labels[i, j, k])
        return outside

    for i in range(-1, nx):
        for j in range(-1, ny):
            for k in range(-1, nz):
                for axis in range(3):
                    a = [i, j, k]
                    b = list(a)
                    b[axis] += 1
                    la, lb = lab(*a), lab(*b)
                    if la == lb or (la == outside and lb == outside):
                        continue
                    base = np.array(b, dtype=int)
                    u = np.eye(3, dtype=int)[(axis + 1) % 3]
                    v = np.eye(3, dtype=int)[(axis + 2) % 3]
                    quad = (base, base + u, base + u + v, base + v)
                    out.add((tuple(sorted(map(tuple, quad))), lb, la))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_faces_and_regions_match_a_loop_over_voxels(seed):
    labels = random_labels(seed=seed)
    mesh, regions = tc.interfaces_from_labels(labels)
    v = np.asarray(mesh.vertices)
    tri = v[mesh.faces]
    n = mesh.face_normals
    axis = np.argmax(np.abs(n), axis=1)
    centre = tri.mean(axis=1)
    got, area = set(), {}
    for t in range(len(mesh.faces)):  # the voxel face of every triangle (a face is
        a = axis[t]  # two triangles, or three where a neck got a middle vertex)
        lo = np.floor(centre[t]).astype(int)
        lo[a] = int(round(tri[t, 0, a]))
        corners = []
        for du in (0, 1):
            for dv in (0, 1):
                c = lo.copy()
                c[(a + 1) % 3] += du
                c[(a + 2) % 3] += dv
                corners.append(tuple(c))
        k = (tuple(sorted(corners)), int(regions[t, 0]), int(regions[t, 1]))
        got.add(k)
        area[k] = area.get(k, 0.0) + mesh.area_faces[t]
    assert got == loop_interfaces(labels)
    np.testing.assert_allclose(list(area.values()), 1.0, rtol=1e-12)
    # the normal points from back into front
    into = np.floor(centre + 0.5 * n).astype(int)
    inside = (into >= 0).all(axis=1) & (into < labels.shape).all(axis=1)
    front = np.where(inside, labels[tuple(np.clip(into, 0, np.array(labels.shape) - 1).T)],
                     -1)
    np.testing.assert_array_equal(front, regions[:, 0])


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("dtype", [np.int64, np.int16, np.uint8, np.uint64])
def test_staircase_volumes_are_voxel_counts(seed, dtype):
    labels = random_labels((9, 8, 7), k=5, seed=seed).astype(dtype)
    spacing = (0.5, 1.25, 2.0)
    mesh, regions = tc.interfaces_from_labels(labels, spacing=spacing, origin=(1e6, -3e5, 7))
    voxel = np.prod(spacing)
    vols = tc.region_volumes(mesh, regions)
    counts = label_counts(labels)
    assert sorted(vols) == sorted(counts)
    for lab, n in counts.items():
        assert abs(vols[lab] / (n * voxel) - 1) < 1e-13
    # trimesh's own volume of every closed region, normals out of it
    for lab, m in tc.region_meshes(mesh, regions).items():
        assert abs(m.volume / (counts[lab] * voxel) - 1) < 1e-9  # trimesh, 1e6 away
    # every region is closed and consistently oriented
    check_regions(mesh, regions)
    assert mesh.vertices.dtype == np.float64 and len(np.unique(mesh.faces)) == len(mesh.vertices)


def test_bool_labels_and_a_single_label():
    ball = np.indices((9, 9, 9)) - 4
    ball = (ball ** 2).sum(axis=0) <= 12
    mesh, regions = tc.interfaces_from_labels(ball)
    vols = tc.region_volumes(mesh, regions)
    assert vols == {0: pytest.approx(float((~ball).sum()), rel=1e-14),
                    1: pytest.approx(float(ball.sum()), rel=1e-14)}
    m = tc.region_meshes(mesh, regions)[1]
    assert m.is_watertight and m.volume == pytest.approx(ball.sum(), rel=1e-14)
    one = np.zeros((3, 4, 5), int)
    mesh, regions = tc.interfaces_from_labels(one)
    assert len(mesh.faces) == 2 * 2 * (12 + 15 + 20)
    # the box faces: normals point along +axis, out of the grid on the far sides
    assert set(map(tuple, regions.tolist())) == {(-1, 0), (0, -1)}


def test_checkerboard_comes_out_as_it_is():
    cb = (np.indices((2, 2, 2)).sum(axis=0) % 2)
    mesh, regions = tc.interfaces_from_labels(cb)
    assert tc.region_volumes(mesh, regions) == {0: pytest.approx(4.0, rel=1e-15),
                                                 1: pytest.approx(4.0, rel=1e-15)}
    # regions touch themselves across edges: those edges are split into coincident
    # copies (no relabelling), so every region is a closed 2-manifold
    assert len(mesh.vertices) > 27
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() <= 3
    meshes = tc.region_meshes(mesh, regions)
    for m in meshes.values():
        assert m.volume == pytest.approx(4.0, rel=1e-14)
        assert m.is_watertight
    check_regions(mesh, regions)


def test_junction_counts():
    t = samples.t_junction(12)
    j = junctions(t)
    # the T line inside (12 edges) and, on the box, three lines where two slabs meet
    # the outside (12 + 12 + 12 each on two faces = 72)
    assert j == {"triple_line_edges": 84, "quadruple_points": 2}
    assert junctions(np.zeros((3, 3, 3), int)) == {"triple_line_edges": 0,
                                                  "quadruple_points": 0}


@needs_numba
def test_potts_backends_give_the_same_grains():
    a = tc.potts_grains((12, 10, 9), seeds=15, sweeps=6, seed=3, backend="numba")
    b = tc.potts_grains((12, 10, 9), seeds=15, sweeps=6, seed=3, backend="numpy")
    np.testing.assert_array_equal(a, b)
    c = tc.potts_grains((12, 10, 9), seeds=15, sweeps=6, seed=4, backend="numpy")
    assert not np.array_equal(a, c)


def test_potts_sample_has_about_twenty_grains():
    lab = samples.potts_sample()
    assert lab.shape == (32, 32, 32) and 15 <= lab.max() + 1 <= 30
    np.testing.assert_array_equal(lab, np.load(os.path.join(ROOT, "sample_meshes",
                                                            "potts_grains.npy")))
    mesh, regions = tc.interfaces_from_labels(lab)
    counts = label_counts(lab)
    vols = tc.region_volumes(mesh, regions)
    assert max(abs(vols[k] / n - 1) for k, n in counts.items()) < 1e-13
    assert junctions(lab)["quadruple_points"] > 0


# ------------------------------------------------------------------ bad input

@pytest.mark.parametrize("labels, words", [
    (np.full((3, 3, 3), 0.5), "fractions"),
    (np.zeros(3, int), "2-D or 3-D"),
    (np.zeros((2, 2, 2, 2), int), "2-D or 3-D"),
    (np.full((2, 2, 2), -1), "outside"),
])
def test_bad_labels(labels, words):
    with pytest.raises(ValueError, match=words):
        tc.interfaces_from_labels(labels)


@pytest.mark.parametrize("spacing", [(1, 1), (1, -1, 1), (1, np.nan, 1), (0, 1, 1), "abc"])
def test_bad_spacing(spacing):
    with pytest.raises(ValueError, match="spacing"):
        tc.interfaces_from_labels(np.zeros((2, 2, 2), int), spacing=spacing)


def test_regions_must_match_the_mesh():
    mesh, regions = tc.interfaces_from_labels(random_labels())
    with pytest.raises(ValueError, match="shape"):
        tc.region_volumes(mesh, regions[:-1])
    with pytest.raises(ValueError, match="same region on both sides"):
        bad = regions.copy()
        bad[0, 0] = bad[0, 1]
        tc.region_volumes(mesh, bad)
    swapped = regions.copy()
    swapped[5] = swapped[5, ::-1]
    with pytest.raises(ValueError, match="disagree"):
        check_regions(mesh, swapped)


def test_ply_regions_that_disagree_with_the_faces(tmp_path):
    mesh, regions = tc.interfaces_from_labels(random_labels())
    swapped = regions.copy()
    swapped[7] = swapped[7, ::-1]
    with pytest.raises(ValueError, match="disagree"):  # refused before writing
        tc.save_regions(mesh, swapped, tmp_path / "bad.ply")
    # a file from elsewhere with that fault
    from trimesh_conserve.regions.files import _ply_bytes

    (tmp_path / "bad.ply").write_bytes(_ply_bytes(mesh, swapped))
    with pytest.raises(ValueError, match="disagree"):
        tc.load_regions(tmp_path / "bad.ply")
    plain = tmp_path / "plain.ply"
    plain.write_bytes(mesh.export(file_type="ply"))
    with pytest.raises(ValueError, match="no `front` and `back`"):
        tc.load_regions(plain)


# ------------------------------------------------------------------ files

def test_ply_round_trip_is_lossless(tmp_path):
    mesh, regions = tc.interfaces_from_labels(random_labels(), spacing=(0.1, 0.2, 0.3),
                                              origin=(1e5 + 0.1, 0, 0))
    tc.save_regions(mesh, regions, tmp_path / "r.ply")
    back, back_regions = tc.load_regions(tmp_path / "r.ply")
    assert np.array_equal(back.vertices, mesh.vertices)
    assert np.array_equal(back.faces, mesh.faces)
    assert np.array_equal(back_regions, regions)


def test_vtu_round_trip(tmp_path):
    pytest.importorskip("meshio")
    mesh, regions = tc.interfaces_from_labels(random_labels())
    for ext in (".vtu", ".vtk"):
        tc.save_regions(mesh, regions, tmp_path / f"r{ext}")
        back, back_regions = tc.load_regions(tmp_path / f"r{ext}")
        assert np.array_equal(back.vertices, mesh.vertices)
        assert np.array_equal(back_regions, regions)


def test_label_readers(tmp_path):
    labels = random_labels((5, 6, 7)).astype(np.int16)
    np.save(tmp_path / "a.npy", labels)
    got, spacing, origin = load_labels(tmp_path / "a.npy")
    assert np.array_equal(got, labels) and spacing is None
    np.savez(tmp_path / "b.npz", labels=labels, spacing=[1, 2, 3], origin=[4, 5, 6])
    got, spacing, origin = load_labels(tmp_path / "b.npz")
    assert np.array_equal(got, labels) and list(spacing) == [1, 2, 3]
    tifffile = pytest.importorskip("tifffile")
    tifffile.imwrite(tmp_path / "c.tif", labels)
    assert np.array_equal(load_labels(tmp_path / "c.tif")[0], labels)
    nib = pytest.importorskip("nibabel")
    affine = np.diag([0.5, 0.25, 2.0, 1.0])
    affine[:3, 3] = [10, 20, 30]
    nib.save(nib.Nifti1Image(labels, affine), str(tmp_path / "d.nii.gz"))
    got, spacing, origin = load_labels(tmp_path / "d.nii.gz")
    assert np.array_equal(got, labels)
    np.testing.assert_allclose(spacing, [0.5, 0.25, 2.0])
    # the header's origin is the centre of voxel 0; `origin` is its corner
    np.testing.assert_allclose(origin, [10 - 0.25, 20 - 0.125, 30 - 1.0])
    nrrd = pytest.importorskip("nrrd")
    nrrd.write(str(tmp_path / "e.nrrd"), labels, {"spacings": [0.5, 1.0, 1.5]})
    got, spacing, _ = load_labels(tmp_path / "e.nrrd")
    assert np.array_equal(got, labels) and list(spacing) == [0.5, 1.0, 1.5]


def test_vti_reader(tmp_path):
    pytest.importorskip("vtkmodules.vtkIOXML")
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

    labels = random_labels((5, 6, 7)).astype(np.int32)
    image = vtkImageData()
    image.SetDimensions(6, 7, 8)  # points: cells are voxels
    image.SetSpacing(0.5, 1.0, 2.0)
    image.SetOrigin(1.0, 2.0, 3.0)
    arr = numpy_to_vtk(labels.transpose(2, 1, 0).ravel(), deep=True)
    arr.SetName("labels")
    image.GetCellData().AddArray(arr)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(tmp_path / "f.vti"))
    w.SetInputData(image)
    w.Write()
    got, spacing, origin = load_labels(tmp_path / "f.vti")
    assert np.array_equal(got, labels)
    np.testing.assert_allclose(spacing, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(origin, [1.0, 2.0, 3.0])


def test_a_missing_reader_names_the_extra(tmp_path, monkeypatch):
    (tmp_path / "x.tif").write_bytes(b"II*\x00")
    monkeypatch.setitem(sys.modules, "tifffile", None)
    with pytest.raises(ValueError, match=r"trimesh-conserve\[images\]"):
        load_labels(tmp_path / "x.tif")


# ------------------------------------------------------------------ command line

def run(*args):
    return subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=ROOT)


def test_labels_command(tmp_path):
    src = os.path.join(ROOT, "sample_meshes", "potts_grains.npy")
    out, rep = tmp_path / "g.ply", tmp_path / "r.json"
    proc = run("labels", src, str(out), "--spacing", "0.5", "0.5", "1", "--report", str(rep),
               "--split-dir", str(tmp_path), "--sweeps", "0")
    assert proc.returncode == 0, proc.stderr
    assert "not smoothed" in proc.stdout
    rec = json.loads(rep.read_text())["files"][0]
    assert rec["n_regions"] == 24 and rec["drift"] < 1e-13
    for r in rec["regions"].values():
        assert r["voxel_volume"] == r["voxels"] * 0.25
    mesh, regions = tc.load_regions(out)
    assert len(mesh.faces) == rec["faces"]
    parts = sorted(p for p in os.listdir(tmp_path) if "_region_" in p)
    assert len(parts) == 24
    one = trimesh.load(str(tmp_path / parts[0]))
    assert one.volume > 0
    proc = run("labels", src, str(tmp_path / "h.ply"), "--sweeps", "3", "--report",
               str(tmp_path / "h.json"))
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "h.json").read_text())["files"][0]
    assert rec["method"] == "volume-edge" and rec["sweeps_done"] == 3
    assert rec["drift"] < 3e-12 and rec["roughness_after"] < rec["roughness_before"]
    proc = run("info", src)
    assert proc.returncode == 0 and "quadruple points" in proc.stdout


def test_batch_takes_label_images(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    np.save(folder / "cb.npy", (np.indices((2, 2, 2)).sum(axis=0) % 2))
    trimesh.creation.icosphere(2).export(folder / "ball.ply")
    proc = run("batch", str(folder), "--out-dir", str(tmp_path / "out"), "--report",
               str(tmp_path / "r.json"), "--sweeps", "2")
    assert proc.returncode == 0, proc.stderr
    files = {os.path.basename(r["input"]): r for r in
             json.loads((tmp_path / "r.json").read_text())["files"]}
    assert files["cb.npy"]["output"].endswith("cb.ply") and files["cb.npy"]["kind"] == "labels"
    assert files["cb.npy"]["status"] == "ok" and files["cb.npy"]["sweeps_done"] == 2
    assert files["ball.ply"]["status"] == "ok"
