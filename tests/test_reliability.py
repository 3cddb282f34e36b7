"""
The region wing as a hostile user meets it: small voxels, 64-bit labels, files that
lose nothing, options checked, the twins agreeing (one test per reported failure).
"""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import batch, samples
from trimesh_conserve.api import make_smoother
from trimesh_conserve.regions import load_labels

from _helpers import needs_numba

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REGION_METHODS = ("volume-edge", "volume-node", "tsur", "laplacian", "taubin")
CONSERVING = ("volume-edge", "volume-node", "tsur")
BACKENDS = ["numpy", pytest.param("numba", marks=needs_numba)]


def wedge():
    i, j, k = np.indices((8, 8, 8))
    return (i + j // 2 > 6).astype(int)


def worst_drift(a, b, regions):
    before, after = tc.region_volumes(a, regions), tc.region_volumes(b, regions)
    return max(abs(after[k] / before[k] - 1) for k in before)


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=cwd)


# ---------------------------------------------------------- 1. small voxels

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", REGION_METHODS)
@pytest.mark.parametrize("case", ["wedge", "potts"])
def test_results_do_not_depend_on_the_voxel_size(case, method, backend):
    lab = wedge() if case == "wedge" else tc.potts_grains((10, 10, 10), seeds=8, sweeps=5,
                                                          backend="numpy")
    unit = None
    for spacing in (1.0, 1e-6, 1e-5, 1e-4, 1e3, 1e6):
        mesh, regions = tc.interfaces_from_labels(lab, spacing=(spacing,) * 3)
        out = tc.smooth(mesh, method, regions=regions, sweeps=5, backend=backend)
        scaled = out.vertices / spacing
        if unit is None:
            unit = scaled
        np.testing.assert_allclose(scaled, unit, rtol=0, atol=1e-9, err_msg=str(spacing))
        if method in CONSERVING:
            assert worst_drift(mesh, out, regions) < 1e-12 * 5, spacing


def test_anisotropic_voxels_keep_every_region():
    lab = tc.potts_grains((10, 10, 10), seeds=8, sweeps=5, backend="numpy")
    for spacing in ((1e-5, 1.0, 1e3), (2.0, 1e-3, 0.5)):
        mesh, regions = tc.interfaces_from_labels(lab, spacing=spacing)
        out = tc.smooth(mesh, regions=regions, sweeps=5)
        assert worst_drift(mesh, out, regions) < 1e-12 * 5


class _Leaky:
    """A smoother that says it conserves volume and moves one vertex outward."""

    method, conserves, backend, history, _rough0 = "volume-edge", "volume", "numpy", [], 0.0

    def __init__(self, mesh, method=None, **options):
        self.mesh = mesh
        self.geometry = self

    def run(self, **kwargs):
        return self

    def roughness(self):
        return 0.0

    def to_trimesh(self):
        out = self.mesh.copy()
        out.vertices[0] += 0.3
        return out


def test_a_labels_run_that_drifts_is_a_failure(tmp_path, monkeypatch):
    np.save(tmp_path / "lab.npy", wedge())
    monkeypatch.setattr(batch.tasks, "make_smoother", _Leaky)
    rec = batch.labels_file({"input": str(tmp_path / "lab.npy"),
                             "output": str(tmp_path / "out.ply"), "sweeps": 3})
    assert rec["status"] == "failed"
    assert "drifted by" in rec["error"] and "1e-09" in rec["error"]


# ---------------------------------------------------------- 2. 64-bit labels

@pytest.mark.parametrize("ext", [".ply", ".vtu", ".vtk"])
def test_64_bit_labels_survive_the_files(tmp_path, ext):
    if ext != ".ply":
        pytest.importorskip("meshio")
    lab = wedge().astype(np.int64) * (2 ** 40) + 2 ** 32 + 5
    lab[0, 0, 0] = -(2 ** 40)
    outside = 2 ** 33 + 10
    mesh, regions = tc.interfaces_from_labels(lab, outside=outside)
    path = tmp_path / f"g{ext}"
    tc.save_regions(mesh, regions, path)
    back, back_regions = tc.load_regions(path)
    np.testing.assert_array_equal(back_regions, regions)
    assert tc.region_volumes(back, back_regions, outside=outside) == tc.region_volumes(
        mesh, regions, outside=outside)
    assert 10 not in tc.region_volumes(back, back_regions, outside=outside)


