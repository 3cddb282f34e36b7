"""
Label volumes bigger than one machine (``tc.smooth_labels``, ``trimesh-conserve
labels big.zarr out/ --chunks 256``): the interfaces extracted and smoothed chunk by
chunk on Dask, every region exact across chunks (the rules are in
:mod:`trimesh_conserve.regions.chunks`).

A pass runs one task per chunk. Pass 1 cuts the grid at multiples of the chunk size,
pass 2 half a chunk further, pass 3 a quarter, pass 4 three quarters, and so on
(the van der Corput sequence), so that the seams of one pass, held there, lie inside
the chunks of every other. A task reads its box and a halo
from the labels, extracts its faces, takes its vertices' positions from the files of
the previous pass, smooths with the vertices it shares held, and writes its file
atomically with a record beside it; a later run with ``resume`` keeps every chunk
whose file and record are whole and redoes the others. Dask recomputes the task of
a worker that dies.
"""

import json
import os
import resource
import shutil
import time

import numpy as np
import trimesh

from ..api import make_smoother
from ..atomic import check_output, write_bytes_atomic
from ..options import check_origin, check_outside, check_spacing
from ..regions.chunkfiles import (
    MANIFEST, load_chunked, partial_volumes, read_chunk, write_chunk,
)
from ..io import MESH_EXTENSIONS
from ..regions.files import REGION_OUTPUTS, check_region_output, save_regions
from ..regions.chunks import chunk_boxes, chunk_interfaces, halo
from ..regions.extract import check_labels, interfaces_from_labels
from ..regions.geometry import RegionGeometry
from ..regions.lazy import open_labels
from ..registry import methods_for
from .chunkfolder import WORK, prepare_folder, settings_of
from .tasks import set_threads

__all__ = ["smooth_labels", "run_chunk", "chunked_report_lines", "WORK"]


def _name(lo):
    return "chunk_{}_{}_{}.ply".format(*lo)


def _folder(out, p, passes):
    return out if p == passes else os.path.join(out, WORK, f"pass-{p}")


def _record_path(out, p, lo):
    return os.path.join(out, WORK, f"records-{p}", _name(lo)[:-4] + ".json")


def _peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_chunk(spec):
    """
    One chunk of one pass: extract its faces, take the previous pass's positions,
    smooth with the shared vertices held, write its file and its record. Returns
    the record.
    """
    t0 = time.perf_counter()
    if spec.get("threads"):  # a worker of a cluster: one thread, the workers fill the cores
        set_threads(spec["threads"])
    lo, hi, shape = spec["lo"], spec["hi"], spec["shape"]
    outside, spacing, origin = spec["outside"], spec["spacing"], spec["origin"]
    start, stop = halo(lo, hi, shape)
    block = check_labels(spec["source"].read(start, stop), outside=outside)
    v, gid, f, r, own = chunk_interfaces(block, start, lo, hi, shape, spacing, origin,
                                         outside)
    rec = {"lo": list(lo), "hi": list(hi), "file": _name(lo), "faces": int(len(f)),
           "vertices": int(len(v)), "moved_vertices": int(own.sum())}
    if spec["pass"] == 1:
        inner = block[tuple(slice(a - s, b - s) for a, b, s in zip(lo, hi, start))]
        labels, counts = np.unique(inner, return_counts=True)
        rec["voxels"] = {str(int(k)): int(c) for k, c in zip(labels, counts)}
    if spec["previous"] and len(v):
        v = _positions(spec["previous"], gid)
    centre = np.asarray(spec["centre"], dtype=np.float64)
    rejected = skipped = 0
    if spec["sweeps"] and own.any():
        geom = RegionGeometry(trimesh.Trimesh(v, f, process=False), r, outside=outside,
                              fixed=np.flatnonzero(~own), piece=True)
        s = make_smoother(geom, spec["method"], **spec["options"])
        before = partial_volumes(v, f, r, centre)
        s.run(sweeps=spec["sweeps"])
        v = np.asarray(s.result().vertices, dtype=np.float64)
        rejected = int(sum(h.get("rejected", 0) for h in s.history))
        skipped = int(sum(h.get("skipped", 0) for h in s.history))
        after = partial_volumes(v, f, r, centre)
        scale = np.maximum(np.abs(before[1]), 1e-300)
        rec["chunk_drift"] = float(np.max(np.abs(after[1] - before[1]) / scale))
    if len(f):
        labels, vol6 = after if "chunk_drift" in rec else partial_volumes(v, f, r, centre)
        rec["volumes6"] = {str(int(k)): float(x) for k, x in zip(labels, vol6)}
    else:
        rec["volumes6"] = {}
    path = os.path.join(spec["folder"], _name(lo))
    write_chunk(path, v, gid, f, r, comment=f"trimesh-conserve chunk {lo} {hi}, pass "
                f"{spec['pass']}")
    rec.update({"rejected": rejected, "skipped": skipped, "pass": spec["pass"],
                "seconds": time.perf_counter() - t0, "peak_mib": _peak_mib(),
                "bytes": os.path.getsize(path)})
    write_bytes_atomic(json.dumps(rec), spec["record"])
    return rec


