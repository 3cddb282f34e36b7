"""
Smoothing many files: local processes by default, or an existing Dask cluster.

Every file is one task. A task that fails is recorded (status ``"failed"`` and the
error message) and the others go on; so is a worker process that dies (killed by
the out-of-memory killer, say): the pool starts a new one. Outputs are written
atomically, so with ``resume`` an output that exists is complete and its input is
skipped, keeping its record from the previous report. Ctrl-C stops the workers at
once and returns what was finished, marked ``interrupted``.
"""

import glob
import os
import signal
import threading
import time

import numpy as np

from . import __version__
from .io import (
    FLOAT32, MESH_EXTENSIONS, PATH_EXTENSIONS, check_output, check_output_type, check_writable,
    format_losses, load_geometry, measure, remove_stale_partials, write_atomic,
)

__all__ = ["MESH_EXTENSIONS", "collect_inputs", "plan_outputs", "smooth_file", "run_batch",
           "check_report_path", "load_previous_report"]


def _loadable(name):
    from .labels import LABEL_EXTENSIONS, _extension

    return _extension(name) in MESH_EXTENSIONS + PATH_EXTENSIONS + LABEL_EXTENSIONS


def _is_labels(path):
    from .labels import LABEL_EXTENSIONS, _extension

    return _extension(path) in LABEL_EXTENSIONS


def collect_inputs(items):
    """
    Files from file names, folders (their loadable files, not recursive) and glob
    patterns, in a stable order, each file once (by its real path, so links to a
    file or to a folder above do not repeat it).
    """
    found = []
    for item in items:
        item = os.fspath(item)
        if os.path.isdir(item):
            names = sorted(os.listdir(item))
            found += [os.path.join(item, n) for n in names
                      if _loadable(n) and not n.startswith(".")
                      and os.path.isfile(os.path.join(item, n))]
        elif any(ch in item for ch in "*?["):
            found += sorted(p for p in glob.glob(item, recursive=True) if os.path.isfile(p))
        else:
            found.append(item)  # a missing file is reported as a failed task
    seen, out = set(), []
    for f in found:
        key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def plan_outputs(inputs, out_dir):
    """
    Output path of every input. Inputs from one folder go to ``out_dir/<name>``;
    inputs from several folders keep their folders below the deepest folder they
    share (``a/x.ply``, ``b/x.ply`` -> ``out_dir/a/x.ply``, ``out_dir/b/x.ply``),
    so two inputs never get one output. A label image becomes ``<name>.ply`` (its
    interfaces with their regions); ``x.npy`` beside ``x.ply`` would clash, so that
    is refused by :func:`run_batch`.
    """
    if not inputs:
        return []
    absolute = [os.path.abspath(f) for f in inputs]
    common = os.path.commonpath([os.path.dirname(a) for a in absolute])
    outs = [os.path.join(out_dir, os.path.relpath(a, common)) for a in absolute]
    # label images become meshes with regions
    return [_label_output(o) if _is_labels(o) else o for o in outs]


def check_report_path(path, overwrite=False, resume=False):
    """
    Check a ``--report`` path before any work: its folder must exist and be
    writable, and an existing report is replaced only with ``overwrite`` or merged
    with ``resume``.

    Raises
    ------
    ValueError
    """
    if path is None:
        return
    if os.path.exists(path) and (overwrite or resume):
        if os.path.isdir(path):
            raise ValueError(f"the report {path} is a folder: give a file name")
        check_writable(os.path.dirname(os.path.abspath(path)), "the report folder")
        return
    if os.path.exists(path):
        raise ValueError(
            f"the report {path} exists: pass --resume to merge this run into it, "
            "--overwrite to replace it, or another --report")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the report folder {folder} does not exist")
    check_writable(folder, "the report folder")


def load_previous_report(path):
    """Records of an earlier report, by input path; {} when there is none."""
    import json

    if not path or not os.path.exists(path):
        return {}
    try:
        with open(path) as fh:
            data = json.load(fh)
        return {os.path.abspath(r["input"]): r for r in data.get("files", [])
                if isinstance(r, dict) and "input" in r}
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"cannot read the report {path} to resume from it: {exc}; "
                         "pass another --report") from exc


