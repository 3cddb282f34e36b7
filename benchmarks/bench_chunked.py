"""
Chunked label volumes on Dask (``tc.smooth_labels``), one run, each configuration in
a fresh process:

* **quality**: a Voronoi volume (256³, 1000 grains) chunked at 128³ with 2 passes
  against the in-memory smoother (``tc.smooth`` with regions) with the same sweeps
  per pass and with as many sweeps in all: the mean sheet dihedral over all faces
  and over the faces within 2 voxels of a pass-1 seam, every region's drift;
* **scale**: a Voronoi volume of 512³ with about 8000 grains, written to zarr slab by
  slab, smoothed on a 2-worker local cluster: time, faces, peak memory per worker,
  worst drift; and the in-memory run at 256³ for comparison;
* an **extrapolation** to 2048³ on N workers from the measured time per voxel.

    python benchmarks/bench_chunked.py [--size 256] [--grains 1000] [--big 512]
        [--big-grains 8000] [--chunks 128] [--sweeps 10] [--skip-big]
"""

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def voronoi_slab(seeds, size, x0, x1):
    from scipy.spatial import cKDTree

    c = np.stack(np.meshgrid(np.arange(x0, x1) + 0.5, *(np.arange(size) + 0.5,) * 2,
                             indexing="ij"), -1)
    return (cKDTree(seeds).query(c.reshape(-1, 3))[1].reshape(x1 - x0, size, size) + 1
            ).astype(np.int32)


def write_volume(path, size, grains, seed=0):
    """A Voronoi volume into a zarr store (128³ zarr chunks), slab by slab."""
    import zarr

    rng = np.random.default_rng(seed)
    seeds = rng.random((grains, 3)) * size
    z = zarr.open_array(path, mode="w", shape=(size,) * 3, chunks=(128,) * 3, dtype=np.int32)
    for x0 in range(0, size, 64):
        z[x0:x0 + 64] = voronoi_slab(seeds, size, x0, min(x0 + 64, size))
    return path


def dihedrals(mesh, regions, seam, size):
    """Mean sheet dihedral over all face pairs and over those within 2 voxels of a
    pass-1 seam (a multiple of ``seam`` along any axis, inside the grid)."""
    from trimesh_conserve.regions.geometry import RegionGeometry

    g = RegionGeometry(mesh, regions)
    f0, f1, sign = g._sheet_pairs()
    P = np.asarray(mesh.vertices)
    F = np.asarray(mesh.faces)
    angles = np.zeros(len(f0))
    near = np.zeros(len(f0), dtype=bool)
    for lo in range(0, len(f0), 1 << 20):
        k = slice(lo, lo + (1 << 20))
        unit = []
        for f in (f0[k], f1[k]):
            t = P[F[f]]
            a = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            unit.append(a / np.maximum(np.linalg.norm(a, axis=1), 1e-300)[:, None])
        c = sign[k] * np.einsum("ij,ij->i", unit[0], unit[1])
        angles[k] = np.degrees(np.arccos(np.clip(c, -1, 1)))
        centre = P[F[f0[k]]].mean(axis=1)
        d = np.abs(centre - np.round(centre / seam) * seam)
        inside = (np.round(centre / seam) > 0) & (np.round(centre / seam) * seam < size)
        near[k] = ((d <= 2) & inside).any(axis=1)
    return float(angles.mean()), float(angles[near].mean()), int(near.sum())


def child(args):
    """One configuration, in this (fresh) process; prints a JSON line."""
    import trimesh_conserve as tc

    t0 = time.perf_counter()
    if args.child == "memory":
        lab = np.load(args.labels)
        mesh, regions = tc.interfaces_from_labels(lab)
        out = tc.smooth(mesh, "volume-edge", regions=regions, sweeps=args.sweeps)
        seconds = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        labels, counts = np.unique(lab, return_counts=True)
        vol = tc.region_volumes(out, regions)
        drift = max(abs(vol[int(k)] - c) / c for k, c in zip(labels, counts))
        d_all, d_seam, n_seam = dihedrals(out, regions, args.chunks, lab.shape[0])
        res = {"seconds": seconds, "peak_mib": peak, "faces": len(mesh.faces),
               "drift": drift, "dihedral": d_all, "dihedral_seams": d_seam}
    else:
        import threading

        from dask.distributed import Client, LocalCluster

        samples, done = [0.0], threading.Event()

        def watch():  # the main process's resident size, sampled (ru_maxrss also
            while not done.is_set():  # counts what the cluster's start-up touched)
                with open("/proc/self/status") as fh:
                    rss = [ln for ln in fh if ln.startswith("VmRSS")][0].split()[1]
                samples.append(int(rss) / 1024)
                time.sleep(0.5)

        threading.Thread(target=watch, daemon=True).start()
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            m = tc.smooth_labels(args.labels, args.out, chunks=args.chunks, passes=2,
                                 sweeps=args.sweeps, scheduler=client)
        res = {"seconds": time.perf_counter() - t0, "faces": m["faces"],
               "drift": m["worst_drift"], "peak_mib_per_worker": m["peak_mib_per_worker"],
               "task_seconds": m["task_seconds"], "chunks_per_pass": m["chunks_per_pass"],
               "main_rss_mib": max(samples)}
        done.set()
        if args.measure:
            mesh, regions = tc.load_regions(args.out)
            d_all, d_seam, n_seam = dihedrals(mesh, regions, args.chunks, m["shape"][0])
            res.update({"dihedral": d_all, "dihedral_seams": d_seam, "seam_pairs": n_seam})
    print(json.dumps(res))


