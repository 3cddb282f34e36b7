"""
One 2-D label image to a smoothed polygon map (``trimesh-conserve labels image.npy
map.geojson``): extraction, smoothing with regions, the file, and the record of every
region's area before and after.
"""

import time
import warnings

import numpy as np

from ..api import make_smoother
from ..atomic import check_output
from ..plots import plot_region_map
from ..regions import interfaces_from_labels
from ..regions.maps import check_map_output, load_label_image, save_map
from ..regions.plane import junction_angles, region_areas, vertex_roles

__all__ = ["map_file", "map_report_lines", "describe_image", "MAP_OPTIONS"]

#: the options a map's smoothing takes from the command line
MAP_OPTIONS = ("relax", "guard", "backend", "fix_junctions")

#: a conserving run whose worst region drifts more than this is a failure
DRIFT_LIMIT = 1e-9


def map_file(task):
    """
    Smooth one 2-D label image into a polygon map; never raises an Exception.

    ``task`` holds ``input``, ``output`` and optionally ``spacing``, ``outside``,
    ``sweeps``, ``method`` (default ``area-edge``), ``options``, ``overwrite``.

    Returns
    -------
    record : dict
      Every region's pixel count, exact area, area in the file and drift, the
      junctions and border vertices, and the mean |junction angle - 120| before and
      after.
    """
    t0 = time.perf_counter()
    rec = {"input": task["input"], "output": task["output"], "status": "failed",
           "error": None, "kind": "map", "method": None, "sweeps": 0, "warnings": []}
    try:
        output = task["output"]
        check_map_output(output)
        ignored = sorted(set(task.get("options") or {}) - set(MAP_OPTIONS))
        if ignored:
            raise ValueError(f"a 2-D map takes no option {', '.join(ignored)}: drop it "
                             f"(it takes {', '.join(MAP_OPTIONS)})")
        check_output(output, overwrite=task.get("overwrite", False), inputs=[task["input"]])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            labels, spacing, origin, crs = load_label_image(task["input"])
        rec["warnings"] += [str(w.message) for w in caught]
        if task.get("spacing") is not None:  # the grid given: from 0, in no CRS
            s = np.asarray(task["spacing"], dtype=np.float64).reshape(-1)
            spacing, origin, crs = (s[:2] if len(s) == 3 else s), np.zeros(2), None
        outside = task.get("outside", -1)
        path, regions = interfaces_from_labels(labels, spacing=spacing, origin=origin,
                                               outside=outside)
        before = region_areas(path, regions, outside=outside)
        _, angles0 = junction_angles(path, regions, outside=outside)
        sweeps = 10 if task.get("sweeps") is None else task["sweeps"]
        smoothed, s, history = path, None, []
        if sweeps:
            s = make_smoother(path, task.get("method") or "area-edge", regions=regions,
                              outside=outside, **(task.get("options") or {}))
            s.run(sweeps=sweeps, tol=task.get("tol"), progress=task.get("progress", False))
            smoothed, history = s.result(), s.history
            rec.update({"method": s.method, "backend": s.backend, "sweeps": sweeps,
                        "rejected": int(sum(h["rejected"] for h in history))})
        save_map(smoothed, regions, output, outside=outside, crs=crs,
                 overwrite=task.get("overwrite", False))
        if task.get("plot"):
            plot_region_map(path, smoothed, regions, task["plot"], outside=outside,
                            overwrite=task.get("overwrite", False))
        after = region_areas(smoothed, regions, outside=outside)
        _, angles1 = junction_angles(smoothed, regions, outside=outside)
        pixel = float(spacing[0] * spacing[1])
        counts = dict(zip(*np.unique(labels, return_counts=True)))
        per = {}
        for lab, n in counts.items():
            exact = int(n) * pixel
            per[str(int(lab))] = {"pixels": int(n), "pixel_area": exact,
                                  "before": before[int(lab)], "after": after[int(lab)],
                                  "drift": abs(after[int(lab)] - exact) / exact}
        drift = max(r["drift"] for r in per.values())
        degree, on_border = vertex_roles(path, regions)
        rec.update({
            "status": "ok", "quantity": "region areas", "shape": list(labels.shape),
            "spacing": [float(x) for x in spacing], "origin": [float(x) for x in origin],
            "crs": crs,
            "outside": int(outside), "n_regions": len(per), "regions": per, "drift": drift,
            "chains": len(path.entities), "vertices": int(len(path.vertices)),
            "junctions": int((degree > 2).sum()),
            "triple_junctions": int(len(angles0)),
            "border_vertices": int(on_border.sum()),
            "angle_error_before": float(np.abs(angles0 - 120).mean()) if len(angles0) else 0.0,
            "angle_error_after": float(np.abs(angles1 - 120).mean()) if len(angles1) else 0.0,
            "sweeps_done": len(history), "history": history, "written": [output],
        })
        if drift > DRIFT_LIMIT and (s is None or s.conserves):
            rec["status"] = "failed"
            rec["error"] = (f"the worst region drifted by {drift:.1e}: the areas were not kept; "
                            f"the file is written ({output}) for inspection")
        elif drift > DRIFT_LIMIT:
            rec["warnings"].append(f"{s.method} conserves nothing: the worst region changed "
                                   f"by {drift:.1e}")
    except Exception as exc:
        rec["error"] = str(exc) if isinstance(exc, ValueError) else \
            f"{type(exc).__name__}: {exc}"
        rec["status"] = "failed"  # outputs are written atomically: nothing partial is left
    rec["seconds"] = time.perf_counter() - t0
    return rec


