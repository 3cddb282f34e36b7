"""
The command line as users meet it when things go wrong: clashing names, killed
workers, Ctrl-C, a killed parent, reports and folders that cannot be written,
attributes a format cannot keep, and misleading quantities. Run as subprocesses.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import trimesh

from _helpers import noisy_sphere, open_hemisphere, sigint_as_a_terminal

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
LINUX = sys.platform.startswith("linux") and os.path.isdir("/proc/self")
CMD = [sys.executable, "-m", "trimesh_conserve.cli"]


def run(*args, cwd=ROOT, **kwargs):
    return subprocess.run(CMD + list(args), capture_output=True, text=True, cwd=cwd,
                          **kwargs)


def one_line_error(proc):
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert err.startswith("trimesh-conserve: "), err
    return err


def write(mesh, path):
    path = str(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    mesh.export(path)
    return path


def slow_inputs(folder, n, subdivisions=4):
    """Files that take a worker a while (with --sweeps 300) to smooth."""
    m = noisy_sphere(subdivisions, 0.1)
    return [write(m, folder / f"s{i:02d}.ply") for i in range(n)]


def children(pid):
    """Worker processes of ``pid`` (multiprocessing spawn children)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read()
        except OSError:
            continue
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(d))
    return out


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_for(cond, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.05)
    return False


# ------------------------------------------------------------------ 1. names

def test_clashing_names_mirror_the_input_folders(tmp_path):
    a = write(noisy_sphere(2, seed=1), tmp_path / "a" / "x.ply")
    b = write(noisy_sphere(2, seed=2), tmp_path / "b" / "x.ply")
    c = write(noisy_sphere(2, seed=3), tmp_path / "c" / "x-1.ply")
    out = tmp_path / "o"
    proc = run("batch", a, b, c, "--out-dir", str(out), "--report", str(tmp_path / "r.json"),
               "--sweeps", "2")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    outputs = [r["output"] for r in report["files"]]
    assert len(set(outputs)) == 3
    for src, rec in zip((a, b, c), report["files"]):
        assert rec["input"] == src and rec["status"] == "ok"
        rel = os.path.relpath(src, tmp_path)
        assert os.path.samefile(rec["output"], out / rel)
        # every output is the smoothing of its own input
        assert trimesh.load(rec["output"]).volume == pytest.approx(
            trimesh.load(src).volume, rel=1e-12)


# ------------------------------------------------------------- 2. killed worker

