"""
Pictures for the command line (``--plot FILE.png``; needs matplotlib).

* a curve: before and after drawn over each other;
* a surface: the per-sweep history (volume drift, largest move and roughness) and a
  before/after rendering of the mesh;
* a batch: drift and time per file.
"""

import io
import os

import numpy as np
import trimesh

from .adapters import PathAdapter
from .atomic import check_output, write_bytes_atomic
from .io import load_geometry
from .regions import load_regions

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


def _equal_axes(ax, v):
    """The same scale on the three axes, around the points ``v``; no axes drawn."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_axis_off()


def _render(ax, mesh, title, max_faces=20000):
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    if len(f) > max_faces:
        f = f[np.linspace(0, len(f) - 1, max_faces).astype(int)]
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
    light = np.array([0.4, 0.3, 0.87])
    shade = 0.35 + 0.65 * np.clip(normals @ light, 0, 1)
    coll = ax.plot_trisurf(v[:, 0], v[:, 1], v[:, 2], triangles=f, linewidth=0,
                           antialiased=False)
    coll.set_facecolor(np.column_stack((0.55 * shade, 0.65 * shade, 0.85 * shade,
                                        np.ones_like(shade))))
    _equal_axes(ax, v)
    ax.set_title(title)


def plot_file(record, path, overwrite=False):
    """Picture of one smoothed file, from its report record."""
    plt = _pyplot()
    before = load_geometry(record["input"])
    after = load_geometry(record["output"])
    if record.get("kind") == "curve":
        fig, ax = plt.subplots(figsize=(7, 7))
        for geom, style, label in ((before, dict(color="0.6", lw=1.0), "before"),
                                   (after, dict(color="C0", lw=1.4), "after")):
            c = PathAdapter(geom).curves
            for k in range(c.n_curves):
                p = c.points[c.offsets[k]:c.offsets[k + 1]]
                if c.closed[k]:
                    p = np.vstack((p, p[:1]))
                ax.plot(p[:, 0], p[:, 1], label=label if k == 0 else None, **style)
        ax.set_aspect("equal")
        ax.legend()
        ax.set_title(f"{record['method']}, {record['sweeps_done']} sweeps: area "
                     f"{record['before']:.6g} -> {record['after']:.6g} "
                     f"(drift {record['drift']:.1e})")
        _save(fig, path, overwrite)
        plt.close(fig)
        return path
    hist = record.get("history") or []
    fig = plt.figure(figsize=(13, 4.5))
    ax1 = fig.add_subplot(1, 3, 1)
    sweeps = [h["sweep"] for h in hist]
    drift = [max(h["drift"], 1e-17) for h in hist]
    ax1.semilogy(sweeps, drift, "o-", color="C0", label="volume drift")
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
    ax1.legend(lines, labels, loc="upper right")
    ax1.set_title(f"{record['method']}: roughness {record['roughness_before']:.2f} -> "
                  f"{record['roughness_after']:.2f} deg")
    if isinstance(before, trimesh.Scene):  # drawn as one mesh in world coordinates
        before, after = before.to_mesh(), after.to_mesh()
    _render(fig.add_subplot(1, 3, 2, projection="3d"), before, "before")
    _render(fig.add_subplot(1, 3, 3, projection="3d"), after, "after")
    _save(fig, path, overwrite)
    plt.close(fig)
    return path


def plot_batch(report, path, overwrite=False):
    """Drift and time per file of a batch report."""
    plt = _pyplot()
    files = [r for r in report["files"] if r["status"] == "ok"]
    names = [os.path.basename(r["input"]) for r in files]
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, max(3, 0.25 * len(files) + 1.5)))
    y = np.arange(len(files))
    a.barh(y, [max(r["drift"], 1e-17) for r in files], color="C0")
    a.set_xscale("log")
    a.set_yticks(y, names)
    a.set_xlabel("relative drift of the conserved quantity")
    b.barh(y, [r["seconds"] for r in files], color="C1")
    b.set_yticks(y, [""] * len(y))
    b.set_xlabel("seconds")
    fig.suptitle(f"{report['succeeded']} ok, {report['failed']} failed, "
                 f"{report['skipped']} skipped, {report['seconds']:.1f} s")
    _save(fig, path, overwrite)
    plt.close(fig)
    return path


def plot_regions(record, path, overwrite=False, max_faces=40000):
    """Picture of a mesh with regions (from a ``labels`` record), coloured by region."""
    plt = _pyplot()
    mesh, regions = load_regions(record["output"])
    outside = record.get("outside", -1)
    # colour each face by the region it bounds, the non-outside one on the box
    owner = np.where(regions[:, 1] != outside, regions[:, 1], regions[:, 0])
    f = np.asarray(mesh.faces)
    keep = np.arange(len(f))
    if len(f) > max_faces:
        keep = np.linspace(0, len(f) - 1, max_faces).astype(int)
    v = np.asarray(mesh.vertices)
    labels, index = np.unique(owner, return_inverse=True)
    cmap = plt.get_cmap("tab20")
    colours = cmap(index[keep] % 20)
    n = np.cross(v[f[keep, 1]] - v[f[keep, 0]], v[f[keep, 2]] - v[f[keep, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    shade = 0.45 + 0.55 * np.abs(n @ np.array([0.4, 0.3, 0.87]))
    colours[:, :3] = np.clip(colours[:, :3] * shade[:, None], 0.0, 1.0)
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="3d")
    coll = ax.plot_trisurf(v[:, 0], v[:, 1], v[:, 2], triangles=f[keep], linewidth=0,
                           antialiased=False)
    coll.set_facecolor(colours)
    _equal_axes(ax, v)
    ax.set_title(f"{len(labels)} regions, {len(f)} faces; worst volume drift "
                 f"{record['drift']:.1e}")
    _save(fig, path, overwrite)
    plt.close(fig)