def map_report_lines(rec):
    """The lines the command line prints for a finished map record."""
    shape = "x".join(map(str, rec["shape"]))
    lines = [
        f"{rec['input']} -> {rec['output']}  [{shape} pixels, {rec['n_regions']} regions, "
        f"{rec['chains']} chains, {rec['seconds']:.2f} s]",
        f"  pixel {rec['spacing'][0]:g} x {rec['spacing'][1]:g}, corner "
        f"({rec['origin'][0]:.10g}, {rec['origin'][1]:.10g})"
        + (f", CRS {rec['crs']}" if rec.get("crs") else ""),
        f"  junctions {rec['junctions']} ({rec['triple_junctions']} triple, inside), border "
        f"vertices {rec['border_vertices']}; "
        + (f"{rec['method']}, {rec['sweeps_done']} sweeps, rejected {rec['rejected']}"
           if rec["sweeps_done"] else "not smoothed (--sweeps 0)"),
        f"  mean |junction angle - 120| {rec['angle_error_before']:.2f} -> "
        f"{rec['angle_error_after']:.2f} deg",
        f"  {'region':>8} {'pixels':>9} {'pixel area':>14} {'after':>16} {'rel. drift':>10}"]
    lines += [f"  {lab:>8} {r['pixels']:>9} {r['pixel_area']:>14.8g} {r['after']:>16.10g} "
              f"{r['drift']:>10.1e}" for lab, r in rec["regions"].items()]
    lines.append(f"  worst relative drift {rec['drift']:.1e}")
    return lines


def describe_image(labels, outside):
    """What ``trimesh-conserve info`` says of a 2-D label image (a checked int array)."""
    path, regions = interfaces_from_labels(labels, outside=outside)
    values, counts = np.unique(labels, return_counts=True)
    degree, border = vertex_roles(path, regions)
    J, angles = junction_angles(path, regions, outside=outside)
    return {
        "kind": "label image (2-D)",
        "shape": "x".join(map(str, labels.shape)),
        "outside": int(outside),
        "regions": int(len(values)),
        "pixel_counts": [f"{int(v)}: {int(c)}" for v, c in zip(values, counts)],
        "chains": int(len(path.entities)),
        "junctions": int((degree > 2).sum()),
        "triple_junctions_inside": int(len(J)),
        "corner_touches": int((degree == 4).sum()),
        "border_vertices": int(border.sum()),
        "junction_angle_error": float(np.abs(angles - 120).mean()) if len(angles) else 0.0,
    }