def _positions(previous, gid):
    """The positions of the vertices ``gid`` in the files of the previous pass."""
    ids, pts = [], []
    for path in previous:
        pv, pg, _, _ = read_chunk(path)
        keep = np.isin(pg, gid)
        ids.append(pg[keep])
        pts.append(pv[keep])
    ids, pts = np.concatenate(ids), np.concatenate(pts)
    uniq, first = np.unique(ids, return_index=True)
    at = np.minimum(np.searchsorted(uniq, gid), max(len(uniq) - 1, 0))
    if not len(uniq) or np.any(uniq[at] != gid):
        raise ValueError("the previous pass's files do not hold this chunk's vertices: the "
                         "labels changed since they were written; start again with "
                         "overwrite=True (--overwrite)")
    return pts[first][at]


def _done(spec):
    """The record of a chunk already done (its file and record whole), or None."""
    try:
        with open(spec["record"]) as fh:
            rec = json.load(fh)
        path = os.path.join(spec["folder"], rec["file"])
        _, _, f, _ = read_chunk(path)
        if len(f) != rec["faces"] or os.path.getsize(path) != rec["bytes"]:
            return None
        return dict(rec, resumed=True)
    except (OSError, ValueError, KeyError):
        return None


class _Runner:
    """Runs the specs of a pass in this process or on a Dask cluster."""

    def __init__(self, scheduler):
        self.client = self._cluster = None
        if scheduler == "sync":
            return
        try:  # optional: the dask extra
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise ValueError("a chunked run needs dask.distributed: pip install "
                             "'trimesh-conserve[dask]' (or scheduler='sync')") from exc
        if scheduler is None:
            self._cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                                         processes=True, dashboard_address=None)
            self.client = Client(self._cluster)
        elif isinstance(scheduler, Client):
            self.client = scheduler
            self._own = False
            return
        else:
            try:
                self.client = Client(scheduler, timeout="10s")
            except Exception as exc:
                raise ValueError(f"cannot connect to the Dask scheduler at {scheduler}: "
                                 f"{exc}") from exc
        self._own = True

    def map(self, specs, on_done):
        if self.client is None:
            for s in specs:
                on_done(run_chunk(s))
            return
        from dask.distributed import as_completed  # (the dask extra, checked above)

        futures = self.client.map(run_chunk, specs, pure=False)
        name = {f.key: s["record"] for f, s in zip(futures, specs)}
        try:
            for fut in as_completed(futures):
                try:
                    rec = fut.result()
                except Exception as exc:
                    raise ValueError(f"the chunk of {name[fut.key]} failed: "
                                     f"{type(exc).__name__}: {exc}") from exc
                on_done(rec)
        except BaseException:
            self.client.cancel(futures)
            raise

    def close(self):
        if self.client is not None and self._own:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def smooth_labels(labels, out, *, spacing=None, origin=None, outside=-1,
                  method="volume-edge", sweeps=10, chunks=128, passes=2, scheduler=None,
                  resume=False, overwrite=False, progress=False, **options):
    """
    Extract and smooth the interfaces of a label volume of any size, chunk by chunk
    on Dask, every region's volume exact; write them as a folder of chunk files.

    Parameters
    ----------
    labels : str, dask.array or numpy array
      A ``.zarr`` store, a folder of TIFF slices, a ``.npy`` file (memory-mapped), or
      an array. Nothing is read whole: each task reads its box and a halo.
    out : str
      The output folder: one binary PLY per chunk (double coordinates, a ``gid``
      vertex property, ``front`` / ``back``) and ``manifest.json``. Read it back with
      :func:`load_regions`, :func:`region_volumes`, :func:`region_meshes`. Or a
      ``.ply`` / ``.vtu`` / ``.vtk`` file, when the whole mesh fits in memory: the
      chunks are written to ``out + ".chunks"`` and stitched into it.
    spacing, origin : (3,) float, optional
      Voxel size and corner of voxel (0, 0, 0); default what the store states (OME-Zarr
      ``coordinateTransformations``, or ``spacing`` / ``origin`` attributes), else
      unit voxels at 0.
    method : str
      A region method (``tc.REGION_METHODS``).
    sweeps : int
      Sweeps per pass: a vertex off every seam moves in every pass.
    chunks : int or (3,) int
      Voxels per chunk along each axis; memory per task grows with its faces.
    passes : int
      Decompositions run one after the other, cut at 0, 1/2, 1/4, 3/4, ... of a
      chunk: with 3 passes every face moves in at least 2.
    scheduler : None, "sync", str or dask.distributed.Client
      ``None``: a local Dask cluster, one single-threaded worker process per core;
      ``"sync"``: every chunk in this process, one after the other; an address
      (``tcp://host:8786``) or a ``Client``: that cluster (the output folder must be
      where its workers can write).
    resume : bool
      Keep the chunks of an unfinished run in ``out`` whose file and record are
      whole (a truncated file is found and redone); the settings must be the same.
    overwrite : bool
      Replace a finished run in ``out``.
    progress : bool
      A progress bar over the chunks of all passes.
    **options
      Options of the region smoother (``relax``, ``guard``, ``backend``, ...).

    Returns
    -------
    manifest : dict
      What ``manifest.json`` holds: the grid, spacing, origin, chunks, passes,
      every region's voxel count, volume after and drift, the worst drift, faces,
      time and the peak memory of a worker.
    """
    t0 = time.perf_counter()
    source, s0, o0 = open_labels(labels)
    if len(source.shape) != 3:
        raise ValueError(f"a chunked run takes a 3-D label volume, got shape {source.shape}")
    shape = tuple(int(n) for n in source.shape)
    spacing = check_spacing(spacing if spacing is not None else
                            (s0 if s0 is not None else (1.0, 1.0, 1.0)))
    origin = check_origin(origin if origin is not None else
                          (o0 if o0 is not None else (0.0, 0.0, 0.0)))
    outside = check_outside(outside)
    if method not in methods_for("regions"):
        raise ValueError(f"unknown region method {method!r}: one of "
                         f"{', '.join(methods_for('regions'))}")
    chunks = _check_chunks(chunks)
    if (not isinstance(passes, (int, np.integer)) or passes < 1
            or not isinstance(sweeps, (int, np.integer)) or sweeps < 0):
        raise ValueError(f"`passes` must be a whole number of at least 1 and `sweeps` one of "
                         f"at least 0 (sweeps per pass), got passes={passes!r}, "
                         f"sweeps={sweeps!r}")
    passes, sweeps = int(passes), int(sweeps)
    _dry_run(method, outside, options)  # bad options fail here, before the folder
    _check_dtype(source)
    out = target = os.fspath(out)
    ext = os.path.splitext(out)[1].lower()
    if ext in MESH_EXTENSIONS and ext not in REGION_OUTPUTS:
        check_region_output(out)  # a mesh file that cannot hold regions: refused
    single = ext in REGION_OUTPUTS
    if single:  # one mesh file: the chunks go to a folder beside it, then are stitched
        check_region_output(out)
        check_output(out, overwrite=overwrite)
        out = out + ".chunks"
        if os.path.exists(out) and not os.path.isfile(os.path.join(out, WORK, "job.json")):
            raise ValueError(f"{out} exists (the folder the chunks of {target} go to): "
                             "remove it or write elsewhere")
    settings = settings_of(source, shape, spacing, origin, outside, method, sweeps, chunks,
                         passes, options)
    created = not os.path.exists(out)
    prepare_folder(out, settings, resume, overwrite)
    if source.kind == "array" and scheduler != "sync":  # workers read it from a file
        path = os.path.join(out, WORK, "labels.npy")
        if not (resume and os.path.isfile(path)):
            np.save(path + ".partial.npy", source.array)
            os.replace(path + ".partial.npy", path)
        source, _, _ = open_labels(path)
    centre = np.asarray(origin) + 0.5 * np.asarray(shape) * np.asarray(spacing)
    plan = []
    for p in range(1, passes + 1):
        plan.append(chunk_boxes(shape, chunks, (chunks * _shift(p)).astype(np.int64)))
    bar = None
    if progress:
        from tqdm.auto import tqdm  # imported only when a bar is shown: start-up time

        bar = tqdm(total=sum(len(b) for b in plan), desc="chunks", unit="chunk")
    runner = _Runner(scheduler)
    records = {}
    try:
        for p, boxes in enumerate(plan, start=1):
            folder = _folder(out, p, passes)
            os.makedirs(folder, exist_ok=True)
            os.makedirs(os.path.dirname(_record_path(out, p, (0, 0, 0))), exist_ok=True)
            prev = plan[p - 2] if p > 1 else []
            specs = []
            for lo, hi in boxes:
                specs.append({
                    "source": source, "lo": lo, "hi": hi, "shape": shape,
                    "spacing": spacing.tolist(), "origin": origin.tolist(),
                    "outside": outside, "method": method, "sweeps": sweeps,
                    "options": options, "pass": p, "folder": folder, "centre": centre,
                    "threads": None if scheduler == "sync" else 1,
                    "record": _record_path(out, p, lo),
                    "previous": [os.path.join(_folder(out, p - 1, passes), _name(a))
                                 for a, b in prev if _overlap(a, b, lo, hi)]})
            todo = []
            for s in specs:
                rec = _done(s) if resume else None
                if rec is None:
                    todo.append(s)
                else:
                    records[(p, tuple(s["lo"]))] = rec
                    if bar is not None:
                        bar.update(1)

            def on_done(rec, p=p):
                records[(p, tuple(rec["lo"]))] = rec
                if bar is not None:
                    bar.update(1)

            runner.map(todo, on_done)
    except BaseException:
        if not records and not resume:  # failed before any chunk: leave nothing
            shutil.rmtree(os.path.join(out, WORK), ignore_errors=True)
            if created:
                shutil.rmtree(out, ignore_errors=True)
        raise
    finally:
        runner.close()
        if bar is not None:
            bar.close()
    manifest = _manifest(settings, plan, records, spacing, time.perf_counter() - t0)
    manifest["folder"] = out
    write_bytes_atomic(json.dumps(manifest, indent=1), os.path.join(out, MANIFEST))
    shutil.rmtree(os.path.join(out, WORK), ignore_errors=True)
    if single:
        save_regions(*load_chunked(out), target)
        shutil.rmtree(out)
        manifest["folder"], manifest["output"] = None, target
    return manifest


