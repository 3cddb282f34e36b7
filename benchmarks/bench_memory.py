"""
Memory of the smoothers on a large mesh: resident memory sampled every 5 ms while a
smoother is built and runs 5 sweeps, above the resident memory of the process just
before (mesh built, compiled code loaded); plus the bytes held by its arrays.

    python benchmarks/bench_memory.py [--subdivisions 8]
"""

import argparse
import gc
import json
import subprocess
import sys

from _common import PeakRSS, noisy_icosphere, print_table

METHODS = ["volume-node", "volume-edge", "tsur"]


def held_bytes(obj, seen=None):
    """Bytes of the numpy arrays reachable from a smoother's attributes."""
    import numpy as np

    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj if obj.base is None else obj.base
        if id(base) in seen and base is not obj:
            return 0
        seen.add(id(base))
        return obj.nbytes
    if isinstance(obj, (list, tuple)):
        return sum(held_bytes(x, seen) for x in obj)
    if isinstance(obj, dict):
        return sum(held_bytes(x, seen) for x in obj.values())
    if hasattr(obj, "__dict__") and type(obj).__module__.startswith("trimesh_conserve"):
        return sum(held_bytes(x, seen) for x in vars(obj).values())
    return 0


def worker(sub, method, backend):
    from trimesh_conserve.api import make_smoother

    mesh = noisy_icosphere(sub)
    make_smoother(noisy_icosphere(2), method, backend=backend).run(1)
    gc.collect()
    with PeakRSS() as mem:
        s = make_smoother(mesh, method, backend=backend)
        s.run(5)
    print(json.dumps({"method": method, "backend": backend, "vertices": len(mesh.vertices),
                      "peak": mem.delta, "held": held_bytes(s) / 2 ** 20}))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--worker", nargs=3)
    args = ap.parse_args()
    if args.worker:
        worker(int(args.worker[0]), args.worker[1], args.worker[2])
        return
    rows = []
    for method in METHODS:
        for backend in ("numba", "numpy"):
            proc = subprocess.run([sys.executable, __file__, "--worker", str(args.subdivisions),
                                   method, backend], capture_output=True, text=True)
            if proc.returncode:
                print(proc.stderr, file=sys.stderr)
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append({"method": method, "backend": backend,
                         "peak MiB (set-up + 5 sweeps)": f"{r['peak']:.0f}",
                         "arrays held MiB": f"{r['held']:.0f}"})
            n = r["vertices"]
    print(f"icosphere, {n:,} vertices\n")
    print_table(rows, list(rows[0]))


if __name__ == "__main__":
    main()