def test_64_bit_labels_through_the_command_line(tmp_path):
    np.save(tmp_path / "lab.npy", wedge().astype(np.int64) + 2 ** 32 + 5)
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.ply"), "--sweeps", "2",
               "--report", str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert set(rec["regions"]) == {str(2 ** 32 + 5), str(2 ** 32 + 6)}
    _, regions = tc.load_regions(tmp_path / "g.ply")
    assert regions.max() == 2 ** 32 + 6


# ---------------------------------------------------------- 3. --split-dir

def test_split_dir_does_not_overwrite(tmp_path):
    np.save(tmp_path / "lab.npy", wedge())
    split = tmp_path / "split"
    split.mkdir()
    mine = split / "g_region_0.ply"
    mine.write_text("mine")
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.ply"), "--split-dir",
               str(split))
    assert proc.returncode != 0
    assert "refusing to overwrite" in proc.stderr and "g_region_0.ply" in proc.stderr
    assert mine.read_text() == "mine"
    assert not (tmp_path / "g.ply").exists()  # checked before any work
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.ply"), "--split-dir",
               str(split), "--overwrite")
    assert proc.returncode == 0, proc.stderr
    assert trimesh.load(mine).is_watertight


# ---------------------------------------------------------- 4. and 5. .vtu / .vtk

@pytest.mark.parametrize("ext", [".vtu", ".vtk"])
@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage"])
def test_a_corrupt_mesh_file_is_a_value_error_with_its_path(tmp_path, ext, damage):
    pytest.importorskip("meshio")
    mesh, regions = tc.interfaces_from_labels(wedge())
    path = tmp_path / f"g{ext}"
    tc.save_regions(mesh, regions, path)
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 3], "empty": b"",
                      "garbage": b"\x00\x01 not a mesh " * 50}[damage])
    with pytest.raises(ValueError, match=str(path)):
        tc.load_regions(path)


def test_every_triangle_block_is_read_and_other_cells_refused(tmp_path):
    meshio = pytest.importorskip("meshio")
    mesh, regions = tc.interfaces_from_labels(wedge())
    f = np.asarray(mesh.faces)
    cut = 48
    cells = [("triangle", f[:cut]), ("vertex", np.arange(5)[:, None]), ("triangle", f[cut:])]
    front = [regions[:cut, 0], np.zeros(5, int), regions[cut:, 0]]
    back = [regions[:cut, 1], np.zeros(5, int), regions[cut:, 1]]
    path = str(tmp_path / "blocks.vtu")
    meshio.write(path, meshio.Mesh(mesh.vertices, cells,
                                   cell_data={"front": front, "back": back}))
    back_mesh, back_regions = tc.load_regions(path)
    assert len(back_mesh.faces) == len(f)
    np.testing.assert_array_equal(back_regions, regions)
    quads = str(tmp_path / "quads.vtu")
    meshio.write(quads, meshio.Mesh(mesh.vertices, [("triangle", f), ("quad", f[:2, [0, 1, 2, 2]])],
                                    cell_data={"front": [regions[:, 0], np.zeros(2, int)],
                                               "back": [regions[:, 1], np.zeros(2, int)]}))
    with pytest.raises(ValueError, match="quad cells.*triangles only"):
        tc.load_regions(quads)


# ---------------------------------------------------------- 7. one list of outputs

def test_labels_writes_vtu_and_names_the_same_list_when_refusing(tmp_path):
    pytest.importorskip("meshio")
    np.save(tmp_path / "lab.npy", wedge())
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.vtu"))
    assert proc.returncode == 0, proc.stderr
    tc.load_regions(tmp_path / "g.vtu")
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.stl"))
    assert proc.returncode == 2
    assert ".ply or .vtu or .vtk" in proc.stderr and ".stl" in proc.stderr
    rec = batch.labels_file({"input": str(tmp_path / "lab.npy"),
                             "output": str(tmp_path / "g.stl")})
    assert rec["status"] == "failed" and ".ply or .vtu or .vtk" in rec["error"]


# ---------------------------------------------------------- 8. region options