@pytest.mark.skipif(not LINUX, reason="finds the workers in /proc")
def test_a_killed_worker_is_a_failed_file_and_the_rest_go_on(tmp_path):
    files = slow_inputs(tmp_path / "in", 6)
    rep = tmp_path / "r.json"
    p = subprocess.Popen(CMD + ["batch", str(tmp_path / "in"), "--out-dir",
                                str(tmp_path / "out"), "--jobs", "2", "--sweeps", "300",
                                "--report", str(rep)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert wait_for(lambda: len(children(p.pid)) == 2)
    # both are busy once the first output is there and measured (tasks take seconds)
    assert wait_for(lambda: os.path.exists(tmp_path / "out") and any(
        n.endswith(".ply") for n in os.listdir(tmp_path / "out")))
    time.sleep(0.5)
    os.kill(children(p.pid)[0], signal.SIGKILL)  # what the out-of-memory killer does
    out, err = p.communicate(timeout=300)
    assert p.returncode == 1, err
    assert "Traceback" not in err
    report = json.loads(rep.read_text())
    status = [r["status"] for r in report["files"]]
    assert status.count("failed") == 1 and status.count("ok") == len(files) - 1
    dead = next(r for r in report["files"] if r["status"] == "failed")
    assert "worker died" in dead["error"] and "signal 9" in dead["error"]
    if os.path.exists(dead["output"]):  # killed between writing and reporting
        assert "had written the output" in dead["error"]


# ------------------------------------------------------------ 3. report path

def test_report_path_is_checked_before_any_work(tmp_path):
    src = write(noisy_sphere(2), tmp_path / "in" / "a.ply")
    out = tmp_path / "out"
    proc = run("batch", src, "--out-dir", str(out), "--report",
               str(tmp_path / "missing" / "r.json"))
    assert proc.returncode == 2
    assert "does not exist" in one_line_error(proc)
    assert not out.exists()  # nothing was done
    proc = run("smooth", src, str(tmp_path / "o.ply"), "--report",
               str(tmp_path / "missing" / "r.json"))
    assert proc.returncode == 2 and not (tmp_path / "o.ply").exists()
    (tmp_path / "r.json").write_text("{}")
    proc = run("batch", src, "--out-dir", str(out), "--report", str(tmp_path / "r.json"))
    assert proc.returncode == 2 and "--resume" in one_line_error(proc)
    assert not out.exists()
    if LINUX:  # a folder nobody can write to, not even root
        proc = run("batch", src, "--out-dir", str(out), "--report", "/proc/r.json")
        assert proc.returncode == 2 and "not writable" in one_line_error(proc)
        assert not out.exists()


def test_resume_merges_the_report_and_keeps_the_first_results(tmp_path):
    a = write(noisy_sphere(2, seed=1), tmp_path / "in" / "a.ply")
    write(noisy_sphere(2, seed=2), tmp_path / "in" / "b.ply")
    out, rep = tmp_path / "out", tmp_path / "r.json"
    assert run("batch", a, "--out-dir", str(out), "--report", str(rep)).returncode == 0
    first = json.loads(rep.read_text())["files"][0]
    # the README's rerun: the same command with --resume and more inputs
    proc = run("batch", str(tmp_path / "in"), "--out-dir", str(out), "--report", str(rep),
               "--resume")
    assert proc.returncode == 0, proc.stderr
    files = json.loads(rep.read_text())["files"]
    assert [os.path.basename(r["input"]) for r in files] == ["a.ply", "b.ply"]
    assert files[0]["resumed"] and files[0]["status"] == "ok"
    assert files[0]["drift"] == first["drift"] and files[0]["after"] == first["after"]
    assert files[1]["status"] == "ok" and not files[1].get("resumed")


# ----------------------------------------------------- 4. read-only, Ctrl-C

@pytest.mark.skipif(not LINUX, reason="/proc is a folder nobody can create files in")
def test_unwritable_out_dir_is_one_line(tmp_path):
    src = write(noisy_sphere(2), tmp_path / "a.ply")
    for target in ("/proc/self/tc-out", "/proc"):
        proc = run("batch", src, "--out-dir", target)
        assert proc.returncode == 2
        assert "output folder" in one_line_error(proc)


@pytest.mark.skipif(not LINUX, reason="finds the workers in /proc")
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_stops_promptly_with_a_partial_report(tmp_path, jobs):
    slow_inputs(tmp_path / "in", 6)
    rep, out = tmp_path / "r.json", tmp_path / "out"
    p = subprocess.Popen(CMD + ["batch", str(tmp_path / "in"), "--out-dir", str(out),
                                "--jobs", jobs, "--sweeps", "300", "--report", str(rep),
                                # the method given: the default's choice cross-validates
                                # with bilateral, whose first compile would be timed here
                                "--method", "lowpass"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                         preexec_fn=sigint_as_a_terminal)
    assert wait_for(lambda: out.exists() and any(n.endswith(".ply") for n in os.listdir(out)))
    time.sleep(0.5)  # its record is sent
    workers = children(p.pid)
    p.send_signal(signal.SIGINT)
    t0 = time.time()
    _, err = p.communicate(timeout=60)
    assert time.time() - t0 < 5.0
    assert p.returncode == 130
    assert "Traceback" not in err and "interrupted" in err
    report = json.loads(rep.read_text())
    assert report["interrupted"]
    done = [r for r in report["files"] if r["status"] == "ok"]
    assert done and any(r["status"] == "interrupted" for r in report["files"])
    written = {os.path.basename(r["output"]) for r in report["files"]
               if r["status"] == "ok" or "written" in r.get("note", "")}
    assert sorted(os.listdir(out)) == sorted(written)
    assert all(os.path.exists(r["output"]) for r in done)
    assert wait_for(lambda: not any(alive(w) for w in workers), 5.0)


# -------------------------------------------------- 5. the main process killed

@pytest.mark.skipif(not LINUX, reason="finds the workers in /proc")
def test_workers_die_with_a_killed_parent_and_leftovers_are_cleaned(tmp_path):
    slow_inputs(tmp_path / "in", 4)
    out = tmp_path / "out"
    p = subprocess.Popen(CMD + ["batch", str(tmp_path / "in"), "--out-dir", str(out),
                                "--jobs", "2", "--sweeps", "300"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    assert wait_for(lambda: len(children(p.pid)) == 2)
    workers = children(p.pid)
    time.sleep(1.0)
    p.kill()
    p.wait()
    assert wait_for(lambda: not any(alive(w) for w in workers), 5.0)
    # what a write killed half-way leaves: a partial file of a dead process
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = out / f".s00.ply.abc123.{dead}.tc-partial"
    stale.write_bytes(b"partial")
    proc = run("batch", str(tmp_path / "in"), "--out-dir", str(out), "--resume",
               "--sweeps", "1")
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists()
    assert sorted(os.listdir(out)) == [f"s{i:02d}.ply" for i in range(4)]
    # a partial file is never an input
    stale.write_bytes(b"partial")
    proc = run("batch", str(out), "--out-dir", str(tmp_path / "again"), "--sweeps", "1")
    assert proc.returncode == 0 and proc.stdout.count("ok ") == 4


# ------------------------------------------------------------------ 6. modes

@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_outputs_get_the_mode_of_a_normal_write(tmp_path):
    src = write(noisy_sphere(2), tmp_path / "a.ply")
    for umask in (0o022, 0o002):
        out = tmp_path / f"o{umask:o}.ply"
        rep = tmp_path / f"r{umask:o}.json"
        proc = subprocess.run(
            ["sh", "-c", f"umask {umask:03o} && exec \"$@\"", "sh", *CMD, "smooth", src,
             str(out), "--report", str(rep)], capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        for f in (out, rep):
            assert os.stat(f).st_mode & 0o777 == 0o666 & ~umask


# ------------------------------------------------------- 7. what files hold

def test_ply_properties_and_colours_survive(tmp_path):
    m = noisy_sphere(2)
    m.visual.vertex_colors = np.column_stack((np.arange(len(m.vertices)) % 256,
                                              np.full((len(m.vertices), 3), 200)))
    m.vertex_attributes["quality"] = np.linspace(0, 1, len(m.vertices))
    m.face_attributes["label"] = (np.arange(len(m.faces)) % 5).astype(np.int32)
    src = tmp_path / "a.ply"
    src.write_bytes(m.export(file_type="ply"))
    out = tmp_path / "b.ply"
    proc = run("smooth", str(src), str(out), "--sweeps", "3")
    assert proc.returncode == 0, proc.stderr
    a = trimesh.load(str(src), process=False)
    b = trimesh.load(str(out), process=False)
    assert not np.allclose(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.visual.vertex_colors, b.visual.vertex_colors)
    ra, rb = a.metadata["_ply_raw"], b.metadata["_ply_raw"]
    np.testing.assert_array_equal(ra["vertex"]["data"]["quality"],
                                  rb["vertex"]["data"]["quality"])
    np.testing.assert_array_equal(ra["face"]["data"]["label"], rb["face"]["data"]["label"])
    assert b.vertices.dtype == np.float64 and rb["vertex"]["properties"]["x"] == "<f8"
    # a format that cannot keep them says so
    proc = run("smooth", str(src), str(tmp_path / "c.stl"), "--report",
               str(tmp_path / "r.json"))
    assert proc.returncode == 0
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert any("colours" in x for x in rec["lost"])
    assert any("quality" in x for x in rec["lost"])
    assert "warning" in proc.stdout


def test_face_colours_and_uvs_survive_a_ply(tmp_path):
    m = noisy_sphere(2)
    m.visual.face_colors = np.column_stack((np.arange(len(m.faces)) % 256,
                                            np.full((len(m.faces), 3), 90)))
    src = tmp_path / "f.ply"
    src.write_bytes(m.export(file_type="ply"))
    assert run("smooth", str(src), str(tmp_path / "g.ply")).returncode == 0
    b = trimesh.load(str(tmp_path / "g.ply"), process=False)
    np.testing.assert_array_equal(b.visual.face_colors, m.visual.face_colors)
    u = noisy_sphere(2)
    uv = np.random.default_rng(0).random((len(u.vertices), 2))
    u.visual = trimesh.visual.TextureVisuals(uv=uv)
    src = tmp_path / "u.ply"
    src.write_bytes(u.export(file_type="ply"))
    assert run("smooth", str(src), str(tmp_path / "v.ply")).returncode == 0
    b = trimesh.load(str(tmp_path / "v.ply"), process=False)
    np.testing.assert_allclose(b.visual.uv, uv, atol=1e-12)


def test_obj_output_writes_the_material_it_names(tmp_path):
    src = os.path.join(ROOT, "sample_meshes", "seam_sphere.obj")
    for name in ("one.obj", "two.obj"):
        assert run("smooth", src, str(tmp_path / name), "--sweeps", "2").returncode == 0
    for name in ("one.obj", "two.obj"):
        text = (tmp_path / name).read_text()
        libs = [line.split(None, 1)[1].strip() for line in text.splitlines()
                if line.startswith("mtllib")]
        for lib in libs:
            mtl = tmp_path / lib
            assert mtl.exists(), lib
            for line in mtl.read_text().splitlines():
                if line.strip().startswith("map_"):
                    assert (tmp_path / line.split()[-1]).exists()
        back = trimesh.load(str(tmp_path / name))
        assert len(back.visual.uv) == len(back.vertices)


def test_glb_scene_comes_back_as_a_scene(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(noisy_sphere(2, seed=1), geom_name="left", node_name="left_node")
    moved = np.eye(4)
    moved[:3, 3] = [4, 0, 0]
    scene.add_geometry(noisy_sphere(2, seed=2), geom_name="right", node_name="right_node",
                       transform=moved)
    src = tmp_path / "s.glb"
    src.write_bytes(scene.export(file_type="glb"))
    out = tmp_path / "t.glb"
    proc = run("smooth", str(src), str(out), "--report", str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    back = trimesh.load(str(out))
    orig = trimesh.load(str(src))
    assert isinstance(back, trimesh.Scene)
    assert sorted(back.geometry) == sorted(orig.geometry) == ["left", "right"]
    assert set(back.graph.nodes_geometry) == set(orig.graph.nodes_geometry)
    np.testing.assert_allclose(back.graph["right_node"][0], moved)
    for name in ("left", "right"):
        assert not np.allclose(back.geometry[name].vertices, orig.geometry[name].vertices)
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert rec["kind"] == "scene" and sorted(rec["parts"]) == ["left", "right"]
    assert rec["drift_in_memory"] < 1e-13
    # a scene is not silently merged into one mesh
    proc = run("smooth", str(src), str(tmp_path / "t.ply"))
    assert proc.returncode == 1 and "scene" in one_line_error(proc)


# -------------------------------------------------------- 8. resume in place

def test_resume_into_the_input_folder_is_refused(tmp_path):
    write(noisy_sphere(2), tmp_path / "in" / "a.ply")
    proc = run("batch", str(tmp_path / "in"), "--out-dir", str(tmp_path / "in"), "--resume")
    assert proc.returncode == 2 and "--resume" in one_line_error(proc)
    proc = run("batch", str(tmp_path / "in"), "--out-dir", str(tmp_path / "in"))
    assert proc.returncode == 2 and "--overwrite" in one_line_error(proc)


# ---------------------------------------------------------------- 9. links

@pytest.mark.skipif(not hasattr(os, "symlink") or os.name != "posix", reason="symlinks")
def test_links_do_not_repeat_a_file(tmp_path):
    write(noisy_sphere(2), tmp_path / "d" / "a.ply")
    os.makedirs(tmp_path / "d" / "sub")
    os.symlink("..", tmp_path / "d" / "sub" / "up")
    os.symlink(tmp_path / "d" / "a.ply", tmp_path / "d" / "alias.ply")
    proc = run("batch", str(tmp_path / "d" / "**" / "*.ply"), "--out-dir",
               str(tmp_path / "o"), "--report", str(tmp_path / "r.json"), "--sweeps", "1")
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads((tmp_path / "r.json").read_text())["files"]) == 1


# ------------------------------------------------------- 10. open surfaces

def test_open_surface_reports_the_conserved_cone_volume(tmp_path):
    src = write(open_hemisphere(), tmp_path / "h.ply")
    proc = run("smooth", src, str(tmp_path / "o.ply"), "--sweeps", "10", "--report",
               str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert rec["quantity"] == "cone volume" and len(rec["apex"]) == 3
    assert rec["drift"] < 1e-12
    # trimesh's own volume is an extra, labelled as not conserved
    assert {"trimesh_volume_before", "trimesh_volume_after"} <= set(rec)
    assert "not conserved" in rec["trimesh_volume_note"]
    assert "cone volume from (" in proc.stdout and "not conserved" in proc.stdout
    # the cone volume from the stated apex, by its definition
    a = trimesh.load(src, process=False)
    b = trimesh.load(str(tmp_path / "o.ply"), process=False)
    apex = np.asarray(rec["apex"])

    def cones(m):
        t = m.vertices[m.faces] - apex
        return np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6

    assert cones(a) == pytest.approx(rec["before"], rel=1e-14)
    assert abs(cones(b) / cones(a) - 1) < 1e-12


# ---------------------------------------------------------- 16. float32

def test_float32_storage_is_named_as_the_cause(tmp_path):
    m = noisy_sphere(3)
    m.vertices = m.vertices + [5e5, 5e6, 0.0]
    src = tmp_path / "far.stl"
    src.write_bytes(m.export(file_type="stl"))
    proc = run("smooth", str(src), str(tmp_path / "out.stl"), "--report",
               str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    # in memory, the drift is that of float64 at 5e6 (ulp 1e-9 on a unit sphere)
    assert rec["drift"] > 1e-6 and rec["drift"] > 1000 * rec["drift_in_memory"]
    assert any("float32" in w and ".ply" in w for w in rec["warnings"])
    proc = run("smooth", str(src), str(tmp_path / "out.ply"), "--report",
               str(tmp_path / "r2.json"))
    rec = json.loads((tmp_path / "r2.json").read_text())["files"][0]
    assert rec["drift"] < 1e-9 and not any("float32" in w for w in rec["warnings"])


# ------------------------------------------------------------- 18-22. messages

def test_output_type_is_checked_before_smoothing(tmp_path):
    mesh = write(noisy_sphere(2), tmp_path / "a.ply")
    dxf = os.path.join(ROOT, "sample_meshes", "pixel_disk.dxf")
    for src, out, words in ((mesh, "o.xyz", ".xyz"), (mesh, "o", "no extension"),
                            (mesh, "o.dxf", "mesh"), (dxf, "o.ply", "drawing")):
        proc = run("smooth", src, str(tmp_path / out))
        assert proc.returncode in (1, 2)
        assert words in one_line_error(proc), proc.stderr
        assert not (tmp_path / out).exists()


def test_truncated_stl_is_a_corrupt_file(tmp_path):
    src = tmp_path / "a.stl"
    src.write_bytes(noisy_sphere(2).export(file_type="stl"))
    data = src.read_bytes()
    src.write_bytes(data[: len(data) // 2 + 7])
    proc = run("smooth", str(src), str(tmp_path / "o.ply"))
    assert proc.returncode == 1
    err = one_line_error(proc)
    assert "corrupt" in err and "charset" not in err


def test_advice_uses_current_trimesh_api():
    import trimesh_conserve as tc

    with pytest.raises(ValueError) as info:
        tc.smooth(trimesh.path.Path3D())
    assert "to_2D" in str(info.value) and "to_planar" not in str(info.value)
    assert "dump(concatenate" not in str(info.value)


def test_a_figure_eight_loop_has_no_area(tmp_path):
    t = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    pts = np.column_stack((np.sin(t), np.sin(t) * np.cos(t)))
    path = trimesh.load_path(np.vstack((pts, pts[:1])))
    src = tmp_path / "eight.dxf"
    src.write_bytes(path.export(file_type="dxf").encode()
                    if isinstance(path.export(file_type="dxf"), str)
                    else path.export(file_type="dxf"))
    proc = run("smooth", str(src), str(tmp_path / "o.dxf"), "--report",
               str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert rec["quantity"] == "signed area"
    assert any("crosses itself" in w for w in rec["warnings"])
    assert "crosses itself" in proc.stdout
