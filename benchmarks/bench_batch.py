"""
Batch throughput: 50 sample meshes smoothed by the command line with ``--jobs 1``,
``--jobs 2`` and on a two-worker Dask cluster (started here on 127.0.0.1), timed
end to end (process start, imports, loading, smoothing, writing).

    python benchmarks/bench_batch.py [--files 50] [--sweeps 20]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import print_table

from trimesh_conserve import samples


def make_inputs(folder, n, scale=1):
    rng = np.random.default_rng(0)
    for k in range(n):
        kind = k % 3
        if kind == 0:
            m = samples.noisy_icosphere(subdivisions=3 + scale, noise=0.01, seed=k)
        elif kind == 1:
            m = samples.voxel_ball(radius=(8 + 6 * rng.random()) * scale)
        else:
            m = samples.voxel_torus(major=(8 + 3 * rng.random()) * scale,
                                    minor=(3.0 + rng.random()) * scale)
        m.export(os.path.join(folder, f"mesh_{k:03d}.ply"))


def run_cli(args):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr + proc.stdout)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, default=50)
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--scale", type=int, default=1,
                    help="2 or 3 for meshes about 4x or 9x larger")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "in")
        os.makedirs(src)
        make_inputs(src, args.files, args.scale)
        faces = []
        import trimesh

        for f in sorted(os.listdir(src)):
            faces.append(len(trimesh.load(os.path.join(src, f), force="mesh").faces))
        # digital tori can touch themselves along voxel edges: hold those vertices
        common = ["--sweeps", str(args.sweeps), "--method", "volume-edge", "--quiet",
                  "--non-manifold", "pin"]
        rows = []
        for label, extra in (("--jobs 1", ["--jobs", "1"]), ("--jobs 2", ["--jobs", "2"])):
            out = os.path.join(tmp, label.replace(" ", "").replace("-", ""))
            rep = out + ".json"
            t = run_cli(["batch", src, "--out-dir", out, "--report", rep, *common, *extra])
            r = json.load(open(rep))
            rows.append({"run": label, "seconds": f"{t:.1f}", "files/s": f"{args.files / t:.1f}",
                         "ok": r["succeeded"], "failed": r["failed"],
                         "worst drift": f"{max(x['drift'] for x in r['files']):.1e}"})
        from dask.distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        try:
            # one warm-up file so that worker start-up is not counted twice
            out = os.path.join(tmp, "dask")
            rep = out + ".json"
            t = run_cli(["batch", src, "--out-dir", out, "--report", rep,
                         "--scheduler", cluster.scheduler_address, *common])
            r = json.load(open(rep))
            rows.append({"run": "Dask, 2 workers", "seconds": f"{t:.1f}",
                         "files/s": f"{args.files / t:.1f}", "ok": r["succeeded"],
                         "failed": r["failed"],
                         "worst drift": f"{max(x['drift'] for x in r['files']):.1e}"})
        finally:
            cluster.close()
    print(f"{args.files} meshes ({min(faces):,} to {max(faces):,} faces, {sum(faces):,} in all), "
          f"{args.sweeps} sweeps of volume-edge, {os.cpu_count()} cores\n")
    print_table(rows, ["run", "seconds", "files/s", "ok", "failed", "worst drift"])


if __name__ == "__main__":
    main()
