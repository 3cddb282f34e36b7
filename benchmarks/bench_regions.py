"""
Multi-region smoothing of a Potts grain structure: ms per sweep of the exact
region smoother next to the single-surface ``volume-edge`` on a mesh of the same
face count, peak memory, the DREAM.3D-like Laplacian baseline, the distribution of
per-grain volume change for both, and how much the interfaces smooth (mean dihedral
angle within sheets, triple-line turning angle). Writes a histogram PNG.

    python benchmarks/bench_regions.py [--size 128] [--grains 200] [--sweeps 20]
"""

import argparse
import time

import numpy as np
import trimesh

from _common import PeakRSS, print_table

import trimesh_conserve as tc
from trimesh_conserve.smoothers.regions import RegionEdgeSmoother, RegionLaplacianSmoother


def turning(g, P):
    line = np.flatnonzero((g.rank == 2) & (g.line_nb[:, 1] >= 0)
                          & (g.box_axes.sum(axis=1) < 2))
    a = P[line] - P[g.line_nb[line, 0]]
    b = P[g.line_nb[line, 1]] - P[line]
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))).mean())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--grains", type=int, default=200)
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--png", default="bench_regions.png")
    args = ap.parse_args()
    n = args.size
    labels = tc.potts_grains((n, n, n), seeds=args.grains, sweeps=10, seed=0)
    mesh, regions = tc.interfaces_from_labels(labels)
    counts = dict(zip(*np.unique(labels, return_counts=True)))
    print(f"Potts {n}^3, {len(counts)} grains, {len(mesh.faces)} interface faces, "
          f"{args.sweeps} sweeps\n")
    rows, change = [], {}
    for name, cls in (("volume-edge with regions (exact)", RegionEdgeSmoother),
                      ("laplacian with regions (DREAM.3D-like)", RegionLaplacianSmoother)):
        with PeakRSS() as mem:
            t0 = time.perf_counter()
            s = cls(mesh, regions=regions)
            setup = time.perf_counter() - t0
            g = s.geometry
            r0, t0_line = g.roughness(), turning(g, g.positions)
            s.run(sweeps=args.sweeps)
        ms = 1e3 * np.mean([h["seconds"] for h in s.history])
        after = tc.region_volumes(s.to_trimesh(), regions)
        change[name] = np.array([after[k] / counts[k] - 1 for k in counts])
        line_moved = (np.linalg.norm(g.positions - g._initial, axis=1) > 1e-9)[
            (g.rank == 2) & (g.box_axes.sum(axis=1) < 2)].mean()
        rows.append({"method": name, "ms / sweep": f"{ms:.0f}", "set-up s": f"{setup:.2f}",
                     "peak MiB (added)": f"{mem.delta:.0f}",
                     "worst grain drift": f"{np.abs(change[name]).max():.1e}",
                     "dihedral (deg)": f"{r0:.2f} -> {g.roughness():.2f}",
                     "triple-line turning (deg)": f"{t0_line:.1f} -> "
                                                  f"{turning(g, g.positions):.1f}",
                     "triple-line vertices moved": f"{100 * line_moved:.0f}%",
                     "rejected / skipped": f"{sum(h['rejected'] for h in s.history)} / "
                                           f"{getattr(s, 'skipped', 0)}"})
    # the single-surface edge relaxation on a mesh with about as many faces
    sub = int(np.round(np.log(len(mesh.faces) / 20) / np.log(4)))
    sphere = trimesh.creation.icosphere(sub)
    ss = tc.VolumeEdgeSmoother(sphere)
    ss.run(sweeps=3)
    ms_single = 1e3 * np.mean([h["seconds"] for h in ss.history])
    rows.append({"method": f"volume-edge, one surface ({len(sphere.faces)} faces)",
                 "ms / sweep": f"{ms_single:.0f}"})
    cols = ["method", "ms / sweep", "set-up s", "peak MiB (added)", "worst grain drift",
            "dihedral (deg)", "triple-line turning (deg)", "triple-line vertices moved",
            "rejected / skipped"]
    print_table(rows, cols)
    per_face = [float(r["ms / sweep"]) / f for r, f in
                zip(rows, (len(mesh.faces), len(mesh.faces), len(sphere.faces)))]
    print(f"\nus per face and sweep: exact regions {1e3 * per_face[0]:.2f}, "
          f"one surface {1e3 * per_face[2]:.3f}")
    print("\nper-grain relative volume change, by grain size (voxels)")
    sizes = np.array([counts[k] for k in counts])
    edges = [0, 100, 300, 1000, 3000, 10 ** 9]
    table = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (sizes >= lo) & (sizes < hi)
        if not sel.any():
            continue
        row = {"grains": f"{lo}-{hi if hi < 10 ** 9 else 'max'} voxels ({sel.sum()})"}
        for name, c in change.items():
            row[name.split(" (")[0]] = f"median {np.median(c[sel]):+.2e}, worst " \
                                       f"{c[sel][np.argmax(np.abs(c[sel]))]:+.2e}"
        table.append(row)
    print_table(table, ["grains"] + [k.split(" (")[0] for k in change])
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        lap = change["laplacian with regions (DREAM.3D-like)"]
        ax.hist(100 * lap, bins=40, color="C1", label="laplacian with regions")
        ax.axvline(0, color="C0", lw=2, label="volume-edge with regions (all exact)")
        ax.set_xlabel("grain volume change after smoothing (%)")
        ax.set_ylabel("grains")
        ax.legend()
        fig.savefig(args.png, dpi=110, bbox_inches="tight")
        print(f"\nhistogram: {args.png}")
    except ImportError:
        pass


if __name__ == "__main__":
    main()
