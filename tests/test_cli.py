import json
import re
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SAMPLES = os.path.join(ROOT, "sample_meshes")


def run(*args, check=True, **kwargs):
    proc = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=ROOT, **kwargs)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_version_and_help():
    out = run("--version").stdout
    assert "trimesh-conserve" in out
    for cmd in ("smooth", "batch", "info", "demo"):
        assert "usage" in run(cmd, "--help").stdout


def test_demo_prints_the_table():
    out = run("demo", "--sweeps", "5").stdout
    for name in ("noisy_icosphere", "voxel_ball", "pixel_disk", "noisy_polyline"):
        assert name in out
    rows = [line for line in out.splitlines() if line.startswith(("noisy", "voxel", "pixel"))]
    assert len(rows) == 6
    for r in rows:
        # the relative drift column is the one number in scientific notation
        drift = re.findall(r"\s(\d\.\de[+-]\d\d)\s", r)
        assert len(drift) == 1, r
        assert float(drift[0]) < 1e-12


@pytest.fixture
def samples_dir(tmp_path):
    import shutil

    d = tmp_path / "in"
    d.mkdir()
    for name in ("noisy_icosphere.ply", "voxel_ball.ply", "noisy_box.ply", "pixel_disk.dxf"):
        shutil.copy(os.path.join(SAMPLES, name), d / name)
    return d


def _volume(path):
    import trimesh

    return trimesh.load(str(path), force="mesh").volume


def test_smooth_a_mesh_with_a_report(tmp_path, samples_dir):
    src = samples_dir / "voxel_ball.ply"
    out = tmp_path / "ball.ply"
    rep = tmp_path / "report.json"
    before = src.read_bytes()
    proc = run("smooth", str(src), str(out), "--method", "tsur", "--sweeps", "8",
               "--report", str(rep))
    assert "relative drift" in proc.stdout
    assert src.read_bytes() == before  # the input is untouched
    assert abs(_volume(out) / _volume(src) - 1) < 1e-12
    r = json.loads(rep.read_text())["files"][0]
    for key in ("input", "output", "status", "error", "method", "options", "vertices",
                "faces", "before", "after", "drift", "roughness_before",
                "roughness_after", "rejected", "seconds"):
        assert key in r
    assert r["status"] == "ok" and r["method"] == "tsur" and r["sweeps_done"] == 8
    assert r["drift"] < 1e-12 and r["roughness_after"] < r["roughness_before"]
    assert len(r["history"]) == 8
    # nothing but the output and the report was written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.ply", "in", "report.json"]


def test_smooth_a_drawing(tmp_path, samples_dir):
    out = tmp_path / "disk.dxf"
    run("smooth", str(samples_dir / "pixel_disk.dxf"), str(out), "--sweeps", "10")
    import trimesh

    a = trimesh.load(str(samples_dir / "pixel_disk.dxf")).area
    b = trimesh.load(str(out)).area
    assert abs(b / a - 1) < 1e-9  # DXF stores coordinates as text


def test_smooth_refuses_to_overwrite(tmp_path, samples_dir):
    src = samples_dir / "noisy_box.ply"
    before = src.read_bytes()
    proc = run("smooth", str(src), str(src), check=False)
    assert proc.returncode != 0 and "refusing to overwrite" in proc.stderr
    assert src.read_bytes() == before
    out = tmp_path / "box.ply"
    out.write_bytes(b"keep me")
    proc = run("smooth", str(src), str(out), check=False)
    assert proc.returncode != 0 and "--overwrite" in proc.stderr
    assert out.read_bytes() == b"keep me"
    run("smooth", str(src), str(out), "--overwrite")
    assert out.read_bytes() != b"keep me"


def test_smooth_bad_input_is_a_clear_error(tmp_path):
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nthis is not a ply file")
    proc = run("smooth", str(bad), str(tmp_path / "o.ply"), check=False)
    assert proc.returncode == 1
    assert "broken.ply" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o.ply").exists()


