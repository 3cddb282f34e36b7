"""
2-D label images to smooth polygon maps: ours (exact areas, moving junctions) against
the GIS route, pixel polygons simplified as a coverage (``shapely.coverage_simplify``,
a Visvalingam-Whyatt simplification that keeps the coverage valid). The pixel
polygons are what ``rasterio.features.shapes`` gives, noded at every pixel corner
(shapes' own keep only the corners of each outline, so they are not a coverage GEOS
takes: reported); their time is shapes + simplify.

Maps: a Voronoi map; a slice of the facies volume of ``../shared/labels`` when it is
there (real geology: five labels, thin channels); scikit-image's ``coins`` photograph
segmented by its watershed tutorial, when scikit-image is installed (a real image).

For each map: extraction time, smoothing time, per-region area error (median and
worst), coverage validity, the roughness (total turning per unit boundary length,
degrees per pixel) and the mean |junction angle - 120| at the triple junctions off
the border, for both measured the same way on the polygons (each boundary's
direction from the junction to the point 3 pixels along it), and for ours also
before and after by ``junction_angles``. Their tolerance is picked from a few so that
their roughness is closest to ours. Writes a PNG of a crop: the staircase, theirs,
ours.

    python benchmarks/bench_labels_2d.py [--size 2048] [--regions 2000] [--sweeps 20]
"""

import argparse
import os
import time

import numpy as np
import shapely
import shapely.geometry
from scipy.spatial import cKDTree

from _common import print_table

import trimesh_conserve as tc
from trimesh_conserve.regions.plane import junction_angles

TOLERANCES = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)


def voronoi_map(n, k, seed=0):
    rng = np.random.default_rng(seed)
    seeds = rng.random((k, 2)) * n
    yy, xx = np.mgrid[:n, :n]
    return cKDTree(seeds).query(np.column_stack([yy.ravel(), xx.ravel()]))[1].reshape(n, n)


FACIES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared",
                      "labels", "channels_facies.npz")


def facies_slice(z=50):
    """A real label map: one slice of the facies volume (absent without ../shared)."""
    if not os.path.exists(FACIES):
        return None
    with np.load(FACIES) as f:
        return np.ascontiguousarray(f["labels"][:, :, z]).astype(np.int64)


def coins_map():
    """A real segmentation: scikit-image's coins photograph, by its watershed tutorial
    (Sobel elevation, markers below 30 and above 150, holes filled, coins labelled)."""
    try:
        from scipy import ndimage
        from skimage import data, filters, measure, segmentation
    except ImportError:
        return None
    img = data.coins()
    markers = np.zeros_like(img, dtype=np.int64)
    markers[img < 30], markers[img > 150] = 1, 2
    seg = segmentation.watershed(filters.sobel(img), markers)
    coins = ndimage.binary_fill_holes(seg == 2)
    return measure.label(coins).astype(np.int64)


def gis_polygons(labels):
    """The pixel polygons of every label by ``rasterio.features.shapes`` (None without
    rasterio), in the same pixel coordinates as ours (x the column, y the row)."""
    # (timed and checked as a coverage; the simplification runs on noded polygons)
    try:
        from rasterio import features
    except ImportError:
        return None
    parts = {}
    for geom, value in features.shapes(labels.astype(np.int32)):
        parts.setdefault(int(value), []).append(shapely.geometry.shape(geom))
    return {k: shapely.union_all(v) if len(v) > 1 else v[0] for k, v in sorted(parts.items())}


