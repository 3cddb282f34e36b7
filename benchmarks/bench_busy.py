"""
Small meshes on a busy machine: a sweep with the compiled kernels on one thread
(below ``SERIAL_BELOW`` points, the default) against the same sweep on every
thread, while other processes keep every core busy; trimesh's ``filter_laplacian``
(one iteration) in the same run.

    python benchmarks/bench_busy.py [--subdivisions 2 3 4] [--sweeps 30]
"""

import argparse
import multiprocessing as mp
import time

import numpy as np
import trimesh

from _common import noisy_icosphere, print_table

from trimesh_conserve import kernels
from trimesh_conserve.api import make_smoother


def _burn(stop):
    while not stop.is_set():
        pass


def median_ms(func, n):
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        func()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--sweeps", type=int, default=30)
    args = ap.parse_args()
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    burners = [ctx.Process(target=_burn, args=(stop,), daemon=True)
               for _ in range(mp.cpu_count())]
    rows = []
    try:
        for sub in args.subdivisions:
            mesh = noisy_icosphere(sub)
            s = make_smoother(mesh, "volume-edge")
            s.run(sweeps=2)  # compile
            for p in burners:
                if not p.is_alive():
                    p.start()
            time.sleep(0.5)
            one = median_ms(s.sweep, args.sweeps)
            kept = kernels.SERIAL_BELOW
            kernels.SERIAL_BELOW = 0  # every thread, as before
            try:
                every = median_ms(s.sweep, args.sweeps)
            finally:
                kernels.SERIAL_BELOW = kept
            lap = median_ms(lambda: trimesh.smoothing.filter_laplacian(
                mesh.copy(), iterations=1, volume_constraint=False), args.sweeps)
            rows.append({"vertices": len(mesh.vertices), "one thread (ms)": f"{one:.2f}",
                         "every thread (ms)": f"{every:.2f}", "ratio": f"{every / one:.0f}x",
                         "filter_laplacian (ms)": f"{lap:.2f}"})
    finally:
        stop.set()
        for p in burners:
            if p.is_alive():
                p.join(2)
    print_table(rows, ["vertices", "one thread (ms)", "every thread (ms)", "ratio",
                       "filter_laplacian (ms)"])


if __name__ == "__main__":
    main()
