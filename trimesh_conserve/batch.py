"""
Smoothing many files: local processes by default, or an existing Dask cluster.

Every file is one task. A task that fails is recorded (status ``"failed"`` and the
error message) and the others go on. Outputs are written atomically, so with
``resume`` an output that exists is complete and its input is skipped.
"""

import glob
import os
import time

from . import __version__
from .io import PATH_EXTENSIONS, check_output, load_geometry, measure, write_atomic

__all__ = ["MESH_EXTENSIONS", "collect_inputs", "plan_outputs", "smooth_file", "run_batch"]

#: file types picked up when a folder is given
MESH_EXTENSIONS = (".stl", ".ply", ".obj", ".off", ".glb", ".gltf", ".3mf", ".dae")


def collect_inputs(items):
    """
    Files from file names, folders (their loadable files, not recursive) and glob
    patterns, in a stable order without repeats.
    """
    found = []
    for item in items:
        item = os.fspath(item)
        if os.path.isdir(item):
            names = sorted(os.listdir(item))
            found += [os.path.join(item, n) for n in names
                      if os.path.splitext(n)[1].lower() in MESH_EXTENSIONS + PATH_EXTENSIONS
                      and os.path.isfile(os.path.join(item, n))]
        elif any(ch in item for ch in "*?["):
            found += sorted(p for p in glob.glob(item, recursive=True) if os.path.isfile(p))
        else:
            found.append(item)  # a missing file is reported as a failed task
    seen, out = set(), []
    for f in found:
        key = os.path.abspath(f)
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def plan_outputs(inputs, out_dir):
    """Output path of every input: ``out_dir/<name>``; clashing names get a suffix."""
    outs, used = [], {}
    for f in inputs:
        base = os.path.basename(f)
        stem, ext = os.path.splitext(base)
        n = used.get(base, 0)
        used[base] = n + 1
        name = base if n == 0 else f"{stem}-{n}{ext}"
        outs.append(os.path.join(out_dir, name))
    return outs


def smooth_file(task):
    """
    Smooth one file; never raises. ``task`` holds ``input``, ``output``, ``method``,
    ``sweeps``, ``tol``, ``options`` and ``overwrite``.

    Returns
    -------
    record : dict
      The report entry of this file.
    """
    from .api import make_smoother

    if task.get("threads"):
        _set_threads(task["threads"])
    t0 = time.perf_counter()
    rec = {
        "input": task["input"], "output": task["output"], "status": "failed",
        "error": None, "method": task.get("method"), "sweeps": task.get("sweeps"),
        "options": dict(task.get("options") or {}),
    }
    try:
        check_output(task["output"], overwrite=task.get("overwrite", False),
                     inputs=[task["input"]])
        geom = load_geometry(task["input"])
        name, before, rough_before = measure(geom)
        s = make_smoother(geom, task.get("method"), **(task.get("options") or {}))
        track = None
        if task.get("roughness_history"):
            def track(entry, smoother):  # costs one pass over the faces per sweep
                entry["roughness"] = smoother.geometry.roughness()
        s.run(sweeps=task.get("sweeps", 10), tol=task.get("tol"),
              progress=task.get("progress", False), callback=track)
        out = s.result()
        _, in_memory, _ = measure(out)
        write_atomic(out, task["output"])
        # measure what was written: the file is what the user keeps
        name, after, rough_after = measure(load_geometry(task["output"]))
        rec.update({
            "status": "ok",
            "method": s.method,
            "backend": s.backend,
            "kind": s.geometry.kind,
            "vertices": int(len(geom.vertices)),
            "faces": int(len(geom.faces)) if hasattr(geom, "faces") else None,
            "quantity": name,
            "before": before,
            "after": after,
            "drift": abs(after - before) / abs(before) if before else abs(after - before),
            "drift_in_memory": (abs(in_memory - before) / abs(before) if before
                                else abs(in_memory - before)),
            "roughness_before": rough_before,
            "roughness_after": rough_after,
            "rejected": int(sum(h["rejected"] for h in s.history)),
            "sweeps_done": len(s.history),
            "history": s.history,
        })
    except Exception as exc:  # recorded, the batch goes on
        rec["error"] = f"{type(exc).__name__}: {exc}"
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


def _init_worker():
    # one numba thread per process: the processes already fill the cores
    _set_threads(1)


def _local(tasks, jobs, on_done):
    if jobs == 1:
        for t in tasks:
            on_done(smooth_file(t))
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                             initializer=_init_worker) as pool:
        futures = [pool.submit(smooth_file, t) for t in tasks]
        for f in as_completed(futures):
            on_done(f.result())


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
    try:
        # every task runs single-threaded: the cluster's workers fill the cores
        tasks = [dict(t, threads=1) for t in tasks]
        futures = client.map(smooth_file, tasks, pure=False)
        for f in as_completed(futures):
            on_done(f.result())
    finally:
        client.close()


def run_batch(inputs, out_dir, method=None, sweeps=10, tol=None, options=None,
              jobs=None, scheduler=None, resume=False, overwrite=False, progress=False):
    """
    Smooth every input into ``out_dir``.

    Returns
    -------
    report : dict
      ``files`` (one record per input, in input order), counts and timing.
    """
    files = collect_inputs(inputs)
    if not files:
        raise ValueError("no input files found: give files, folders or glob patterns")
    os.makedirs(out_dir, exist_ok=True)
    outs = plan_outputs(files, out_dir)
    records = {}
    tasks = []
    for i, (f, o) in enumerate(zip(files, outs)):
        if resume and os.path.exists(o):
            records[i] = {"input": f, "output": o, "status": "skipped",
                          "error": None, "seconds": 0.0}
            continue
        tasks.append({"index": i, "input": f, "output": o, "method": method,
                      "sweeps": sweeps, "tol": tol, "options": options or {},
                      "overwrite": overwrite})
    bar = None
    if progress and tasks:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc="batch", unit="file")
    index_of = {t["output"]: t["index"] for t in tasks}

    def on_done(rec):
        records[index_of[rec["output"]]] = rec
        if bar is not None:
            bar.update(1)

    t0 = time.perf_counter()
    try:
        if scheduler:
            _dask(tasks, scheduler, on_done)
        else:
            jobs = jobs or os.cpu_count() or 1
            _local(tasks, max(1, min(jobs, len(tasks) or 1)), on_done)
    finally:
        if bar is not None:
            bar.close()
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
        "succeeded": sum(r["status"] == "ok" for r in ordered),
        "failed": sum(r["status"] == "failed" for r in ordered),
        "skipped": sum(r["status"] == "skipped" for r in ordered),
        "files": ordered,
    }