def _check_chunks(chunks):
    try:
        c = np.broadcast_to(np.asarray(chunks), (3,))
    except ValueError:
        raise ValueError(f"`chunks` must be one number of voxels or three (one per axis), "
                         f"got {chunks!r}") from None
    if not np.issubdtype(c.dtype, np.integer) or (c < 2).any():
        raise ValueError(f"`chunks` must be whole numbers of voxels of at least 2, got "
                         f"{c.tolist()}")
    return c


def _dry_run(method, outside, options):
    """The smoother's options checked on a two-voxel volume, before any file is
    touched (what a chunk task would raise, at once)."""
    o = check_outside(outside)
    tiny = np.array([[[o + 1, o + 2]]])
    mesh, regions = interfaces_from_labels(tiny, outside=o)
    make_smoother(mesh, method, regions=regions, outside=o, **options)


def _check_dtype(source):
    """Labels must be integers, booleans or whole floats (the chunks check values)."""
    dtype = getattr(source.array, "dtype", None)
    dtype = np.dtype(dtype if dtype is not None else _source_dtype(source))
    if not (np.issubdtype(dtype, np.integer) or np.issubdtype(dtype, np.bool_)
            or np.issubdtype(dtype, np.floating)):
        raise ValueError(f"labels must be integer or bool, got dtype {dtype}: a label "
                         "volume holds one whole number per voxel")