def _relative_drift(before, after):
    return abs(after - before) / abs(before) if before else abs(after - before)


def _run_one(geom, task):
    """Smooth a mesh, a scene or a drawing; returns (result, method, backend, kind, parts)."""
    from .api import make_smoother, smooth_scene

    import trimesh

    opts = dict(task.get("options") or {})
    if not isinstance(geom, (trimesh.Trimesh, trimesh.Scene)):
        opts.pop("weld", None)  # curves are never welded
    track = None
    if task.get("roughness_history"):
        def track(entry, smoother):  # costs one pass over the faces per sweep
            entry["roughness"] = smoother.geometry.roughness()
    if isinstance(geom, trimesh.Scene):
        out, smoothers = smooth_scene(geom, task.get("method"), sweeps=task.get("sweeps", 10),
                                      tol=task.get("tol"), **opts)
        parts = {name: {"vertices": int(len(s.geometry.positions)),
                        "sweeps_done": len(s.history),
                        "rejected": int(sum(h["rejected"] for h in s.history)),
                        "drift_in_memory": s.history[-1]["drift"] if s.history else 0.0}
                 for name, s in smoothers.items()}
        first = next(iter(smoothers.values()))
        history = first.history if len(smoothers) == 1 else []
        return out, first, "scene", parts, history
    s = make_smoother(geom, task.get("method"), **opts)
    s.run(sweeps=task.get("sweeps", 10), tol=task.get("tol"),
          progress=task.get("progress", False), callback=track)
    return s.result(), s, s.geometry.kind, None, s.history


def smooth_file(task):
    """
    Smooth one file; never raises an Exception (Ctrl-C still stops it). ``task``
    holds ``input``, ``output``, ``method``, ``sweeps``, ``tol``, ``options``,
    ``overwrite`` and optionally ``weld``.

    Returns
    -------
    record : dict
      The report entry of this file.
    """
    if task.get("threads"):
        _set_threads(task["threads"])
    if _is_labels(task["input"]):
        return labels_file(task)
    t0 = time.perf_counter()
    rec = {
        "input": task["input"], "output": task["output"], "status": "failed",
        "error": None, "method": task.get("method"), "sweeps": task.get("sweeps"),
        "options": dict(task.get("options") or {}), "warnings": [],
    }
    try:
        output = task["output"]
        check_output_type(output)
        folder = os.path.dirname(os.path.abspath(output))
        if task.get("make_dirs") and not os.path.isdir(folder):
            os.makedirs(folder, exist_ok=True)
        check_output(output, overwrite=task.get("overwrite", False), inputs=[task["input"]])
        weld = (task.get("options") or {}).get("weld", True)
        geom = load_geometry(task["input"], weld=weld)
        from .io import _kind

        check_output_type(output, _kind(geom))
        before = measure(geom)
        out, s, kind, parts, history = _run_one(geom, task)
        in_memory = measure(out, like=before)
        lost = format_losses(out, output)
        written = write_atomic(out, output, overwrite=task.get("overwrite", False))
        # measure what was written: the file is what the user keeps
        after = measure(load_geometry(output, weld=weld), like=before)
        drift = _relative_drift(before["value"], after["value"])
        drift_mem = _relative_drift(before["value"], in_memory["value"])
        ext = os.path.splitext(output)[1].lower()
        warnings = [f"{ext} cannot keep {what}" for what in lost]
        if ext in FLOAT32 and drift > 1e-12 and drift > 100 * max(drift_mem, 1e-16):
            warnings.append(
                f"{ext} stores coordinates as float32: the drift {drift:.1e} is their "
                f"rounding when the file was written (in memory it is {drift_mem:.1e}); "
                + ("write .ply (float64) to keep the volume" if kind != "scene" else
                   "every scene format stores float32: write the meshes as .ply files "
                   "(float64) to keep the volume"))
        if before.get("note"):
            warnings.append(before["note"])
        n_vertices = (sum(p["vertices"] for p in parts.values()) if parts
                      else int(len(s.geometry.positions)))
        rec.update({
            "status": "ok",
            "method": s.method,
            "backend": s.backend,
            "kind": kind,
            "vertices": n_vertices,
            "faces": int(len(geom.faces)) if hasattr(geom, "faces") else None,
            "quantity": before["quantity"],
            "before": before["value"],
            "after": after["value"],
            "drift": drift,
            "drift_in_memory": drift_mem,
            "roughness_before": before["roughness"],
            "roughness_after": after["roughness"],
            "rejected": (sum(p["rejected"] for p in parts.values()) if parts
                         else int(sum(h["rejected"] for h in history))),
            "sweeps_done": (max(p["sweeps_done"] for p in parts.values()) if parts
                            else len(history)),
            "history": history,
            "written": written,
            "lost": lost,
            "warnings": warnings,
        })
        for key in ("apex", "quantity_note"):
            if key in before:
                rec[key] = before[key]
        if "trimesh_volume" in before:
            rec["trimesh_volume_before"] = before["trimesh_volume"]
        if "trimesh_volume" in after:
            rec["trimesh_volume_after"] = after["trimesh_volume"]
            rec["trimesh_volume_note"] = "not conserved for open surfaces"
        if parts:
            rec["parts"] = parts
    except Exception as exc:  # recorded, the batch goes on
        rec["error"] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError) \
            else str(exc)
    rec["seconds"] = time.perf_counter() - t0
    return rec