def coverage_junctions(polys, shape, along=3.0):
    """
    mean |angle - 120| at the triple junctions off the border of a polygon coverage,
    each boundary's direction taken from the junction to the point ``along`` pixels
    along it (measured the same way on any coverage whose neighbours share vertices).
    """
    rings = [np.asarray(r.coords) for p in polys for q in shapely.get_parts(p)
             for r in [q.exterior, *q.interiors]]
    seg = np.concatenate([np.stack([r[:-1], r[1:]], axis=1) for r in rings])
    pts, inv = np.unique(seg.reshape(-1, 2), axis=0, return_inverse=True)
    e = np.sort(inv.reshape(-1, 2), axis=1)
    e = np.unique(e[e[:, 0] != e[:, 1]], axis=0)
    nbr = [[] for _ in range(len(pts))]
    for a, b in e:
        nbr[a].append(b)
        nbr[b].append(a)
    h, w = shape
    errors = []
    for j in range(len(pts)):
        x, y = pts[j]
        if len(nbr[j]) != 3 or x <= 0 or y <= 0 or x >= w or y >= h:
            continue
        theta = []
        for first in nbr[j]:
            prev, cur, left = j, first, along
            p = pts[j]
            while True:
                d = np.linalg.norm(pts[cur] - p)
                if d >= left or len(nbr[cur]) != 2:
                    end = p + (pts[cur] - p) * min(1.0, left / d) if d > 0 else p
                    break
                left -= d
                p = pts[cur]
                prev, cur = cur, nbr[cur][0] if nbr[cur][0] != prev else nbr[cur][1]
            theta.append(np.arctan2(*(end - pts[j])[::-1]))
        theta = np.sort(theta)
        gaps = np.degrees(np.diff(np.r_[theta, theta[0] + 2 * np.pi]))
        errors.append(np.abs(gaps - 120).mean())
    return float(np.mean(errors)) if errors else float("nan")


def turning(coords, closed):
    """Roughness: total absolute turning (degrees) per unit boundary length, along
    polylines given as a list of (n, 2) arrays (comparable across vertex densities)."""
    total, length = 0.0, 0.0
    for c in coords:
        if closed:
            c = np.vstack([c[-2:-1], c])
        d = np.diff(c, axis=0)
        d = d[np.linalg.norm(d, axis=1) > 0]
        length += float(np.linalg.norm(d, axis=1).sum()) - (
            float(np.linalg.norm(d[0])) if closed and len(d) else 0.0)
        if len(d) < 2:
            continue
        a = np.arctan2(d[:, 1], d[:, 0])
        total += float(np.degrees(np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)).sum())
    return total / length if length else 0.0


def area_errors(areas, exact):
    e = np.array([abs(areas[k] - exact[k]) / exact[k] for k in exact])
    return float(np.median(e)), float(e.max())


