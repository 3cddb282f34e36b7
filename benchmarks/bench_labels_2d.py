"""
2-D label images to smooth polygon maps: ours (exact areas, moving junctions) against
the GIS route, pixel polygons simplified as a coverage (``shapely.coverage_simplify``,
a Visvalingam-Whyatt simplification that keeps the coverage valid). The pixel
polygons are what ``rasterio.features.shapes`` gives; here they come from the
unsmoothed map (the same polygons, without needing rasterio).

For each map: extraction time, smoothing time, per-region area error (median and
worst), coverage validity, the roughness (total turning per unit boundary length,
degrees per pixel) and, for ours, the mean |junction angle - 120| before and after.
Their tolerance is picked from a few so that their roughness is closest to ours.
Writes a PNG of a crop: the staircase, theirs, ours.

    python benchmarks/bench_labels_2d.py [--size 2048] [--regions 2000] [--sweeps 20]
"""

import argparse
import time

import numpy as np
import shapely
from scipy.spatial import cKDTree

from _common import print_table

import trimesh_conserve as tc
from trimesh_conserve.regions.plane import junction_angles

TOLERANCES = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0)


def voronoi_map(n, k, seed=0):
    rng = np.random.default_rng(seed)
    seeds = rng.random((k, 2)) * n
    yy, xx = np.mgrid[:n, :n]
    return cKDTree(seeds).query(np.column_stack([yy.ravel(), xx.ravel()]))[1].reshape(n, n)


def nuclei_map():
    """A real segmentation: scikit-image's nuclei sample, thresholded and labelled."""
    try:
        from skimage import data, filters, measure, morphology
    except ImportError:
        return None
    img = data.human_mitosis()
    mask = img > filters.threshold_otsu(img)
    mask = morphology.remove_small_objects(mask, 20)
    return measure.label(mask)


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
    their_valid = bool(shapely.coverage_is_valid(simple))
    row = {
        "map": name, "pixels": f"{labels.shape[0]}x{labels.shape[1]}", "regions": len(exact),
        "extract s": f"{t_extract:.2f}", "ours s": f"{t_ours:.2f}",
        "theirs s": f"{t_theirs:.2f} (tol {tol:g})",
        "area error ours": f"{ours_err[0]:.0e} / {ours_err[1]:.0e}",
        "area error theirs": f"{their_err[0]:.1e} / {their_err[1]:.1e}",
        "valid ours/theirs": f"{ours_valid}/{their_valid}",
        "roughness ours/theirs": f"{ours_rough:.1f}/{their_rough:.1f}",
        "junction err": f"{np.abs(a0 - 120).mean():.1f} -> {np.abs(a1 - 120).mean():.1f}",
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
    rows = []
    row, data = run_map("voronoi", voronoi_map(args.size, args.regions), args.sweeps)
    rows.append(row)
    print(row, flush=True)
    nuclei = nuclei_map()
    if nuclei is not None:
        row, _ = run_map("nuclei (skimage)", nuclei, args.sweeps)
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