def test_info_closed_and_open(tmp_path, samples_dir):
    import trimesh

    out = run("info", str(samples_dir / "voxel_ball.ply"), "--json").stdout
    info = json.loads(out)
    assert info["watertight"] and info["boundary_edges"] == 0 and info["bodies"] == 1
    assert info["volume"] == pytest.approx(1064.0)
    assert "volume-edge" in info["conserving_methods"] and info["winding_consistent"]
    m = trimesh.creation.icosphere(2)
    keep = m.triangles_center[:, 2] > 0
    half = trimesh.Trimesh(m.vertices, m.faces[keep])
    path = tmp_path / "half.ply"
    half.export(str(path))
    info = json.loads(run("info", str(path), "--json").stdout)
    assert not info["watertight"] and info["boundary_edges"] > 0
    assert info["volume"] is None and "open surface" in info["note"]
    text = run("info", str(samples_dir / "pixel_disk.dxf")).stdout
    assert "closed loops" in text and "area-edge" in text


def _write_corrupt(d):
    (d / "corrupt.stl").write_bytes(b"solid nothing\n facet garbage\n")


def test_batch_with_a_corrupt_file_and_resume(tmp_path, samples_dir):
    _write_corrupt(samples_dir)
    out = tmp_path / "out"
    rep = tmp_path / "batch.json"
    proc = run("batch", str(samples_dir), "--out-dir", str(out), "--jobs", "2",
               "--sweeps", "5", "--report", str(rep), check=False)
    assert proc.returncode == 1  # one file failed
    report = json.loads(rep.read_text())
    status = {os.path.basename(r["input"]): r["status"] for r in report["files"]}
    assert status.pop("corrupt.stl") == "failed"
    assert set(status.values()) == {"ok"} and len(status) == 4
    failed = [r for r in report["files"] if r["status"] == "failed"][0]
    assert "corrupt.stl" in failed["error"] or failed["error"]
    for r in report["files"]:
        if r["status"] == "ok":
            assert r["drift"] < 1e-12
            assert os.path.exists(r["output"])
    assert not os.path.exists(out / "corrupt.stl")
    assert not [p for p in os.listdir(out) if p.startswith(".tmp")]
    stamps = {p: os.path.getmtime(out / p) for p in os.listdir(out)}
    # resume: the finished outputs are skipped, the failure is tried again
    proc = run("batch", str(samples_dir), "--out-dir", str(out), "--resume", "--jobs", "1",
               "--report", str(tmp_path / "again.json"), check=False)
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["skipped"] == 4 and again["failed"] == 1
    assert {p: os.path.getmtime(out / p) for p in os.listdir(out)} == stamps
    # without --resume or --overwrite the existing outputs are refused
    proc = run("batch", str(samples_dir / "noisy_box.ply"), "--out-dir", str(out), check=False)
    assert proc.returncode == 1 and "refusing to overwrite" in proc.stdout