def run_map(name, labels, sweeps):
    labs, counts = np.unique(labels, return_counts=True)
    exact = {int(k): float(c) for k, c in zip(labs, counts)}
    t = time.perf_counter()
    path, regions = tc.interfaces_from_labels(labels)
    t_extract = time.perf_counter() - t
    _, a0 = junction_angles(path, regions)
    t = time.perf_counter()
    out = tc.smooth(path, "area-edge", regions=regions, sweeps=sweeps)
    t_ours = time.perf_counter() - t
    _, a1 = junction_angles(out, regions)
    polys = tc.region_polygons(out, regions)
    ours_rough = turning([np.asarray(e.discrete(out.vertices)) for e in out.entities], False)
    ours_err = area_errors({k: p.area for k, p in polys.items()}, exact)
    ours_valid = bool(shapely.coverage_is_valid(list(polys.values())))
    # theirs: the pixel polygons, simplified as a coverage
    t = time.perf_counter()
    shapes = gis_polygons(labels)
    t_gis = time.perf_counter() - t
    # rasterio's polygons keep only the corners of each outline, so a neighbour's
    # vertex lies inside an edge: GEOS does not take them as a coverage. They are
    # simplified here as the unsmoothed map's own polygons, the same outlines with
    # every pixel corner (noded)
    shapes_valid = (bool(shapely.coverage_is_valid(np.array(list(shapes.values()))))
                    if shapes is not None else None)
    pixel = tc.region_polygons(path, regions)
    keys = list(pixel)
    best = None
    for tol in TOLERANCES:
        t = time.perf_counter()
        simple = shapely.coverage_simplify(np.array([pixel[k] for k in keys]), tol)
        dt = time.perf_counter() - t
        rings = [np.asarray(r.coords) for p in simple for q in shapely.get_parts(p)
                 for r in [q.exterior, *q.interiors]]
        rough = turning(rings, True)
        if best is None or abs(rough - ours_rough) < abs(best[1] - ours_rough):
            best = (tol, rough, simple, dt)
    tol, their_rough, simple, t_theirs = best
    their_err = area_errors({k: p.area for k, p in zip(keys, simple)}, exact)
    ours_j = coverage_junctions(list(polys.values()), labels.shape)
    their_j = coverage_junctions(list(simple), labels.shape)
    their_valid = bool(shapely.coverage_is_valid(simple))
    row = {
        "map": name, "pixels": f"{labels.shape[0]}x{labels.shape[1]}", "regions": len(exact),
        "extract s": f"{t_extract:.2f}", "ours s": f"{t_ours:.2f}",
        "theirs s": f"{t_gis:.2f} + {t_theirs:.2f} (tol {tol:g})",
        "area error ours": f"{ours_err[0]:.0e} / {ours_err[1]:.0e}",
        "area error theirs": f"{their_err[0]:.1e} / {their_err[1]:.1e}",
        "valid ours/theirs": f"{ours_valid}/{their_valid}",
        "shapes() a coverage": "-" if shapes_valid is None else str(shapes_valid),
        "roughness ours/theirs": f"{ours_rough:.1f}/{their_rough:.1f}",
        "junction err ours": (f"{np.abs(a0 - 120).mean():.1f} -> {np.abs(a1 - 120).mean():.1f}"
                              if len(a0) else "no triple junctions"),
        "junction err 3 px ours/theirs": (f"{ours_j:.1f}/{their_j:.1f} ({len(a0)})"
                                          if len(a0) else "-"),
    }
    return row, (path, out, regions, pixel, dict(zip(keys, simple)))


def picture(png, data, crop):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path, out, regions, pixel, simple = data
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
    polys = tc.region_polygons(out, regions)
    box = shapely.box(*crop)
    for ax, shapes, title in zip(axes, (pixel, simple, polys),
                                 ("staircase", "coverage_simplify", "ours (area-edge)")):
        for k, p in shapes.items():
            c = shapely.intersection(p, box)
            for q in shapely.get_parts(c):
                if q.geom_type != "Polygon" or q.is_empty:
                    continue
                x, y = q.exterior.xy
                ax.fill(x, y, color=plt.get_cmap("tab20")((k * 7) % 20), ec="k", lw=0.5)
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.invert_yaxis()
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    print(f"plot: {png}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--regions", type=int, default=2000)
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--png", default="bench_labels_2d.png")
    args = ap.parse_args()
    # load the compiled kernels once (numba's cache), outside every timing
    small = voronoi_map(32, 4)
    tc.smooth(*tc.interfaces_from_labels(small)[:1], "area-edge",
              regions=tc.interfaces_from_labels(small)[1], sweeps=1)
    rows = []
    row, data = run_map("voronoi", voronoi_map(args.size, args.regions), args.sweeps)
    rows.append(row)
    print(row, flush=True)
    for name, labels in (("facies slice (../shared)", facies_slice()),
                         ("coins (skimage watershed)", coins_map())):
        if labels is None:
            print(f"{name}: not available here")
            continue
        row, _ = run_map(name, labels, args.sweeps)
        rows.append(row)
        print(row, flush=True)
    print()
    print_table(rows, list(rows[0]))
    s = args.size
    try:
        picture(args.png, data, (0, 0, min(s, 160), min(s, 120)))
    except ImportError:
        pass


if __name__ == "__main__":
    main()