@pytest.mark.parametrize("options, match", [
    ({"method": "laplacian", "lamb": 0}, "`lamb` must be a positive number"),
    ({"method": "laplacian", "lamb": float("nan")}, "`lamb` must be finite"),
    ({"method": "laplacian", "lamb": -0.5}, "`lamb` must be a positive number"),
    ({"method": "taubin", "lamb": 0.5, "pass_band": 2.0}, "mu < -lamb.*below 1/lamb"),
    ({"method": "taubin", "lamb": 0.5, "mu": -0.2}, "mu < -lamb"),
    ({"method": "taubin", "pass_band": float("nan")}, "`pass_band` must be finite"),
])
def test_region_baseline_options_are_checked(options, match):
    mesh, regions = tc.interfaces_from_labels(wedge())
    with pytest.raises(ValueError, match=match):
        tc.smooth(mesh, regions=regions, sweeps=1, **options)


# ---------------------------------------------------------- 9. the twins agree

@needs_numba
@pytest.mark.parametrize("method", CONSERVING)
@pytest.mark.parametrize("weights", ["umbrella", "edge"])
def test_backends_agree_on_the_reported_random_volume(method, weights):
    mesh, regions = tc.interfaces_from_labels(np.random.default_rng(1).integers(0, 3, (6, 6, 6)))
    a = make_smoother(mesh, method, regions=regions, weights=weights, backend="numba").run(5)
    b = make_smoother(mesh, method, regions=regions, weights=weights, backend="numpy").run(5)
    np.testing.assert_allclose(a.geometry.positions, b.geometry.positions, atol=1e-10)
    assert ([(h["rejected"], h["skipped"]) for h in a.history]
            == [(h["rejected"], h["skipped"]) for h in b.history])


# ---------------------------------------------------------- 10. bilateral sigma

@pytest.mark.parametrize("backend", BACKENDS)
def test_a_tiny_sigma_is_refused(backend):
    with pytest.raises(ValueError, match="`sigma` must be at least 1e-06"):
        tc.smooth(trimesh.creation.icosphere(2), "bilateral", sigma=1e-170, backend=backend)


# ---------------------------------------------------------- the minor ones

@pytest.mark.parametrize("outside, match", [
    (2 ** 70, "fit in a 64-bit integer"), (-1.7, "must be an integer label"),
    (True, "must be an integer label")])
def test_outside_is_checked(outside, match):
    with pytest.raises(ValueError, match=match):
        tc.interfaces_from_labels(wedge(), outside=outside)
    mesh, regions = tc.interfaces_from_labels(wedge())
    with pytest.raises(ValueError, match=match):
        tc.smooth(mesh, regions=regions, outside=outside)