def test_batch_globs_and_plots(tmp_path, samples_dir):
    pytest.importorskip("matplotlib")
    out = tmp_path / "out"
    png = tmp_path / "batch.png"
    run("batch", str(samples_dir / "*.ply"), "--out-dir", str(out), "--jobs", "1",
        "--sweeps", "3", "--plot", str(png), "--quiet")
    assert sorted(os.listdir(out)) == ["noisy_box.ply", "noisy_icosphere.ply", "voxel_ball.ply"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    surf = tmp_path / "surface.png"
    rep = tmp_path / "surface.json"
    run("smooth", str(samples_dir / "noisy_box.ply"), str(tmp_path / "b.ply"), "--plot",
        str(surf), "--quiet", "--report", str(rep))
    assert surf.stat().st_size > 10000
    rec = json.loads(rep.read_text())["files"][0]
    rough = [h["roughness"] for h in rec["history"]]  # recorded per sweep for the plot
    assert len(rough) == rec["sweeps_done"] >= 2 and rough[-1] < rec["roughness_before"]
    # no --method: a noisy scan gets the denoiser, and the report says so
    assert rec["method"] == "bilateral" and "denoiser" in rec["chosen"]
    curve = tmp_path / "curve.png"
    run("smooth", str(samples_dir / "pixel_disk.dxf"), str(tmp_path / "d.dxf"), "--plot",
        str(curve), "--quiet")
    assert curve.stat().st_size > 10000


def test_no_progress_bars_when_not_a_terminal(tmp_path, samples_dir):
    proc = run("batch", str(samples_dir), "--out-dir", str(tmp_path / "o"), "--jobs", "1",
               "--sweeps", "2")
    assert "it/s" not in proc.stderr and "file/s" not in proc.stderr
    assert proc.stderr == ""


def test_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    import trimesh

    from trimesh_conserve import io

    mesh = trimesh.creation.icosphere(1)
    target = tmp_path / "out.ply"

    def broken(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(io, "export_files", broken)
    with pytest.raises(KeyboardInterrupt):
        io.write_atomic(mesh, target)
    assert list(tmp_path.iterdir()) == []


def test_ply_keeps_float64(tmp_path):
    import trimesh

    from trimesh_conserve import io

    rng = np.random.default_rng(0)
    m = trimesh.creation.icosphere(2)
    m = trimesh.Trimesh(m.vertices + rng.normal(scale=1e-3, size=m.vertices.shape), m.faces,
                        process=False)
    io.write_atomic(m, tmp_path / "m.ply")
    back = trimesh.load(str(tmp_path / "m.ply"), force="mesh", process=False)
    assert np.array_equal(back.vertices, m.vertices)
    assert np.array_equal(back.faces, m.faces)


def test_batch_on_a_dask_cluster_matches_the_local_run(tmp_path, samples_dir):
    distributed = pytest.importorskip("dask.distributed")
    local = tmp_path / "local"
    run("batch", str(samples_dir), "--out-dir", str(local), "--jobs", "1", "--sweeps", "4")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    try:
        remote = tmp_path / "remote"
        rep = tmp_path / "dask.json"
        run("batch", str(samples_dir), "--out-dir", str(remote), "--scheduler",
            cluster.scheduler_address, "--sweeps", "4", "--report", str(rep))
        report = json.loads(rep.read_text())
        assert report["scheduler"] == cluster.scheduler_address
        assert report["succeeded"] == 4
    finally:
        cluster.close()
    assert sorted(os.listdir(local)) == sorted(os.listdir(remote))
    import trimesh

    for name in os.listdir(local):
        if name.endswith(".dxf"):
            # trimesh's DXF writer puts a Python object id in the file: compare geometry
            a, b = trimesh.load(str(local / name)), trimesh.load(str(remote / name))
            assert np.array_equal(a.vertices, b.vertices), name
        else:
            assert (local / name).read_bytes() == (remote / name).read_bytes(), name


def test_unreachable_scheduler_is_a_clear_error(tmp_path, samples_dir):
    pytest.importorskip("dask.distributed")
    proc = run("batch", str(samples_dir), "--out-dir", str(tmp_path / "o"), "--scheduler",
               "tcp://127.0.0.1:9", check=False)
    assert proc.returncode == 2 and "cannot connect" in proc.stderr


def test_an_interrupted_folder_probe_leaves_no_partial_file(tmp_path, monkeypatch):
    """Ctrl-C while the output folder is probed (a batch run with one job checks it in
    the main process) leaves no temporary file; and the end of a run removes the
    process's own partial files, which no other check would (its pid is alive)."""
    from trimesh_conserve import atomic

    close = os.close

    def interrupted(fd):  # the probe's descriptor closed, then Ctrl-C
        close(fd)
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "close", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic.check_writable(str(tmp_path))
    monkeypatch.undo()
    assert os.listdir(tmp_path) == []
    own = tmp_path / f".s00.ply.abc123.{os.getpid()}{atomic.PARTIAL_SUFFIX}"
    own.write_bytes(b"partial")
    assert atomic.remove_stale_partials(str(tmp_path)) == []  # a live writer's: kept
    assert atomic.remove_stale_partials(str(tmp_path), own=True) == [str(own)]
    assert os.listdir(tmp_path) == []