def run(*extra):
    cmd = [sys.executable, os.path.abspath(__file__), *map(str, extra)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE)
    if proc.returncode:
        raise RuntimeError(proc.stderr[-3000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--grains", type=int, default=1000)
    ap.add_argument("--big", type=int, default=512)
    ap.add_argument("--big-grains", type=int, default=8000)
    ap.add_argument("--chunks", type=int, default=128)
    ap.add_argument("--sweeps", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-big", action="store_true")
    ap.add_argument("--child", default=None)
    ap.add_argument("--labels", default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--measure", action="store_true")
    args = ap.parse_args()
    if args.child:
        return child(args)
    tmp = tempfile.mkdtemp(prefix="bench_chunked_")
    try:
        rng = np.random.default_rng(0)
        seeds = rng.random((args.grains, 3)) * args.size
        lab = voronoi_slab(seeds, args.size, 0, args.size)
        npy = os.path.join(tmp, "small.npy")
        np.save(npy, lab)
        del lab
        rows = {}
        common = ["--chunks", args.chunks, "--workers", args.workers, "--labels", npy]
        rows["in memory, N sweeps"] = run("--child", "memory", "--sweeps", args.sweeps, *common)
        print("in memory", rows["in memory, N sweeps"], flush=True)
        rows["in memory, 2N sweeps"] = run("--child", "memory", "--sweeps", 2 * args.sweeps,
                                           *common)
        print("in memory 2N", rows["in memory, 2N sweeps"], flush=True)
        rows["chunked, 2 passes of N"] = run("--child", "chunked", "--sweeps", args.sweeps,
                                             "--out", os.path.join(tmp, "small_out"),
                                             "--measure", *common)
        print("chunked", rows["chunked, 2 passes of N"], flush=True)
        shutil.rmtree(os.path.join(tmp, "small_out"), ignore_errors=True)
        print()
        print(f"quality, Voronoi {args.size}^3 with {args.grains} grains, chunks "
              f"{args.chunks}^3, N = {args.sweeps}, {args.workers} workers:")
        print("| run | seconds | peak MiB | faces | worst drift | dihedral | within 2 voxels "
              "of a pass-1 seam |")
        print("|---|---|---|---|---|---|---|")
        for name, r in rows.items():
            peak = r.get("peak_mib", r.get("peak_mib_per_worker"))
            print(f"| {name} | {r['seconds']:.1f} | {peak:.0f}"
                  f"{' per worker' if 'peak_mib_per_worker' in r else ''} | {r['faces']} | "
                  f"{r['drift']:.1e} | {r['dihedral']:.2f} | {r['dihedral_seams']:.2f} |")
        if args.skip_big:
            return
        t = time.perf_counter()
        store = write_volume(os.path.join(tmp, "big.zarr"), args.big, args.big_grains)
        print(f"\nwrote {args.big}^3 to zarr in {time.perf_counter() - t:.1f} s", flush=True)
        big = run("--child", "chunked", "--sweeps", args.sweeps, "--chunks", args.chunks,
                  "--workers", args.workers, "--labels", store,
                  "--out", os.path.join(tmp, "big_out"))
        n = args.big ** 3
        print(f"scale, Voronoi {args.big}^3 with {args.big_grains} grains, chunks "
              f"{args.chunks}^3, 2 passes of {args.sweeps} sweeps, {args.workers} workers:")
        print(json.dumps(big, indent=1))
        per_voxel = big["task_seconds"] / n
        for workers in (8, 32, 128):
            hours = per_voxel * 2048 ** 3 / workers / 3600
            print(f"  2048^3 on {workers} workers: about {hours:.1f} h "
                  f"({per_voxel * 1e9:.0f} ns of task time per voxel, as measured here; "
                  f"peak {big['peak_mib_per_worker']:.0f} MiB per worker at "
                  f"{args.chunks}^3 chunks)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
