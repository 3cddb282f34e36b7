"""
Smoothing many files: the batch as a whole, on local processes by default or on an
existing Dask cluster.

Every file is one task. A task that fails is recorded (status ``"failed"`` and the
error message) and the others go on; so is a worker process that dies (killed by
the out-of-memory killer, say): the pool starts a new one. Outputs are written
atomically, so with ``resume`` an output that exists is complete and its input is
skipped, keeping its record from the previous report. Ctrl-C stops the workers at
once and returns what was finished, marked ``interrupted``.
"""

import os
import time

from .._version import __version__
from ..atomic import check_writable, remove_stale_partials
from . import cluster, pool
from .inputs import collect_inputs, plan_outputs, same_file

__all__ = ["run_batch"]


def run_batch(inputs, out_dir, method=None, sweeps=None, tol=None, options=None,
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
    in_place = [f for f, o in zip(files, outs) if os.path.exists(o) and same_file(f, o)]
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
            if old is not None and old.get("status") == "ok" and same_file(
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
        from tqdm.auto import tqdm  # imported only when a bar is shown: start-up time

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
            cluster.run_dask(tasks, scheduler, on_done)
        else:
            jobs = jobs or os.cpu_count() or 1
            pool.run_local(tasks, max(1, min(jobs, len(tasks) or 1)), on_done)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        for folder in sorted({os.path.dirname(o) for o in outs}):
            # this process writes nothing more: its own partial files are stale too
            remove_stale_partials(folder, own=True)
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