def _source_dtype(source):
    return source.read((0, 0, 0), (1, 1, 1)).dtype


def _shift(p):
    """Where pass p cuts, as a fraction of a chunk: 0, 1/2, 1/4, 3/4, 1/8, ... (the
    van der Corput sequence), so that every pass's seams lie inside the chunks of all
    the others."""
    k, f, x = p - 1, 0.5, 0.0
    while k:
        x, k, f = x + f * (k & 1), k >> 1, f / 2
    return x


def _overlap(a, b, lo, hi):
    return all(x < h and y > low for x, y, low, h in zip(a, b, lo, hi))


def _manifest(settings, plan, records, spacing, seconds):
    passes = len(plan)
    voxels = {}
    for (p, _), rec in records.items():
        if p == 1:
            for k, c in rec["voxels"].items():
                voxels[k] = voxels.get(k, 0) + c
    vol6 = {}
    final = [records[(passes, tuple(lo))] for lo, _ in plan[-1]]
    for rec in final:
        for k, x in rec["volumes6"].items():
            vol6[k] = vol6.get(k, 0.0) + x
    cell = float(np.prod(spacing))
    regions, worst = {}, 0.0
    for k in sorted(voxels, key=int):
        exact = voxels[k] * cell
        after = vol6.get(k, 0.0) / 6.0
        drift = abs(after - exact) / exact if exact > 0 else abs(after - exact)
        worst = max(worst, drift)
        regions[k] = {"voxels": voxels[k], "voxel_volume": exact, "after": after,
                      "drift": drift}
    every = list(records.values())
    return {
        "format": "trimesh-conserve chunks 1", **settings,
        "chunks_per_pass": [len(b) for b in plan],
        "files": [{"file": r["file"], "lo": r["lo"], "hi": r["hi"], "faces": r["faces"],
                   "vertices": r["vertices"]} for r in final],
        "faces": int(sum(r["faces"] for r in final)),
        "regions": regions, "n_regions": len(regions), "worst_drift": worst,
        "rejected": int(sum(r["rejected"] for r in every)),
        "skipped": int(sum(r["skipped"] for r in every)),
        "resumed_chunks": int(sum(bool(r.get("resumed")) for r in every)),
        "seconds": seconds,
        "task_seconds": float(sum(r["seconds"] for r in every)),
        "peak_mib_per_worker": float(max((r["peak_mib"] for r in every), default=0.0)),
    }


