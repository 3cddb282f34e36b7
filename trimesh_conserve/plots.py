"""
Pictures for the command line (``--plot FILE.png``; the ``plot`` extra: matplotlib
for the charts, VTK for the renderings of :mod:`trimesh_conserve.render`).

* a drawing: its loops filled, before and after;
* a mesh: the per-sweep history (drift, largest move and roughness) beside a real
  rendering of every face before and after, with a close-up of what moved most;
* a mesh with regions: coloured per region, the background hidden, cut away;
* a batch: drift and time per file, and a sheet of thumbnails of the results.
"""

import io
import os

import numpy as np
import shapely
import trimesh

from .adapters import PathAdapter
from .atomic import check_output, write_bytes_atomic
from .io import load_geometry
from .regions import interfaces_from_labels, load_labels, load_regions, region_polygons
from .render import render, render_regions

__all__ = ["plot_file", "plot_batch"]


def _pyplot():
    try:  # matplotlib is an extra (plot): loaded on the first picture only
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # (the same extra)
    except ImportError as exc:
        raise ValueError("--plot needs matplotlib: pip install 'trimesh-conserve[plot]'") from exc
    return plt


def _save(fig, path, overwrite):
    check_output(path, overwrite=overwrite)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes_atomic(buf.getvalue(), path)


def _curve_panel(ax, geom, title, colour):
    """Closed loops filled (holes left open: the nonzero rule with their orientation),
    open curves drawn."""
    from matplotlib.patches import PathPatch  # matplotlib is an extra, as in _pyplot
    from matplotlib.path import Path  # (the same extra)

    c = PathAdapter(geom).curves
    verts, codes = [], []
    for k in range(c.n_curves):
        p = c.points[c.offsets[k]:c.offsets[k + 1]]
        if c.closed[k]:
            verts += [*p, p[0]]
            codes += [Path.MOVETO] + [Path.LINETO] * (len(p) - 1) + [Path.CLOSEPOLY]
        else:
            ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.4)
    if verts:
        ax.add_patch(PathPatch(Path(np.asarray(verts), codes), facecolor=colour, alpha=0.45,
                               edgecolor=colour, lw=1.0))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_title(title)
    ax.set_axis_off()


def _history(ax1, record):
    hist = record.get("history") or []
    sweeps = [h["sweep"] for h in hist]
    drift = [max(h["drift"], 1e-17) for h in hist]
    ax1.semilogy(sweeps, drift, "o-", color="C0", label="drift")
    ax1.semilogy(sweeps, [max(h["max_move"], 1e-17) for h in hist], "s-", color="C1",
                 label="largest move")
    ax1.set_xlabel("sweep")
    ax1.set_ylabel("relative drift, largest move")
    lines, labels = ax1.get_legend_handles_labels()
    if hist and "roughness" in hist[0]:
        ax2 = ax1.twinx()
        ax2.plot([0] + sweeps, [record["roughness_before"]] + [h["roughness"] for h in hist],
                 "^-", color="C2", label="roughness (deg)")
        ax2.set_ylabel("mean dihedral angle (deg)")
        l2, lab2 = ax2.get_legend_handles_labels()
        lines, labels = lines + l2, labels + lab2
    if lines:
        ax1.legend(lines, labels, loc="upper right")


def _caption(record):
    parts = [record.get("method") or "not smoothed", f"{record.get('sweeps_done', 0)} sweeps",
             f"drift {record.get('drift', 0.0):.1e}"]
    if record.get("roughness_before") is not None:
        parts.append(f"roughness {record['roughness_before']:.2f} -> "
                     f"{record['roughness_after']:.2f} deg")
    return ", ".join(parts)


def plot_file(record, path, overwrite=False):
    """
    Picture of one smoothed file, from its report record: a mesh rendered before and
    after from one camera with a close-up of the patch that moved most (VTK), beside
    the per-sweep history; a drawing's loops filled, before and after.
    """
    plt = _pyplot()
    before = load_geometry(record["input"])
    after = load_geometry(record["output"])
    check_output(path, overwrite=overwrite)
    if record.get("kind") == "curve":
        fig, (a, b) = plt.subplots(1, 2, figsize=(13, 6.5))
        _curve_panel(a, before, f"before: area {record['before']:.6g}", "0.45")
        _curve_panel(b, after, f"after: area {record['after']:.6g}", "C0")
        fig.suptitle(_caption(record))
        _save(fig, path, overwrite)
        plt.close(fig)
        return path
    if isinstance(before, trimesh.Scene):  # drawn as one mesh in world coordinates
        before, after = before.to_mesh(), after.to_mesh()
    image = render(after, before=before if len(before.vertices) == len(after.vertices)
                   else None, captions=("before", "after: " + _caption(record)))
    fig = plt.figure(figsize=(20, 9.5))
    grid = fig.add_gridspec(1, 2, width_ratios=(1, 2.4))
    _history(fig.add_subplot(grid[0, 0]), record)
    ax = fig.add_subplot(grid[0, 1])
    ax.imshow(image)
    ax.set_axis_off()
    fig.suptitle(_caption(record))
    _save(fig, path, overwrite)
    plt.close(fig)
    return path


#: the most thumbnails on a batch sheet
MAX_THUMBNAILS = 50


