"""Label volumes in chunks: extraction that agrees with the whole volume, exact regions
across chunks and passes, a Dask cluster with a worker killed, resume after a
truncated chunk file, lazy inputs (zarr, TIFF slices, dask arrays), bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import trimesh_conserve as tc
from trimesh_conserve.regions.chunkfiles import read_chunk
from trimesh_conserve.regions.chunks import chunk_boxes, chunk_interfaces, halo
from _helpers import sigint_as_a_terminal
from test_grains import voronoi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def faces_by_gid(lab, size, offset=0):
    """Every face of a decomposition as (sorted gids, front, back), and the count."""
    shape = lab.shape
    out = []
    for lo, hi in chunk_boxes(shape, size, offset):
        s, e = halo(lo, hi, shape)
        block = lab[s[0]:e[0], s[1]:e[1], s[2]:e[2]]
        v, g, f, r, own = chunk_interfaces(block, s, lo, hi, shape, (1, 1, 1), (0, 0, 0))
        out += [tuple(sorted(g[ff])) + tuple(rr) for ff, rr in zip(f, r)]
    return out


def exact(lab, spacing=(1.0, 1.0, 1.0)):
    labels, counts = np.unique(lab, return_counts=True)
    return {int(k): float(c) * float(np.prod(spacing)) for k, c in zip(labels, counts)}


@pytest.mark.parametrize("case", ["voronoi", "noise"])
def test_chunks_give_the_faces_of_the_whole_volume(case):
    """The chunks' faces partition the mesh of the whole volume, with the same
    vertex ids from every chunk: also where random labels make necks and corners
    where a region touches itself, in chunks smaller than the halo."""
    if case == "voronoi":
        lab, sizes = voronoi(48, 30, 0), [(16, 0), (16, 8), (20, 5)]
    else:
        lab = np.random.default_rng(1).integers(0, 4, (14, 13, 12))
        sizes = [(2, 0), (3, 1), (5, 2)]
    whole = faces_by_gid(lab, max(lab.shape))
    assert len(set(whole)) == len(whole)
    for size, offset in sizes:
        parts = faces_by_gid(lab, size, offset)
        assert len(parts) == len(whole) and set(parts) == set(whole), (size, offset)


def test_staircase_volumes_exact_after_extraction(tmp_path):
    lab = voronoi(48, 30, 3)
    m = tc.smooth_labels(lab, tmp_path / "out", chunks=16, passes=1, sweeps=0,
                         scheduler="sync")
    want = exact(lab)
    assert m["worst_drift"] == 0.0 and len(m["files"]) == 27
    got = tc.region_volumes(str(tmp_path / "out"))
    assert got == want  # staircases on a unit grid: exact sums
    mesh, regions = tc.load_regions(str(tmp_path / "out"))
    whole, _ = tc.interfaces_from_labels(lab)
    assert len(mesh.faces) == len(whole.faces) and len(mesh.vertices) == len(whole.vertices)


def test_every_region_exact_and_closed_after_two_passes(tmp_path):
    lab = voronoi(40, 25, 4)
    spacing = (0.5, 1.0, 2.0)
    m = tc.smooth_labels(lab, tmp_path / "out", chunks=16, passes=2, sweeps=6,
                         spacing=spacing, origin=(1e3, -5.0, 0.0), scheduler="sync")
    want = exact(lab, spacing)
    assert m["worst_drift"] < 2 * 6 * 1e-12
    meshes = tc.region_meshes(str(tmp_path / "out"))
    assert set(meshes) == set(want)
    for k, mesh in meshes.items():  # trimesh's own measure of each stitched grain
        assert mesh.is_watertight, k
        assert mesh.volume == pytest.approx(want[k], rel=2 * 6 * 1e-12)
    # the surfaces moved, also at the seams of the first pass (x = 16, 32)
    mesh, regions = tc.load_regions(str(tmp_path / "out"))
    whole, _ = tc.interfaces_from_labels(lab, spacing=spacing, origin=(1e3, -5.0, 0.0))
    assert np.abs(np.sort(mesh.vertices, axis=0) - np.sort(whole.vertices, axis=0)).max() > 0.1
    moved = np.linalg.norm(mesh.vertices - _matched(whole.vertices, mesh.vertices), axis=1)
    on_seam = np.isclose((mesh.vertices[:, 0] - 1e3) / 0.5 % 16, 0)
    assert (moved[on_seam] > 1e-6).mean() > 0.3
    # one grain read alone, from the files
    k = sorted(want)[3]
    alone = tc.region_meshes(str(tmp_path / "out"), labels=[k])
    assert list(alone) == [k] and alone[k].volume == pytest.approx(want[k], rel=1e-11)


def _matched(before, after):
    """The input position of every output vertex (by nearest input vertex, the
    moves are well under a voxel)."""
    from scipy.spatial import cKDTree

    return before[cKDTree(before).query(after)[1]]


def test_lazy_inputs_zarr_ome_tiff_folder_dask(tmp_path):
    zarr = pytest.importorskip("zarr")
    da = pytest.importorskip("dask.array")
    lab = voronoi(24, 8, 5).astype(np.int32)
    want = exact(lab, (2.0, 2.0, 2.0))
    # OME-Zarr: a group with the multiscales metadata (scale 2, translation of the
    # first voxel's centre 11)
    group = zarr.open_group(str(tmp_path / "v.zarr"), mode="w")
    group.create_array("0", shape=lab.shape, chunks=(8, 8, 8), dtype=lab.dtype)[:] = lab
    group.attrs["multiscales"] = [{"version": "0.4", "axes": [
        {"name": a, "type": "space"} for a in "zyx"], "datasets": [{"path": "0",
        "coordinateTransformations": [{"type": "scale", "scale": [2.0, 2.0, 2.0]},
                                      {"type": "translation",
                                       "translation": [11.0, 11.0, 11.0]}]}]}]
    lazy, spacing, origin = tc.load_labels(str(tmp_path / "v.zarr"))
    assert isinstance(lazy, da.Array) and np.array_equal(lazy.compute(), lab)
    assert np.allclose(spacing, 2.0) and np.allclose(origin, 10.0)
    m = tc.smooth_labels(str(tmp_path / "v.zarr"), tmp_path / "z", chunks=12, sweeps=3,
                         scheduler="sync")
    assert m["spacing"] == [2.0, 2.0, 2.0] and m["origin"] == [10.0, 10.0, 10.0]
    assert {int(k): r["voxel_volume"] for k, r in m["regions"].items()} == want
    assert m["worst_drift"] < 1e-11
    # zarr v2 with plain attributes
    v2 = zarr.open_array(str(tmp_path / "v2.zarr"), mode="w", shape=lab.shape,
                         chunks=(8, 8, 8), dtype=lab.dtype, zarr_format=2)
    v2[:] = lab
    v2.attrs.update({"spacing": [2, 2, 2], "origin": [10, 10, 10]})
    m2 = tc.smooth_labels(str(tmp_path / "v2.zarr"), tmp_path / "z2", chunks=12, sweeps=3,
                          scheduler="sync")
    assert m2["regions"] == m["regions"]
    # a dask array as it is, and a folder of TIFF slices
    m3 = tc.smooth_labels(da.from_array(lab, chunks=8), tmp_path / "d", chunks=12,
                          sweeps=3, spacing=(2, 2, 2), origin=(10, 10, 10), scheduler="sync")
    tifffile = pytest.importorskip("tifffile")
    os.mkdir(tmp_path / "slices")
    for i in range(lab.shape[0]):
        tifffile.imwrite(tmp_path / "slices" / f"s{i:03d}.tif", lab[i])
    assert np.array_equal(tc.load_labels(str(tmp_path / "slices"))[0].compute(), lab)
    m4 = tc.smooth_labels(str(tmp_path / "slices"), tmp_path / "t", chunks=12, sweeps=3,
                          spacing=(2, 2, 2), origin=(10, 10, 10), scheduler="sync")
    for other in (m3, m4):
        assert other["regions"] == m["regions"]
    a, _, _, _ = read_chunk(str(tmp_path / "z" / m["files"][0]["file"]))
    b, _, _, _ = read_chunk(str(tmp_path / "t" / m["files"][0]["file"]))
    assert np.array_equal(a, b)  # the same positions from every kind of input
    lazy_npy = tc.load_labels(_save(tmp_path, lab), lazy=True)[0]
    assert isinstance(lazy_npy, da.Array) and np.array_equal(lazy_npy.compute(), lab)


def _save(tmp_path, lab):
    p = str(tmp_path / "lab.npy")
    np.save(p, lab)
    return p


def test_bad_input_and_folders(tmp_path):
    lab = voronoi(12, 4, 0)
    with pytest.raises(ValueError, match="3-D"):
        tc.smooth_labels(lab[0], tmp_path / "a", scheduler="sync")
    with pytest.raises(ValueError, match="chunks"):
        tc.smooth_labels(lab, tmp_path / "a", chunks=1, scheduler="sync")
    with pytest.raises(ValueError, match="region method"):
        tc.smooth_labels(lab, tmp_path / "a", method="bilateral", scheduler="sync")
    with pytest.raises(ValueError, match="outside"):  # found in a chunk: nothing left
        tc.smooth_labels(np.full((4, 4, 4), -1), tmp_path / "b", scheduler="sync")
    assert not (tmp_path / "b").exists()
    with pytest.raises(ValueError, match="relax"):  # options checked before any file
        tc.smooth_labels(lab, tmp_path / "b", relax=5, scheduler="sync")
    assert not (tmp_path / "b").exists()
    with pytest.raises(ValueError, match="cannot write a mesh with regions as .stl"):
        tc.smooth_labels(lab, tmp_path / "grains.stl", scheduler="sync")
    with pytest.raises(ValueError, match="does not exist"):
        tc.smooth_labels(lab, tmp_path / "no" / "where", scheduler="sync")
    out = tmp_path / "c"
    tc.smooth_labels(lab, out, chunks=6, sweeps=1, scheduler="sync")
    with pytest.raises(ValueError, match="finished run"):
        tc.smooth_labels(lab, out, chunks=6, sweeps=1, scheduler="sync")
    tc.smooth_labels(lab, out, chunks=6, sweeps=2, scheduler="sync", overwrite=True)
    assert json.loads((out / "manifest.json").read_text())["sweeps"] == 2
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="not empty"):
        tc.smooth_labels(lab, tmp_path / "mine", scheduler="sync", overwrite=True)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    with pytest.raises(ValueError, match="not a folder of chunks"):
        tc.region_volumes(str(tmp_path / "mine"))


def _job(tmp_path, out, extra="", slow=False):
    """A script that runs a chunked job in its own process (sync: deterministic);
    ``slow``: every chunk of pass 2 then takes 0.3 s more (the same result), so that
    a Ctrl-C sent once its first records are written lands before the job ends."""
    script = tmp_path / ("slow.py" if slow else "job.py")
    script.write_text(
        "import sys, time, numpy as np\n"
        f"sys.path.insert(0, {os.path.join(ROOT, 'tests')!r})\n"
        "import trimesh_conserve as tc\n"
        "from trimesh_conserve.batch import chunked\n"
        "from test_grains import voronoi\n"
        + ("run = chunked.run_chunk\n"
           "def slow(spec):\n"
           "    rec = run(spec)\n"
           "    if spec['pass'] == 2:\n"
           "        time.sleep(0.3)\n"
           "    return rec\n"
           "chunked.run_chunk = slow\n" if slow else "")
        + "lab = voronoi(36, 20, 6)\n"
        f"tc.smooth_labels(lab, {str(out)!r}, chunks=12, passes=2, sweeps=4, "
        f"scheduler='sync'{extra})\n")
    return [sys.executable, str(script)]


def test_resume_after_ctrl_c_redoes_a_truncated_chunk(tmp_path):
    ref = tmp_path / "ref"
    subprocess.run(_job(tmp_path, ref), check=True, cwd=ROOT)
    out = tmp_path / "out"
    p = subprocess.Popen(_job(tmp_path, out, slow=True), cwd=ROOT, stderr=subprocess.PIPE,
                         text=True, preexec_fn=sigint_as_a_terminal)
    records = out / ".work" / "records-2"
    deadline = time.time() + 120
    while time.time() < deadline and not (records.exists() and len(os.listdir(records)) >= 3):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode != 0 and not (out / "manifest.json").exists()
    done = sorted(f for f in os.listdir(out) if f.endswith(".ply"))
    assert done  # some of pass 2 written, whole (atomic writes: no partial names)
    assert not [f for f in os.listdir(out) if "partial" in f or f.startswith(".tmp")]
    victim = out / done[0]
    data = victim.read_bytes()
    victim.write_bytes(data[:len(data) // 2])  # a chunk file cut short
    with pytest.raises(ValueError, match="truncated"):
        read_chunk(str(victim))
    with pytest.raises(ValueError, match="unfinished run"):
        tc.smooth_labels(voronoi(36, 20, 6), out, chunks=12, passes=2, sweeps=4,
                         scheduler="sync")
    with pytest.raises(ValueError, match="other settings"):
        tc.smooth_labels(voronoi(36, 20, 6), out, chunks=12, passes=2, sweeps=5,
                         scheduler="sync", resume=True)
    subprocess.run(_job(tmp_path, out, ", resume=True"), check=True, cwd=ROOT)
    m = json.loads((out / "manifest.json").read_text())
    assert 0 < m["resumed_chunks"] < sum(m["chunks_per_pass"])
    assert not (out / ".work").exists()
    for f in json.loads((ref / "manifest.json").read_text())["files"]:
        a, b = read_chunk(str(ref / f["file"])), read_chunk(str(out / f["file"]))
        for x, y in zip(a, b):
            assert np.array_equal(x, y), f["file"]  # as if never stopped


def test_a_dask_cluster_with_a_worker_killed(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    lab = voronoi(48, 40, 7)
    want = exact(lab)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        import threading

        def kill_one():  # once the first chunk files are there, one worker dies
            folder = tmp_path / "out" / ".work" / "pass-1"
            deadline = time.time() + 60
            while time.time() < deadline:
                if folder.exists() and len([f for f in os.listdir(folder)
                                            if f.endswith(".ply")]) >= 2:
                    break
                time.sleep(0.02)
            os.kill(pids[0], signal.SIGKILL)

        t = threading.Thread(target=kill_one)
        t.start()
        m = tc.smooth_labels(lab, tmp_path / "out", chunks=16, passes=2, sweeps=4,
                             scheduler=client)
        t.join()
    assert m["worst_drift"] < 1e-11
    got = tc.region_volumes(str(tmp_path / "out"))
    for k in want:
        assert got[k] == pytest.approx(want[k], rel=1e-11)
    meshes = tc.region_meshes(str(tmp_path / "out"))
    assert all(x.is_watertight for x in meshes.values())


def test_command_line_on_a_zarr_store(tmp_path):
    zarr = pytest.importorskip("zarr")
    lab = voronoi(24, 10, 8).astype(np.int32)
    zarr.save_array(str(tmp_path / "big.zarr"), lab)
    rep = tmp_path / "rep.json"
    cmd = [sys.executable, "-m", "trimesh_conserve.cli", "labels", str(tmp_path / "big.zarr"),
           str(tmp_path / "out"), "--chunks", "12", "--sweeps", "3", "--report", str(rep),
           "--scheduler", "sync"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "worst relative drift" in proc.stdout and "chunks of 12x12x12" in proc.stdout
    m = json.loads(rep.read_text())["files"][0]
    assert m["n_regions"] == 10 and m["worst_drift"] < 1e-11
    again = subprocess.run(cmd[:-4] + cmd[-2:], capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 2 and "finished run" in again.stderr
    info = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", "info",
                           str(tmp_path / "big.zarr")], capture_output=True, text=True,
                          cwd=ROOT)
    assert "24x24x24" in info.stdout and "chunks" in info.stdout


def test_one_mesh_file_when_it_fits(tmp_path):
    lab = voronoi(24, 8, 1)
    out = tmp_path / "grains.ply"
    m = tc.smooth_labels(lab, out, chunks=12, sweeps=3, scheduler="sync")
    assert m["output"] == str(out) and not (tmp_path / "grains.ply.chunks").exists()
    mesh, regions = tc.load_regions(str(out))
    want = exact(lab)
    got = tc.region_volumes(mesh, regions)
    assert all(got[k] == pytest.approx(want[k], rel=1e-12) for k in want)
    with pytest.raises(ValueError, match="exists"):
        tc.smooth_labels(lab, out, chunks=12, sweeps=3, scheduler="sync")


def test_every_binary_2x2x3_volume_gives_watertight_exact_regions():
    """Every grain closed, whatever the labels: all 4096 two-label 2x2x3 volumes
    (necks on both sides of one quad once left an edge with four faces)."""
    bad = []
    for bits in range(4096):
        lab = np.array([(bits >> i) & 1 for i in range(12)]).reshape(2, 2, 3)
        mesh, regions = tc.interfaces_from_labels(lab)
        want = exact(lab)
        for k, m in tc.region_meshes(mesh, regions).items():
            if not m.is_watertight or abs(m.volume - want[k]) > 1e-12:
                bad.append(bits)
    assert not bad, bad[:10]


def test_random_labels_in_chunks_stay_watertight(tmp_path):
    lab = np.random.default_rng(3).integers(0, 4, (12, 11, 10))
    tc.smooth_labels(lab, tmp_path / "out", chunks=5, passes=2, sweeps=3, scheduler="sync")
    want = exact(lab)
    for k, m in tc.region_meshes(str(tmp_path / "out")).items():
        assert m.is_watertight, k
        assert m.volume == pytest.approx(want[k], rel=1e-11)