def chunked_report_lines(m):
    """The lines the command line prints for a finished chunked run."""
    shape = "x".join(map(str, m["shape"]))
    chunks = "x".join(map(str, m["chunks_per_pass"]))
    lines = [
        f"{m['source']} -> {m.get('output') or m['folder']}  [{shape} voxels, "
        f"{m['n_regions']} regions, {m['faces']} faces, {m['seconds']:.1f} s]",
        f"  {m['method']}, {m['passes']} passes of {m['sweeps']} sweeps on chunks of "
        f"{'x'.join(map(str, m['chunk_size']))} voxels ({chunks} per pass), rejected "
        f"{m['rejected']}, skipped {m['skipped']}, resumed {m['resumed_chunks']} chunks; "
        f"peak memory per worker {m['peak_mib_per_worker']:.0f} MiB",
        f"  {'region':>8} {'voxels':>11} {'voxel volume':>14} {'after':>16} "
        f"{'rel. drift':>10}"]
    rows = list(m["regions"].items())
    shown = rows if len(rows) <= 40 else rows[:20] + [None] + rows[-20:]
    for row in shown:
        if row is None:
            lines.append(f"  {'...':>8} ({len(rows) - 40} more in manifest.json)")
            continue
        lab, r = row
        lines.append(f"  {lab:>8} {r['voxels']:>11} {r['voxel_volume']:>14.8g} "
                     f"{r['after']:>16.10g} {r['drift']:>10.1e}")
    lines.append(f"  worst relative drift {m['worst_drift']:.1e}")
    return lines
