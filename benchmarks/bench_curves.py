"""
Curves: 1000 noisy closed loops with 1M points in all. ms per sweep of each
area-conserving method and backend, next to shapely operations of comparable reach
on the same polygons (``simplify``, one ``buffer(0)`` pass), measured in the same run,
and the worst relative area drift per loop.

    python benchmarks/bench_curves.py [--loops 1000] [--points 1000000]
"""

import argparse
import time

import numpy as np

from _common import best_of, print_table

import trimesh_conserve as tc
from trimesh_conserve.kernels import have_numba


def make_loops(n_loops, n_points, seed=0):
    rng = np.random.default_rng(seed)
    per = n_points // n_loops
    t = np.linspace(0, 2 * np.pi, per, endpoint=False)
    pts = []
    for k in range(n_loops):
        r = 1.0 + 0.02 * rng.normal(size=per)
        c = (3.0 * (k % 40), 3.0 * (k // 40))
        pts.append(np.column_stack((r * np.cos(t) + c[0], r * np.sin(t) + c[1])))
    off = np.arange(n_loops + 1) * per
    return np.vstack(pts), off


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--loops", type=int, default=1000)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--sweeps", type=int, default=5)
    args = ap.parse_args()
    pts, off = make_loops(args.loops, args.points)
    curves = tc.CurveTable(pts, off, np.ones(args.loops, bool))
    a0 = curves.signed_areas()
    rows = []
    backends = ["numpy"] + (["numba"] if have_numba() else [])
    for method, cls in (("area-node", tc.AreaNodeSmoother), ("area-edge", tc.AreaEdgeSmoother)):
        for backend in backends:
            t_setup, s = best_of(lambda: cls(curves, backend=backend), 1)
            s.sweep()  # warm-up (numba compiles or loads its cache)
            times, walls = [], []
            for _ in range(args.sweeps):
                t0 = time.perf_counter()
                times.append(s.sweep()["seconds"])
                walls.append(time.perf_counter() - t0)
            drift = np.max(np.abs(curves.signed_areas(s.geometry.positions) - a0) / np.abs(a0))
            rows.append({"operation": f"{method} ({backend})", "ms": f"{1e3 * min(times):.1f}",
                         "ms with history": f"{1e3 * min(walls):.1f}",
                         "set-up ms": f"{1e3 * t_setup:.0f}",
                         "worst loop drift": f"{drift:.1e} after {args.sweeps + 1} sweeps"})
    try:
        import shapely
    except ImportError:
        shapely = None
    if shapely is not None:
        polys = shapely.polygons(shapely.linearrings(pts, indices=np.repeat(
            np.arange(args.loops), np.diff(off))))
        tol = 0.01
        t_simp, _ = best_of(lambda: shapely.simplify(polys, tol), 3)
        t_buf, _ = best_of(lambda: shapely.buffer(polys, 0.0), 3)
        t_area, _ = best_of(lambda: shapely.area(polys), 3)
        rows += [
            {"operation": "shapely.simplify (same polygons)", "ms": f"{1e3 * t_simp:.1f}"},
            {"operation": "shapely.buffer(0) (same polygons)", "ms": f"{1e3 * t_buf:.1f}"},
            {"operation": "shapely.area (same polygons)", "ms": f"{1e3 * t_area:.1f}"},
        ]
        for r in rows[:-3]:
            r["x simplify"] = f"{float(r['ms']) / (1e3 * t_simp):.2f}"
    print(f"{args.loops} closed loops, {curves.n_points:,} points; best of {args.sweeps} sweeps\n")
    print("ms: one sweep of the kernels; with history: plus the per-loop areas, largest move")
    print("and rejections recorded for it; x simplify: ms / shapely.simplify ms\n")
    print_table(rows, ["operation", "ms", "ms with history", "x simplify", "set-up ms",
                       "worst loop drift"])


if __name__ == "__main__":
    main()
