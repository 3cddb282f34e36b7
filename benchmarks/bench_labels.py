"""
Labelled volumes: extracting every region's interfaces from a Potts grain structure,
next to scikit-image's marching cubes on one label and VTK's SurfaceNets (pyvista's
``contour_labels``) on all labels, in the same run; time and peak memory.

    python benchmarks/bench_labels.py [--size 256] [--grains 1000]
"""

import argparse
import time

import numpy as np

from _common import PeakRSS, print_table

import trimesh_conserve as tc
from trimesh_conserve.regions import label_counts


def timed(func):
    with PeakRSS() as mem:
        t0 = time.perf_counter()
        out = func()
        seconds = time.perf_counter() - t0
    return seconds, mem.delta, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--grains", type=int, default=1000)
    ap.add_argument("--sweeps", type=int, default=8)
    args = ap.parse_args()
    n = args.size
    t0 = time.perf_counter()
    labels = tc.potts_grains((n, n, n), seeds=args.grains, sweeps=args.sweeps, seed=0)
    made = time.perf_counter() - t0
    print(f"Potts volume {n}^3, {labels.max() + 1} grains, made in {made:.1f} s "
          f"({args.sweeps} Monte Carlo sweeps)\n")
    rows = []
    s, mb, (mesh, regions) = timed(lambda: tc.interfaces_from_labels(labels))
    rows.append({"operation": "interfaces_from_labels (all regions)", "s": f"{s:.2f}",
                 "peak MiB (added)": f"{mb:.0f}", "faces": len(mesh.faces)})
    s2, mb2, vols = timed(lambda: tc.region_volumes(mesh, regions))
    counts = label_counts(labels)
    worst = max(abs(vols[k] / c - 1) for k, c in counts.items())
    rows.append({"operation": "region_volumes (sigma-sum)", "s": f"{s2:.2f}",
                 "peak MiB (added)": f"{mb2:.0f}", "faces": ""})
    try:
        from skimage.measure import marching_cubes

        one = (labels == 0).astype(np.float32)
        s3, mb3, (v, f, _, _) = timed(lambda: marching_cubes(np.pad(one, 1), 0.5))
        rows.append({"operation": "skimage marching_cubes (one label)", "s": f"{s3:.2f}",
                     "peak MiB (added)": f"{mb3:.0f}", "faces": len(f)})
    except ImportError:
        rows.append({"operation": "skimage marching_cubes", "s": "not installed"})
    try:
        import pyvista as pv


        def nets(smoothing):
            grid = pv.ImageData(dimensions=labels.shape)
            grid.point_data["labels"] = (labels + 1).ravel(order="F")
            return grid.contour_labels("all", smoothing=smoothing, background_value=0)

        s4, mb4, out = timed(lambda: nets(False))
        rows.append({"operation": "VTK SurfaceNets, all labels, no smoothing",
                     "s": f"{s4:.2f}", "peak MiB (added)": f"{mb4:.0f}",
                     "faces": out.n_cells})
        s5, mb5, out = timed(lambda: nets(True))
        rows.append({"operation": "VTK SurfaceNets, all labels, smoothed (16 it.)",
                     "s": f"{s5:.2f}", "peak MiB (added)": f"{mb5:.0f}",
                     "faces": out.n_cells})
    except ImportError:
        rows.append({"operation": "VTK SurfaceNets (pyvista)", "s": "not installed"})
    print_table(rows, ["operation", "s", "peak MiB (added)", "faces"])
    print(f"\nworst staircase volume error (sigma-sum vs voxel count): {worst:.1e}")


if __name__ == "__main__":
    main()
