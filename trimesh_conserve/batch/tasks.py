"""
One batch task: smooth one file (a mesh, a scene, a drawing) or extract and smooth
the interfaces of one label image, write the result atomically and measure the
file as written. A task never raises an Exception: a failure is its record.
"""

import os
import time

import numpy as np
import trimesh

from ..api import default_sweeps, make_smoother, smooth_scene
from ..atomic import check_output
from ..io import (
    FLOAT32, check_output_type, format_losses, geometry_kind, load_geometry, write_atomic,
)
from ..regions import (
    interfaces_from_labels, junctions, label_counts, load_labels, load_regions,
    region_meshes, region_volumes, save_regions,
)
from ..regions.files import check_region_output
from ..report import measure
from .inputs import is_labels

__all__ = ["smooth_file", "labels_file", "set_threads", "DRIFT_LIMIT"]

#: a run whose conserved quantity drifts by more than this (relatively) with a
#: conserving method is a failure: the drift of exact smoothing is round-off, 1e-15
DRIFT_LIMIT = 1e-9


def _relative_drift(before, after):
    return abs(after - before) / abs(before) if before else abs(after - before)


def _run_one(geom, task):
    """Smooth a mesh, a scene or a drawing; returns (result, method, backend, kind, parts)."""
    opts = dict(task.get("options") or {})
    if not isinstance(geom, (trimesh.Trimesh, trimesh.Scene)):
        opts.pop("weld", None)  # curves are never welded
    track = None
    if task.get("roughness_history"):
        def track(entry, smoother):  # costs one pass over the faces per sweep
            entry["roughness"] = smoother.geometry.roughness()
    if isinstance(geom, trimesh.Scene):
        out, smoothers = smooth_scene(geom, task.get("method"), sweeps=task.get("sweeps"),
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
    s.run(sweeps=default_sweeps(s, task.get("sweeps")), tol=task.get("tol"),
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
        set_threads(task["threads"])
    if is_labels(task["input"]):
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
        check_output_type(output, geometry_kind(geom))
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
            "chosen": s.choice["reason"] if getattr(s, "choice", None) else None,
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
        # the smoother's own measure, in coordinates about the centroid: trimesh's
        # volume of a mesh far from the origin is not that precise
        own = (max(p["drift_in_memory"] for p in parts.values()) if parts
               else (history[-1]["drift"] if history else 0.0))
        # (a loop that crosses itself encloses no area: its signed area may be zero,
        # and the drift relative to it says nothing)
        if s.conserves and own > DRIFT_LIMIT and before["quantity"] != "signed area":
            rec["status"] = "failed"
            rec["error"] = (f"the {before['quantity']} drifted by {own:.1e} (more than "
                            f"{DRIFT_LIMIT:.0e}) with the conserving method {s.method!r}: it "
                            f"was not kept; the file is written ({output}) for inspection")
    except Exception as exc:  # recorded, the batch goes on
        rec["error"] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError) \
            else str(exc)
    rec["seconds"] = time.perf_counter() - t0
    return rec


def set_threads(n):
    """Run numba's kernels of this process on ``n`` threads (where numba is there)."""
    # numba's thread count is per calling thread; busy-waiting OpenMP threads of
    # several workers on the same cores would slow every one of them down
    try:
        import numba  # optional at run time: without it there is nothing to set

        numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
    except Exception:
        pass


#: options of ``smooth`` that the region smoothers take (the others are refused)
_REGION_OPTIONS = ("relax", "guard", "backend", "lamb", "weights", "target_passes")


def _remove(paths):
    for p in paths:
        try:
            os.unlink(p)
        except OSError:
            pass


def labels_file(task):
    """
    Extract the interfaces of one label image and write them with their regions;
    never raises an Exception. ``task`` holds ``input``, ``output`` and optionally
    ``spacing``, ``outside``, ``sweeps``, ``method``, ``options``, ``split_dir``,
    ``overwrite``.

    Every output is checked before any work (its type, and with ``split_dir`` every
    region's file: none is replaced without ``overwrite``). The written file is read
    back: if it does not hold exactly what was smoothed, it is removed. A run whose
    worst region drifts by more than :data:`DRIFT_LIMIT` with a conserving method
    is a failure.

    Returns
    -------
    record : dict
      Every region's voxel count, staircase volume in the written file and drift.
    """
    t0 = time.perf_counter()
    rec = {"input": task["input"], "output": task["output"], "status": "failed",
           "error": None, "kind": "labels", "method": None, "sweeps": 0, "warnings": []}
    written = []
    try:
        output = task["output"]
        check_region_output(output)
        ignored = sorted(set(task.get("options") or {}) - set(_REGION_OPTIONS))
        if ignored:
            raise ValueError(
                f"label images are smoothed with regions, which take no option "
                f"{', '.join(ignored)}: drop it (they take {', '.join(_REGION_OPTIONS)})")
        overwrite = task.get("overwrite", False)
        folder = os.path.dirname(os.path.abspath(output))
        if task.get("make_dirs") and not os.path.isdir(folder):
            os.makedirs(folder, exist_ok=True)
        check_output(output, overwrite=overwrite, inputs=[task["input"]])
        labels, affine = load_labels(task["input"], affine=True)
        if labels.ndim == 2:
            raise ValueError(f"{task['input']} is a 2-D image: its interfaces are a polygon "
                             "map; write it as .geojson, .svg, .dxf or .gpkg")
        outside = task.get("outside", -1)
        if task.get("spacing") is not None:  # --spacing: the grid instead of the file's
            spacing = np.asarray(task["spacing"], dtype=np.float64)
            affine = np.eye(4)
            affine[:3, :3] = np.diag(spacing)
            affine[:3, 3] = 0.5 * spacing
        mesh, regions = interfaces_from_labels(labels, affine=affine, outside=outside)
        spacing = np.linalg.norm(affine[:3, :3], axis=0)
        origin = affine[:3, :3] @ np.full(3, -0.5) + affine[:3, 3]
        counts = label_counts(labels)
        split = task.get("split_dir")
        stem = os.path.splitext(os.path.basename(output))[0]
        split_paths = {lab: os.path.join(split, f"{stem}_region_{lab}.ply")
                       for lab in counts} if split else {}
        for p in split_paths.values():  # before any work: nothing is replaced unasked
            check_output(p, overwrite=overwrite, inputs=[task["input"]])
        voxel = float(abs(np.linalg.det(affine[:3, :3])))
        before = region_volumes(mesh, regions, outside=outside)
        sweeps = 10 if task.get("sweeps") is None else task["sweeps"]
        smoothed, history, s = mesh, [], None
        if sweeps:
            s = make_smoother(mesh, task.get("method"), regions=regions, outside=outside,
                              **(task.get("options") or {}))
            s.run(sweeps=sweeps, tol=task.get("tol"), progress=task.get("progress", False))
            smoothed, history = s.to_trimesh(), s.history
            rec.update({"method": s.method, "backend": s.backend, "sweeps": sweeps,
                        "rejected": int(sum(h["rejected"] for h in history)),
                        "skipped": int(sum(h.get("skipped", 0) for h in history)),
                        "roughness_before": float(s._rough0),
                        "roughness_after": float(s.geometry.roughness())})
        written.append(save_regions(smoothed, regions, output))
        back_mesh, back_regions = load_regions(output)
        if not (np.array_equal(back_regions, regions)
                and np.array_equal(back_mesh.faces, smoothed.faces)
                and np.array_equal(back_mesh.vertices, smoothed.vertices)):
            raise ValueError(f"{output} does not read back as written (the file was removed)")
        after = region_volumes(back_mesh, back_regions, outside=outside)
        for lab, m in region_meshes(smoothed, regions, outside=outside).items():
            if lab in split_paths:
                written += write_atomic(m, split_paths[lab], overwrite=overwrite)
        per = {}
        for lab, n in counts.items():
            exact = n * voxel
            per[str(lab)] = {"voxels": n, "voxel_volume": exact, "before": before[lab],
                             "after": after[lab],
                             "drift": abs(after[lab] - exact) / exact}
        drift = max(r["drift"] for r in per.values())
        j = junctions(labels, outside=outside)
        rec.update({
            "status": "ok", "quantity": "region volumes", "vertices": int(len(mesh.vertices)),
            "faces": int(len(mesh.faces)), "shape": list(labels.shape),
            "spacing": [float(x) for x in spacing], "origin": [float(x) for x in origin],
            "affine": affine.tolist(),
            "outside": int(outside), "n_regions": len(counts), "regions": per,
            "drift": drift,
            "before": float(sum(before.values())), "after": float(sum(after.values())),
            "triple_line_edges": j["triple_line_edges"],
            "quadruple_points": j["quadruple_points"], "written": written,
            "sweeps_done": len(history), "history": history,
        })
        conserving = s is None or s.conserves
        if drift > DRIFT_LIMIT and conserving:
            worst = max(per, key=lambda k: per[k]["drift"])
            rec["status"] = "failed"
            rec["error"] = (f"region {worst} drifted by {drift:.1e} (more than "
                            f"{DRIFT_LIMIT:.0e}): the volumes were not kept; the file is "
                            f"written ({output}) for inspection")
        elif drift > DRIFT_LIMIT:
            rec["warnings"].append(f"{s.method} conserves nothing: the worst region changed "
                                   f"by {drift:.1e}")
    except Exception as exc:
        if rec["status"] != "ok":
            _remove(written)  # a partial or wrong output is not left behind
        rec["error"] = str(exc) if isinstance(exc, ValueError) else \
            f"{type(exc).__name__}: {exc}"
        rec["status"] = "failed"
    rec["seconds"] = time.perf_counter() - t0
    return rec