def _set_threads(n):
    # numba's thread count is per calling thread; busy-waiting OpenMP threads of
    # several workers on the same cores would slow every one of them down
    try:
        import numba

        numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
    except Exception:
        pass


# ------------------------------------------------------------------ local pool

def _die_with_parent(parent):
    """Exit this worker as soon as its parent process is gone (killed, say)."""
    try:  # Linux: the kernel sends SIGKILL when the parent dies
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent:  # died before the watch started
        os._exit(3)


def _worker(conn, parent):
    """A worker process: smooth the tasks it is sent until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _die_with_parent(parent)
    _set_threads(1)  # one numba thread per process: the processes fill the cores
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(smooth_file(task))


class _Pool:
    """
    Worker processes that each run one task at a time, so that a worker that dies
    is known to have died on its task; a new worker takes its place.
    """

    def __init__(self, jobs):
        import multiprocessing as mp

        self._ctx = mp.get_context("spawn")
        self.jobs = jobs
        self.workers = []  # [process, connection, task or None]

    def _start(self):
        parent_end, child_end = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker, args=(child_end, os.getpid()), daemon=True)
        p.start()
        child_end.close()
        w = [p, parent_end, None]
        self.workers.append(w)
        return w

    def run(self, tasks, on_done):
        from multiprocessing.connection import wait

        pending = list(reversed(tasks))
        for _ in range(min(self.jobs, len(pending))):
            self._start()
        for w in self.workers:
            self._give(w, pending)
        while any(w[2] is not None for w in self.workers):
            busy = [w for w in self.workers if w[2] is not None]
            ready = wait([w[1] for w in busy] + [w[0].sentinel for w in busy])
            for w in busy:
                if w[2] is None:
                    continue
                rec = None
                if w[1] in ready or w[0].sentinel in ready:
                    try:
                        if w[1].poll():
                            rec = w[1].recv()
                    except (EOFError, OSError):
                        rec = None
                    if rec is None and not w[0].is_alive():
                        rec = self._died(w)
                if rec is None:
                    continue
                on_done(rec)
                w[2] = None
                if not w[0].is_alive():
                    self.workers.remove(w)
                    if pending:
                        w = self._start()
                self._give(w, pending)

    def _give(self, w, pending):
        while pending:
            w[2] = pending.pop()
            try:
                w[1].send(w[2])
                return
            except (OSError, ValueError):  # it died while idle: try the task again
                pending.append(w[2])
                w[2] = None
                self.workers.remove(w)
                w[0].join(1)
                w = self._start()

    def _died(self, w):
        p, task = w[0], w[2]
        p.join(1)
        code = p.exitcode
        how = (f"killed by signal {-code}" if code is not None and code < 0
               else f"exit status {code}")
        hint = " (the out-of-memory killer sends SIGKILL)" if code == -signal.SIGKILL else ""
        if os.path.exists(task["output"]):
            hint += ("; it had written the output (complete: outputs are renamed into "
                     "place) but not measured it")
        return {"input": task["input"], "output": task["output"], "status": "failed",
                "error": f"worker died ({how}){hint}", "method": task.get("method"),
                "sweeps": task.get("sweeps"), "options": dict(task.get("options") or {}),
                "warnings": [], "seconds": None}

    def drain(self, on_done):
        """Hand on the results that workers have sent but nobody has read yet."""
        for w in self.workers:
            try:
                while w[2] is not None and w[1].poll():
                    on_done(w[1].recv())
                    w[2] = None
            except (EOFError, OSError):
                pass

    def close(self, kill=False):
        for p, conn, _ in self.workers:
            if kill:
                p.kill()
            else:
                try:
                    conn.send(None)
                except (OSError, ValueError):
                    pass
        for p, conn, _ in self.workers:
            p.join(5)
            if p.is_alive():
                p.kill()
                p.join(1)
            conn.close()
        self.workers = []


def _local(tasks, jobs, on_done):
    if jobs == 1:
        for t in tasks:
            on_done(smooth_file(t))
        return
    pool = _Pool(jobs)
    try:
        pool.run(tasks, on_done)
    except BaseException:
        pool.drain(on_done)
        pool.close(kill=True)
        raise
    pool.close()


def _dask(tasks, address, on_done):
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise ValueError(
            "--scheduler needs dask.distributed: pip install 'trimesh-conserve[dask]'"
        ) from exc
    try:
        client = Client(address, timeout="10s")
    except Exception as exc:
        raise ValueError(f"cannot connect to the Dask scheduler at {address}: {exc}") from exc
    futures = []
    try:
        # every task runs single-threaded: the cluster's workers fill the cores
        tasks = [dict(t, threads=1) for t in tasks]
        futures = client.map(smooth_file, tasks, pure=False)
        task_of = {f.key: t for f, t in zip(futures, tasks)}
        for f in as_completed(futures):
            try:
                rec = f.result()
            except Exception as exc:  # a worker lost on this task (KilledWorker)
                t = task_of[f.key]
                rec = {"input": t["input"], "output": t["output"], "status": "failed",
                       "error": f"worker died: {type(exc).__name__}: {exc}",
                       "method": t.get("method"), "sweeps": t.get("sweeps"),
                       "options": dict(t.get("options") or {}), "warnings": [],
                       "seconds": None}
            on_done(rec)
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()


def _same_file(a, b):
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def run_batch(inputs, out_dir, method=None, sweeps=10, tol=None, options=None,
              jobs=None, scheduler=None, resume=False, overwrite=False, progress=False,
              previous=None):
    """
    Smooth every input into ``out_dir``.

    Parameters
    ----------
    previous : dict, optional
      Records of an earlier report by absolute input path
      (:func:`load_previous_report`): with ``resume``, an input whose output exists
      keeps its earlier record (``"resumed": true``).

    Returns
    -------
    report : dict
      ``files`` (one record per input, in input order), counts and timing; with
      ``interrupted`` true after Ctrl-C (unfinished files have status
      ``"interrupted"``).
    """
    files = collect_inputs(inputs)
    if not files:
        raise ValueError("no input files found: give files, folders or glob patterns")
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ValueError(f"--out-dir {out_dir} is a file, not a folder")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the output folder {out_dir}: "
                         f"{exc.strerror or exc}") from exc
    check_writable(out_dir)
    outs = plan_outputs(files, out_dir)
    seen = {}
    for f, o in zip(files, outs):
        if o in seen:
            raise ValueError(f"{seen[o]} and {f} would both be written to {o}: a label "
                             "image becomes a .ply of the same name; rename one of them")
        seen[o] = f
    in_place = [f for f, o in zip(files, outs) if os.path.exists(o) and _same_file(f, o)]
    if in_place and resume:
        raise ValueError(
            f"--out-dir {out_dir} is where the inputs are: every output would be its own "
            "input, so --resume would skip them all; choose another --out-dir")
    if in_place and not overwrite:
        raise ValueError(
            f"--out-dir {out_dir} is where the inputs are: the outputs would replace "
            f"{len(in_place)} inputs (e.g. {in_place[0]}); choose another --out-dir, or "
            "pass --overwrite to smooth them in place")
    for folder in sorted({os.path.dirname(o) for o in outs}):
        remove_stale_partials(folder)
    previous = previous or {}
    records = {}
    tasks = []
    for i, (f, o) in enumerate(zip(files, outs)):
        if resume and os.path.exists(o):
            old = previous.get(os.path.abspath(f))
            if old is not None and old.get("status") == "ok" and _same_file(
                    old.get("output", ""), o):
                records[i] = dict(old, resumed=True)
            else:
                records[i] = {"input": f, "output": o, "status": "skipped", "error": None,
                              "seconds": 0.0,
                              "note": "the output exists (no earlier record of it)"}
            continue
        tasks.append({"index": i, "input": f, "output": o, "method": method,
                      "sweeps": sweeps, "tol": tol, "options": options or {},
                      "overwrite": overwrite, "make_dirs": True})
    bar = None
    if progress and tasks:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc="batch", unit="file")
    index_of = {os.path.abspath(t["input"]): t["index"] for t in tasks}

    def on_done(rec):
        records[index_of[os.path.abspath(rec["input"])]] = rec
        if bar is not None:
            bar.update(1)

    t0 = time.perf_counter()
    interrupted = False
    try:
        if scheduler:
            _dask(tasks, scheduler, on_done)
        else:
            jobs = jobs or os.cpu_count() or 1
            _local(tasks, max(1, min(jobs, len(tasks) or 1)), on_done)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        for folder in sorted({os.path.dirname(o) for o in outs}):
            remove_stale_partials(folder)
    for t in tasks:
        if t["index"] not in records:
            rec = {"input": t["input"], "output": t["output"], "status": "interrupted",
                   "error": None, "seconds": None}
            if os.path.exists(t["output"]):
                # written in the instant before the stop, its record not yet sent
                rec["note"] = ("the output was written but not measured: rerun with "
                               "--resume to keep it, or delete it")
            records[t["index"]] = rec
    ordered = [records[i] for i in range(len(files))]
    return {
        "tool": "trimesh-conserve",
        "version": __version__,
        "method": method,
        "sweeps": sweeps,
        "tol": tol,
        "options": options or {},
        "jobs": None if scheduler else jobs,
        "scheduler": scheduler,
        "seconds": time.perf_counter() - t0,
        "interrupted": interrupted,
        "succeeded": sum(r["status"] == "ok" for r in ordered),
        "failed": sum(r["status"] == "failed" for r in ordered),
        "skipped": sum(r["status"] == "skipped" for r in ordered),
        "resumed": sum(bool(r.get("resumed")) for r in ordered),
        "not_run": sum(r["status"] == "interrupted" for r in ordered),
        "files": ordered,
    }


# ------------------------------------------------------------------ label images

def _label_output(path):
    """The output of a label image in a batch: the same name as a .ply with regions."""
    from .labels import _extension

    ext = _extension(path)
    return path[: len(path) - len(ext)] + ".ply"


def labels_file(task):
    """
    Extract the interfaces of one label image and write them with their regions;
    never raises an Exception. ``task`` holds ``input``, ``output`` and optionally
    ``spacing``, ``outside``, ``sweeps``, ``split_dir``, ``overwrite``.

    Returns
    -------
    record : dict
      Every region's voxel count, staircase volume in the written file and drift.
    """
    from .labels import (
        check_regions, interfaces_from_labels, junctions, label_counts, load_labels,
        load_regions, region_meshes, region_volumes, save_regions,
    )

    t0 = time.perf_counter()
    rec = {"input": task["input"], "output": task["output"], "status": "failed",
           "error": None, "kind": "labels", "method": None, "sweeps": 0, "warnings": []}
    try:
        output = task["output"]
        ext = os.path.splitext(output)[1].lower()
        if ext not in (".ply", ".vtu", ".vtk"):
            raise ValueError(f"interfaces with regions are written as .ply (or .vtu / .vtk "
                             f"with meshio), not {ext or 'a file without an extension'}")
        folder = os.path.dirname(os.path.abspath(output))
        if task.get("make_dirs") and not os.path.isdir(folder):
            os.makedirs(folder, exist_ok=True)
        check_output(output, overwrite=task.get("overwrite", False), inputs=[task["input"]])
        labels, file_spacing, file_origin = load_labels(task["input"])
        spacing = task.get("spacing")
        if spacing is None:
            spacing = file_spacing if file_spacing is not None else (1.0, 1.0, 1.0)
        origin = file_origin if file_origin is not None else (0.0, 0.0, 0.0)
        outside = task.get("outside", -1)
        mesh, regions = interfaces_from_labels(labels, spacing=spacing, origin=origin,
                                               outside=outside)
        counts = label_counts(labels)
        voxel = float(np.prod(np.asarray(spacing, dtype=np.float64)))
        before = region_volumes(mesh, regions, outside=outside)
        sweeps = task.get("sweeps") or 0
        smoothed, history, s = mesh, [], None
        if sweeps:
            from .api import make_smoother

            opts = {k: v for k, v in (task.get("options") or {}).items()
                    if k in ("relax", "guard", "backend", "lamb", "weights")}
            s = make_smoother(mesh, task.get("method"), regions=regions, outside=outside,
                              **opts)
            s.run(sweeps=sweeps, tol=task.get("tol"), progress=task.get("progress", False))
            smoothed, history = s.to_trimesh(), s.history
            rec.update({"method": s.method, "backend": s.backend,
                        "rejected": int(sum(h["rejected"] for h in history)),
                        "skipped": int(sum(h.get("skipped", 0) for h in history)),
                        "roughness_before": float(s._rough0),
                        "roughness_after": float(s.geometry.roughness())})
        written = [save_regions(smoothed, regions, output)]
        back_mesh, back_regions = load_regions(output)
        check_regions(back_mesh, back_regions)
        after = region_volumes(back_mesh, back_regions, outside=outside)
        split = task.get("split_dir")
        if split:
            stem = os.path.splitext(os.path.basename(output))[0]
            for lab, m in region_meshes(smoothed, regions, outside=outside).items():
                written += write_atomic(m, os.path.join(split, f"{stem}_region_{lab}.ply"),
                                        overwrite=task.get("overwrite", False))
        per = {}
        for lab, n in counts.items():
            exact = n * voxel
            per[str(lab)] = {"voxels": n, "voxel_volume": exact, "before": before[lab],
                             "after": after[lab],
                             "drift": abs(after[lab] - exact) / exact}
        j = junctions(labels, outside=outside)
        rec.update({
            "status": "ok", "quantity": "region volumes", "vertices": int(len(mesh.vertices)),
            "faces": int(len(mesh.faces)), "shape": list(labels.shape),
            "spacing": [float(x) for x in spacing], "origin": [float(x) for x in origin],
            "outside": int(outside), "n_regions": len(counts), "regions": per,
            "drift": max(r["drift"] for r in per.values()),
            "before": float(sum(before.values())), "after": float(sum(after.values())),
            "triple_line_edges": j["triple_line_edges"],
            "quadruple_points": j["quadruple_points"], "written": written,
            "sweeps_done": len(history), "history": history,
        })
    except Exception as exc:
        rec["error"] = str(exc) if isinstance(exc, ValueError) else \
            f"{type(exc).__name__}: {exc}"
    rec["seconds"] = time.perf_counter() - t0
    return rec