def test_an_outside_that_no_face_borders_is_warned_about():
    mesh, regions = tc.interfaces_from_labels(wedge())
    with pytest.warns(UserWarning, match="no face borders `outside` \\(-7\\)"):
        tc.smooth(mesh, regions=regions, outside=-7, sweeps=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tc.smooth(mesh, regions=regions, sweeps=1)


@pytest.mark.parametrize("kwargs, match", [
    ({"sweeps": -1}, "`sweeps`"), ({"sweeps": 1.5}, "`sweeps`"), ({"seeds": 2.5}, "`seeds`"),
    ({"kT": float("nan")}, "`kT`"), ({"kT": -1.0}, "`kT`"), ({"shape": 8}, "`shape`")])
def test_potts_grains_checks_its_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tc.potts_grains(**kwargs)


def test_info_on_labels_with_minus_one(tmp_path):
    lab = wedge() - 1  # labels -1 and 0
    np.save(tmp_path / "lab.npy", lab)
    proc = run("info", str(tmp_path / "lab.npy"), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["regions"] == 2 and info["outside"] == -2
    proc = run("info", str(tmp_path / "lab.npy"), "--outside", "7", "--json")
    assert proc.returncode == 0 and json.loads(proc.stdout)["outside"] == 7


@pytest.mark.parametrize("flag", [["--feature-angle", "30"], ["--sigma", "0.3"],
                                  ["--non-manifold", "pin"], ["--no-weld"],
                                  ["--allow-rougher"]])
def test_labels_refuses_options_it_would_ignore(tmp_path, flag):
    np.save(tmp_path / "lab.npy", wedge())
    proc = run("labels", str(tmp_path / "lab.npy"), str(tmp_path / "g.ply"), "--sweeps", "2",
               *flag)
    assert proc.returncode != 0
    assert "take no option" in proc.stderr
    assert not (tmp_path / "g.ply").exists()


def test_the_labels_report_counts_the_sweeps(tmp_path):
    np.save(tmp_path / "lab.npy", wedge())
    rec = batch.labels_file({"input": str(tmp_path / "lab.npy"),
                             "output": str(tmp_path / "g.ply"), "sweeps": 10})
    assert rec["status"] == "ok", rec["error"]
    assert rec["sweeps"] == 10 and rec["sweeps_done"] == 10


def test_batch_quiet_still_names_failed_files(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    (src / "bad.ply").write_bytes(b"ply\nnot really")
    samples.noisy_icosphere().export(src / "good.ply")
    proc = run("batch", str(src), "--out-dir", str(tmp_path / "out"), "--quiet",
               "--jobs", "1")
    assert proc.returncode == 1
    assert "FAILED" in proc.stderr and "bad.ply" in proc.stderr
    assert "good.ply" not in proc.stdout + proc.stderr


def test_save_regions_refuses_what_load_regions_would_refuse(tmp_path):
    mesh, regions = tc.interfaces_from_labels(wedge())
    swapped = regions.copy()
    swapped[3] = swapped[3, ::-1]
    with pytest.raises(ValueError, match="not closed"):
        tc.save_regions(mesh, swapped, tmp_path / "a.ply")
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="no faces"):
        tc.save_regions(empty, np.zeros((0, 2), int), tmp_path / "b.ply")
    with pytest.raises(ValueError, match="does not exist"):
        tc.save_regions(mesh, regions, tmp_path / "missing" / "c.ply")
    assert sorted(os.listdir(tmp_path)) == []


def test_front_and_back_swapped_on_every_face_is_refused(tmp_path):
    mesh, regions = tc.interfaces_from_labels(wedge())
    tc.save_regions(mesh, regions[:, ::-1].copy(), tmp_path / "s.ply")
    with pytest.raises(ValueError, match="swapped"):
        tc.load_regions(tmp_path / "s.ply")
    tc.save_regions(mesh, regions, tmp_path / "ok.ply")
    tc.load_regions(tmp_path / "ok.ply")


def test_region_meshes_of_an_empty_mesh():
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert tc.region_meshes(empty, np.zeros((0, 2), int)) == {}


def test_a_truncated_npy_names_its_path(tmp_path):
    np.save(tmp_path / "lab.npy", wedge())
    data = (tmp_path / "lab.npy").read_bytes()
    (tmp_path / "lab.npy").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="lab.npy.*corrupt or truncated"):
        load_labels(tmp_path / "lab.npy")


def test_a_nifti_with_a_trailing_axis_of_one_is_one_volume(tmp_path):
    nib = pytest.importorskip("nibabel")
    lab = wedge().astype(np.int16)[..., None]
    nib.save(nib.Nifti1Image(lab, np.eye(4)), str(tmp_path / "lab.nii.gz"))
    got, _, _ = load_labels(tmp_path / "lab.nii.gz")
    assert got.shape == (8, 8, 8)
    tc.interfaces_from_labels(got)


def test_noise_level_of_a_nan_mesh_is_a_value_error():
    m = trimesh.creation.icosphere(2)
    v = m.vertices.copy()
    v[3] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        tc.noise_level(trimesh.Trimesh(v, m.faces, process=False))


# ---------------------------------------------------------- 6. orientation

def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _affines():
    flip = np.diag([-0.8, 1.2, 2.0, 1.0])        # a flipped axis (RAS / LPS)
    flip[:3, 3] = (10.0, -4.0, 3.0)
    rot = np.eye(4)
    rot[:3, :3] = _rotation(3) @ np.diag([0.5, 0.7, 1.1])
    rot[:3, 3] = (-2.0, 5.0, 1.0)
    mirror_rot = rot.copy()
    mirror_rot[:3, 0] *= -1.0
    return {"flip": flip, "rotation": rot, "mirrored-rotation": mirror_rot}


def _check_world(mesh, regions, lab, A):
    """Each single voxel's region lies where apply_affine puts its centre; volumes
    are the voxel counts times |det|; normals point into `front`."""
    from nibabel.affines import apply_affine

    vols = tc.region_volumes(mesh, regions)
    det = abs(np.linalg.det(A[:3, :3]))
    for k, v in vols.items():
        assert v == pytest.approx(np.count_nonzero(lab == k) * det, rel=1e-12)
    meshes = tc.region_meshes(mesh, regions)
    idx = np.argwhere(lab == 9)[0]
    centre = meshes[9].vertices.mean(axis=0)  # the one-voxel region
    np.testing.assert_allclose(centre, apply_affine(A, idx), atol=1e-12)
    corners = np.argwhere(np.ones((2, 2, 2))) - 0.5 + idx
    np.testing.assert_allclose(np.sort(meshes[9].vertices, axis=0),
                               np.sort(apply_affine(A, corners), axis=0), atol=1e-12)


def _oriented_labels():
    lab = wedge()
    lab[2, 3, 4] = 9  # a one-voxel region, to find in space
    return lab


@pytest.mark.parametrize("name", ["flip", "rotation", "mirrored-rotation"])
def test_nifti_in_world_coordinates(tmp_path, name):
    nib = pytest.importorskip("nibabel")
    lab, A = _oriented_labels(), _affines()[name]
    path = tmp_path / "lab.nii.gz"
    nib.save(nib.Nifti1Image(lab.astype(np.int16), A), str(path))
    labels, affine = load_labels(path, affine=True)
    np.testing.assert_allclose(affine, A, atol=1e-6)  # NIfTI stores float32
    mesh, regions = tc.interfaces_from_labels(labels, affine=affine)
    _check_world(mesh, regions, lab, affine)
    # and smoothing keeps every region
    out = tc.smooth(mesh, regions=regions, sweeps=3)
    assert worst_drift(mesh, out, regions) < 1e-12 * 3


def test_nrrd_in_world_coordinates(tmp_path):
    nrrd = pytest.importorskip("nrrd")
    lab, A = _oriented_labels(), _affines()["mirrored-rotation"]
    path = str(tmp_path / "lab.nrrd")
    nrrd.write(path, lab.astype(np.int16), {"space": "left-posterior-superior",
                                            "space directions": A[:3, :3].T,
                                            "space origin": A[:3, 3]})
    labels, affine = load_labels(path, affine=True)
    np.testing.assert_allclose(affine, A, atol=1e-12)
    mesh, regions = tc.interfaces_from_labels(labels, affine=affine)
    _check_world(mesh, regions, lab, affine)


def test_the_origin_is_a_voxel_centre_in_headers_and_a_corner_in_npz(tmp_path):
    nib = pytest.importorskip("nibabel")
    lab = _oriented_labels()
    A = np.diag([2.0, 2.0, 2.0, 1.0])
    A[:3, 3] = (100.0, 0.0, 0.0)
    nib.save(nib.Nifti1Image(lab.astype(np.int16), A), str(tmp_path / "lab.nii"))
    _, spacing, corner = load_labels(tmp_path / "lab.nii")
    np.testing.assert_allclose(spacing, 2.0)
    np.testing.assert_allclose(corner, (99.0, -1.0, -1.0))  # half a voxel before
    np.savez(tmp_path / "lab.npz", labels=lab, spacing=[2.0, 2.0, 2.0], origin=[99, -1, -1])
    labels, affine = load_labels(tmp_path / "lab.npz", affine=True)
    np.testing.assert_allclose(affine, A)
    mesh, _ = tc.interfaces_from_labels(labels, affine=affine)
    assert mesh.vertices.min(axis=0).tolist() == [99.0, -1.0, -1.0]


def test_affine_is_checked():
    with pytest.raises(ValueError, match="4 x 4"):
        tc.interfaces_from_labels(wedge(), affine=np.eye(3))
    with pytest.raises(ValueError, match="singular"):
        tc.interfaces_from_labels(wedge(), affine=np.diag([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="not both"):
        tc.interfaces_from_labels(wedge(), spacing=(2, 2, 2), affine=np.eye(4))
