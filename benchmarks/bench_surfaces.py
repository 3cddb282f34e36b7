"""
Surfaces: ms per sweep, set-up time and peak memory of every volume-conserving
method and backend, next to trimesh's own filters (``filter_laplacian`` with and
without its volume constraint, ``filter_taubin``, ``filter_humphrey``) measured in
the same run on the same meshes; plus the volume drift (trimesh's ``volume``) and the
roughness (mean dihedral angle) each reaches after 10 and 50 sweeps, and the time to
quality: the seconds each method needs to bring the same noisy start down to a mean
dihedral angle of 5 and 3 degrees (sweeps or iterations added one at a time, the
roughness measurement not counted).

Every configuration runs in a fresh subprocess, so that its peak resident memory
(``ru_maxrss``) is its own.

    python benchmarks/bench_surfaces.py                 # 10k, 164k, 655k icospheres + voxel ball
    python benchmarks/bench_surfaces.py --quick         # 10k and 164k only
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from _common import print_table  # noqa: E402

OURS = ["volume-node", "volume-edge", "tsur", "bilateral"]
#: sweeps timed apart as the start (a noisy input's first sweeps move far)
EARLY = 2
#: roughness levels (mean dihedral angle, degrees) for the time-to-quality columns
LEVELS = (5.0, 3.0)
#: most sweeps / iterations tried to reach them
MAX_TO_LEVEL = 60
PEERS = ["filter_laplacian", "filter_laplacian+volume", "filter_taubin", "filter_humphrey"]


def build(mesh_name):
    import trimesh

    from _common import noisy_icosphere
    from trimesh_conserve.samples import voxel_ball

    if mesh_name.startswith("icosphere"):
        return noisy_icosphere(int(mesh_name.split("-")[1]), noise=0.25)
    if mesh_name.startswith("voxel"):
        m = voxel_ball(float(mesh_name.split("-")[1]))
        return trimesh.Trimesh(m.vertices, m.faces, process=False)
    raise ValueError(mesh_name)


def roughness(table, positions):
    return float(np.nanmean(table.dihedral_angles(positions)))


def worker(mesh_name, method, backend, sweeps, quality):
    import gc

    import trimesh

    import trimesh_conserve as tc
    from trimesh_conserve.api import make_smoother

    mesh = build(mesh_name)
    if method in OURS:  # load the compiled code on a small mesh first
        make_smoother(build("icosphere-2"), method, backend=backend).run(1)
    gc.collect()
    rss_mesh = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = {"mesh": mesh_name, "vertices": len(mesh.vertices), "faces": len(mesh.faces),
           "method": method, "backend": backend, "rss_mesh": rss_mesh}
    if method in OURS:
        t0 = time.perf_counter()
        s = make_smoother(mesh, method, backend=backend)
        out["setup"] = time.perf_counter() - t0
        # the first two sweeps of a noisy start move far (the guard checks most of
        # their moves face by face): timed apart from the steady sweeps after them
        early = [s.sweep()["seconds"] for _ in range(EARLY)]
        times = [s.sweep()["seconds"] for _ in range(sweeps)]
        out["peak_rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        out["early"] = float(np.mean(early))
        out["sweep"] = float(np.median(times))
        out["sweep_min"] = float(np.min(times))
        g = make_smoother(mesh, method, backend=backend, guard=False)
        early_ng = [g.sweep()["seconds"] for _ in range(EARLY)]
        t_ng = [g.sweep()["seconds"] for _ in range(sweeps)]
        out["early_noguard"] = float(np.mean(early_ng))
        out["sweep_noguard"] = float(np.median(t_ng))
        del s, g
        gc.collect()
        if quality:
            q = {}
            v0 = mesh.volume
            s = make_smoother(mesh, method, backend=backend)
            table = s.geometry.table
            out["rough0"] = roughness(table, mesh.vertices)
            for k in (10, 50):
                s.run(k - len(s.history))
                m = s.to_trimesh()
                q[k] = (m.volume / v0 - 1, roughness(table, m.vertices))
            out["quality"] = q
            out["rejected"] = int(sum(h["rejected"] for h in s.history))
            del s
            s = make_smoother(mesh, method, backend=backend)
            levels, spent = {}, 0.0
            for k in range(1, MAX_TO_LEVEL + 1):
                spent += s.sweep()["seconds"]
                rough = s.roughness()
                for level in LEVELS:
                    if rough <= level and level not in levels:
                        levels[level] = (k, spent)
                if len(levels) == len(LEVELS) or s.converged:
                    break
            out["to_level"] = {str(k): v for k, v in levels.items()}
    else:
        from trimesh import smoothing

        t0 = time.perf_counter()
        lap = smoothing.laplacian_calculation(trimesh.Trimesh(mesh.vertices, mesh.faces,
                                                              process=False))
        out["setup"] = time.perf_counter() - t0

        def run(iterations):
            m = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
            if method == "filter_laplacian":
                return smoothing.filter_laplacian(m, lamb=0.5, iterations=iterations,
                                                  volume_constraint=False,
                                                  laplacian_operator=lap)
            if method == "filter_laplacian+volume":
                return smoothing.filter_laplacian(m, lamb=0.5, iterations=iterations,
                                                  volume_constraint=True,
                                                  laplacian_operator=lap)
            if method == "filter_taubin":
                return smoothing.filter_taubin(m, iterations=iterations, laplacian_operator=lap)
            return smoothing.filter_humphrey(m, iterations=iterations, laplacian_operator=lap)

        run(1)
        t0 = time.perf_counter()
        run(sweeps)
        out["sweep"] = (time.perf_counter() - t0) / sweeps
        out["sweep_min"] = out["sweep"]
        out["peak_rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        if quality:
            out["quality"] = {}
            v0 = mesh.volume
            table = tc.SurfaceTable(mesh.faces, len(mesh.vertices))
            out["rough0"] = roughness(table, mesh.vertices)
            for k in (10, 50):
                m = run(k)
                out["quality"][k] = (m.volume / v0 - 1, roughness(table, m.vertices))
            # time to quality: the smallest iteration count that reaches each level
            # (a fresh run per count: Taubin alternates its steps by iteration index)
            levels = {}
            for k in range(1, MAX_TO_LEVEL + 1):
                t0 = time.perf_counter()
                m = run(k)
                seconds = time.perf_counter() - t0
                rough = roughness(table, m.vertices)
                for level in LEVELS:
                    if rough <= level and level not in levels:
                        levels[level] = (k, seconds)
                if len(levels) == len(LEVELS):
                    break
            out["to_level"] = {str(k): v for k, v in levels.items()}
    print(json.dumps(out))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="10k and 164k icospheres only")
    ap.add_argument("--meshes", nargs="+", default=None)
    ap.add_argument("--sweeps", type=int, default=8,
                    help="steady sweeps timed, after the first two")
    ap.add_argument("--worker", nargs=3, metavar=("MESH", "METHOD", "BACKEND"))
    ap.add_argument("--quality", action="store_true")
    ap.add_argument("--json", default=None, help="also write the raw results here")
    args = ap.parse_args()
    if args.worker:
        worker(*args.worker, sweeps=args.sweeps, quality=args.quality)
        return
    meshes = args.meshes or (["icosphere-5", "icosphere-7"] if args.quick else
                             ["icosphere-5", "icosphere-7", "icosphere-8", "voxel-55"])
    from trimesh_conserve.kernels import have_numba

    backends = ["numba", "numpy"] if have_numba() else ["numpy"]
    results = []
    for mesh in meshes:
        configs = [(m, b) for m in OURS for b in backends] + [(p, "-") for p in PEERS]
        for method, backend in configs:
            quality = backend in ("numba", "-") or not have_numba()
            if backend == "numpy" and mesh == "icosphere-8":
                quality = False
            cmd = [sys.executable, __file__, "--worker", mesh, method, backend,
                   "--sweeps", str(args.sweeps)] + (["--quality"] if quality else [])
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                print(proc.stderr, file=sys.stderr)
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            results.append(r)
            print(f"  {mesh:12s} {method:24s} {backend:6s} {1e3 * r['sweep']:9.1f} ms/sweep",
                  file=sys.stderr)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    report(results)


def report(results):
    for mesh in dict.fromkeys(r["mesh"] for r in results):
        rows = [r for r in results if r["mesh"] == mesh]
        base = next((r for r in rows if r["method"] == "filter_laplacian"), None)
        cons = next((r for r in rows if r["method"] == "filter_laplacian+volume"), None)
        lapc = base["setup"] if base else float("nan")
        rough0 = next((r["rough0"] for r in rows if "rough0" in r), float("nan"))
        print(f"\n### {mesh}: {rows[0]['vertices']:,} vertices, {rows[0]['faces']:,} faces, "
              f"roughness {rough0:.2f} deg\n")
        table = []
        for r in rows:
            q = r.get("quality") or {}
            ng = r.get("sweep_noguard")
            e, eng = r.get("early"), r.get("early_noguard")
            row = {
                "method": r["method"], "backend": r["backend"],
                "ms/sweep": f"{1e3 * r['sweep']:.1f}",
                "first 2 sweeps ms (unguarded)": (f"{1e3 * e:.0f} ({1e3 * eng:.0f})"
                                                  if e is not None else ""),
                "x laplacian": f"{r['sweep'] / base['sweep']:.2f}" if base else "",
                "unguarded ms (x laplacian)": (f"{1e3 * ng:.1f} ({ng / base['sweep']:.2f})"
                                               if ng and base else ""),
                "guard overhead": f"{r['sweep'] / ng - 1:.2f}" if ng else "",
                "laplacian+volume / ours": (f"{cons['sweep'] / r['sweep']:.1f}" if cons else ""),
                "set-up s": f"{r['setup']:.3f}",
                "set-up x laplacian_calculation": (f"{r['setup'] / lapc:.1f}"
                                                   if r["method"] in OURS else ""),
                "peak MiB over mesh": f"{r['peak_rss'] - r['rss_mesh']:.0f}",
            }
            for k in ("10", "50"):
                if k in q:
                    d, rough = q[k]
                    row[f"drift@{k}"] = f"{d:+.1e}"
                    row[f"rough@{k}"] = f"{rough:.2f}"
            reach = r.get("to_level")
            for level in LEVELS:
                if reach is not None:
                    hit = reach.get(str(level))
                    row[f"s to {level:g} deg"] = (f"{hit[1]:.2f} (N={hit[0]})" if hit
                                                  else f"not in {MAX_TO_LEVEL}")
            table.append(row)
        cols = ["method", "backend", "ms/sweep", "first 2 sweeps ms (unguarded)", "x laplacian",
                "unguarded ms (x laplacian)",
                "guard overhead", "laplacian+volume / ours", "set-up s",
                "set-up x laplacian_calculation", "peak MiB over mesh", "drift@10", "rough@10",
                "drift@50", "rough@50"] + [f"s to {level:g} deg" for level in LEVELS]
        print_table(table, cols)
    print("\nms/sweep: median of the sweeps after the first two, guard on (peers: per "
          "iteration); first 2 sweeps: their mean, from the noisy start; "
          "x laplacian: ratio to one filter_laplacian(volume_constraint=False) iteration; "
          "laplacian+volume / ours: how many times faster than filter_laplacian with its "
          "volume constraint; set-up: tables, schedule, guard references (peers: "
          "laplacian_calculation); peak MiB over mesh: peak resident memory of the process "
          "minus its peak after building the mesh; drift: relative change of trimesh's "
          "volume; rough: mean dihedral angle in degrees; guard overhead: guarded over "
          "unguarded sweep, minus 1; s to D deg: seconds (sweeps or iterations) to bring "
          "the mean dihedral angle down to D degrees.")


if __name__ == "__main__":
    main()