def thumbnail(record, size=(320, 260)):
    """A small rendering of one result of a batch record, or None (drawings)."""
    if record.get("kind") == "labels":
        mesh, regions = load_regions(record["output"])
        return render_regions(mesh, regions, outside=record.get("outside", -1), size=size,
                              triple_lines=False)
    if record.get("kind") in ("surface", "scene"):
        geom = load_geometry(record["output"])
        if isinstance(geom, trimesh.Scene):
            geom = geom.to_mesh()
        return render(geom, size=size)
    return None


def _sheet(images, columns=10):
    h, w = images[0].shape[:2]
    rows = -(-len(images) // columns)
    cols = min(columns, len(images))
    out = np.full((rows * h, cols * w, 3), 255, dtype=np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = im
    return out


def plot_batch(report, path, overwrite=False):
    """Drift and time per file of a batch report, and a sheet of thumbnails of the
    results (at most :data:`MAX_THUMBNAILS`)."""
    plt = _pyplot()
    check_output(path, overwrite=overwrite)
    files = [r for r in report["files"] if r["status"] == "ok"]
    names = [os.path.basename(r["input"]) for r in files]
    thumbs, captions = [], []
    for r in files[:MAX_THUMBNAILS]:
        im = thumbnail(r)
        if im is not None:
            thumbs.append(im)
            captions.append(os.path.basename(r["output"]))
    chart_h = max(3, 0.25 * len(files) + 1.5)
    sheet = _sheet(thumbs) if thumbs else None
    sheet_h = 0 if sheet is None else 12 * sheet.shape[0] / sheet.shape[1]
    fig = plt.figure(figsize=(12, chart_h + sheet_h))
    grid = fig.add_gridspec(2 if sheet is not None else 1, 2, hspace=0.35,
                            height_ratios=(chart_h, sheet_h) if sheet is not None else None)
    a, b = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    y = np.arange(len(files))
    a.barh(y, [max(r["drift"], 1e-17) for r in files], color="C0")
    a.set_xscale("log")
    a.set_yticks(y, names)
    a.set_xlabel("relative drift of the conserved quantity")
    b.barh(y, [r["seconds"] or 0.0 for r in files], color="C1")
    b.set_yticks(y, [""] * len(y))
    b.set_xlabel("seconds")
    if sheet is not None:
        ax = fig.add_subplot(grid[1, :])
        ax.imshow(sheet)
        ax.set_axis_off()
        more = f" (the first {MAX_THUMBNAILS})" if len(files) > MAX_THUMBNAILS else ""
        ax.set_title(f"the results{more}: " + ", ".join(captions[:6])
                     + (", ..." if len(captions) > 6 else ""), fontsize=9)
    fig.suptitle(f"{report['succeeded']} ok, {report['failed']} failed, "
                 f"{report['skipped']} skipped, {report['seconds']:.1f} s")
    _save(fig, path, overwrite)
    plt.close(fig)
    return path


def plot_regions(record, path, overwrite=False, hide=None):
    """
    Picture of a mesh with regions (from a ``labels`` record): the staircase before
    and the smoothed mesh after, from one camera, every region in its colour, the
    background hidden, an octant cut away and the triple lines drawn (VTK).
    """
    check_output(path, overwrite=overwrite)
    mesh, regions = load_regions(record["output"])
    outside = record.get("outside", -1)
    before = None
    if record.get("sweeps_done"):
        labels, affine = load_labels(record["input"], affine=True)
        if record.get("affine") is not None:
            affine = np.asarray(record["affine"])
        stairs, stair_regions = interfaces_from_labels(labels, affine=affine, outside=outside)
        if np.array_equal(stair_regions, regions):
            before = stairs
    caption = (f"{record['n_regions']} regions, {len(mesh.faces)} faces; "
               + _caption(record))
    render_regions(mesh, regions, path, before=before, outside=outside, hide=hide,
                   captions=(("before: the voxel staircase", "after: " + caption)
                             if before is not None else (caption,)),
                   overwrite=overwrite)
    return path


def _map_panel(ax, polygons, title):
    """A region map's polygons, filled by label (holes open), edges drawn thin."""
    from matplotlib.collections import PathCollection  # matplotlib is an extra
    from matplotlib.path import Path  # (the same extra)

    paths, colours = [], []
    cmap = _pyplot().get_cmap("tab20")
    for label, poly in polygons.items():
        rings = [r for p in shapely.get_parts(poly)
                 for r in [p.exterior, *p.interiors]]
        verts = [np.asarray(r.coords) for r in rings]
        codes = [np.r_[Path.MOVETO, np.full(len(v) - 2, Path.LINETO), Path.CLOSEPOLY]
                 for v in verts]
        paths.append(Path(np.concatenate(verts), np.concatenate(codes).astype(np.uint8)))
        colours.append(cmap((label * 7) % 20))
    ax.add_collection(PathCollection(paths, facecolors=colours, edgecolors="k",
                                     linewidths=0.4))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_title(title)
    ax.set_axis_off()


def plot_region_map(before, after, regions, path, overwrite=False, outside=-1,
                    titles=("staircase", "smoothed")):
    """
    A region map before and after smoothing, side by side: every region filled
    (:func:`trimesh_conserve.region_polygons`), written atomically to ``path`` (PNG).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    for ax, geom, title in zip(axes, (before, after), titles):
        _map_panel(ax, region_polygons(geom, regions, outside=outside), title)
        ax.invert_yaxis()  # image rows go down, as the picture is seen
    try:
        _save(fig, path, overwrite)
    finally:
        plt.close(fig)
