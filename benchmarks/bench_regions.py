"""
Multi-region smoothing, labels to smooth exact grains, side by side with VTK's
SurfaceNets: every configuration in a fresh process (interleaved), one run.

For a Voronoi volume (and a Potts volume) it reports:

* ours (``volume-edge`` with regions, its default: pair targets from 6 passes of
  the region Laplacian, two passes of the pairs toward them per sweep): extraction,
  set-up, ms per sweep, the sweeps (and seconds from labels) to a mean sheet
  dihedral within 1.5x of what VTK's default smoothing reaches, peak memory, worst
  per-grain drift; the same with
  ``target_passes=0`` (each vertex class's own targets, the thesis's);
* the single-surface ``volume-edge``, ``volume-node`` and ``tsur`` on meshes of about
  the same face count: set-up and ms per sweep, per face, on a noisy icosphere and
  on a voxel staircase of the same kind as the grains' (a lattice of balls of
  radius 11 voxels, each one closed surface: the guard checks more of its moves);
* ``volume-node`` and ``tsur`` with regions: ms per sweep (median over the sweeps);
* the same ratios measured in one process, a sweep repeated from the same state
  after ``--sweeps`` sweeps on all three meshes, interleaved (``run_ratio``: on a
  shared machine the medians of separate processes vary 1.5-2x), and for
  ``volume-edge`` also a region sweep of one pass of the pairs;
* the DREAM.3D-like Laplacian with regions (conserves nothing);
* VTK ``vtkSurfaceNets3D`` with its default smoothing (what pyvista's
  ``contour_labels`` runs), one thread, if vtk is installed: time, peak memory,
  per-grain volume change (median, worst, smallest grain) and mean sheet dihedral.

Peak memory is the process's peak resident size during the run itself over its size
just before (extraction, set-up and one sweep for ours; VTK's run and its result as
numpy arrays; on Linux the peak is reset before the run: ``start_peak``), not over
the measures taken afterwards. VTK's grain volumes are the
sigma-sum of its triangles, which face from their first boundary label to the
second (equal to trimesh's volume of each grain's own mesh with its winding fixed).

    python benchmarks/bench_regions.py [--size 128] [--grains 300] [--sweeps 10]
        [--potts]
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
#: the target passes of the second volume-edge configuration (the default is 6)
PASSES = 0
sys.path.insert(0, os.path.join(HERE, ".."))


def _status_mib(key):
    """A size from ``/proc/self/status`` in MiB (``VmRSS``, ``VmHWM``), or None."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def start_peak():
    """The base of a peak measure. Where the system allows it (Linux), the peak
    resident size is reset to the present one (``/proc/self/clear_refs``) and the base
    is the present size: the volume's construction before the run (400 MiB and more
    at 256³ for the Voronoi query) must not hide the run's own peak. Elsewhere the
    base is the process's peak so far (the growth of ``ru_maxrss``, a lower bound)."""
    import gc

    gc.collect()
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        rss = _status_mib("VmRSS")
        if rss is not None:
            return rss
    except OSError:
        pass
    return peak_mib()


def peak_mib():
    """The peak resident size since the last reset (``VmHWM``), or of the process."""
    hwm = _status_mib("VmHWM")
    if hwm is not None:
        return hwm
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def volume(size, grains, potts):
    if potts:
        import trimesh_conserve as tc

        return tc.potts_grains((size,) * 3, seeds=grains, sweeps=10, seed=0)
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    seeds = rng.random((grains, 3)) * size
    c = np.stack(np.meshgrid(*(np.arange(size) + 0.5,) * 3, indexing="ij"), -1)
    return cKDTree(seeds).query(c.reshape(-1, 3))[1].reshape((size,) * 3) + 1


def warm_up(labels, method, **options):
    """Compile (or load) every kernel a timed run calls: one sweep on a corner of the
    volume, and one on a checkerboard, whose regions touch themselves across voxel
    edges, so that the check of the faces near the copies of split corners
    (``zone_crossings``, ``face_grid``) is compiled too (a corner of a Voronoi volume
    has no copies: on a cold cache its first timed sweep took about 15 s more)."""
    import trimesh_conserve as tc
    from trimesh_conserve.samples import checkerboard

    for lab in (labels[:12, :12, :12], np.kron(checkerboard() + 1, np.ones((3, 3, 3), int))):
        small, small_regions = tc.interfaces_from_labels(lab)
        tc.smooth(small, method, regions=small_regions, sweeps=1, **options)


def run_ours(labels, sweeps, method, target, **options):
    import trimesh_conserve as tc
    from trimesh_conserve.api import make_smoother

    warm_up(labels, method, **options)
    base = start_peak()
    t0 = time.perf_counter()
    mesh, regions = tc.interfaces_from_labels(labels)
    extract = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = make_smoother(mesh, method, regions=regions, **options)
    setup = time.perf_counter() - t0
    s.run(1)
    peak = peak_mib() - base  # extraction, set-up and a sweep, not the measures
    rough = [s.geometry.roughness()]
    s.run(sweeps - 1, callback=lambda entry, sm: rough.append(sm.geometry.roughness()))
    secs = [h["seconds"] for h in s.history]
    out = s.to_trimesh()
    counts = dict(zip(*np.unique(labels, return_counts=True)))
    vols = tc.region_volumes(out, regions)
    change = np.array([vols[k] / counts[k] - 1 for k in counts])
    reach = next((i + 1 for i, r in enumerate(rough) if target and r <= target), None)
    return {"faces": len(mesh.faces), "extract": extract, "setup": setup,
            "ms_sweep": 1e3 * float(np.median(secs)), "dihedral": rough,
            "sweeps_to_quality": reach,
            "time_to_quality": (extract + setup + sum(secs[:reach])) if reach else None,
            "total": extract + setup + sum(secs), "peak_added": peak,
            "worst_drift": float(np.abs(change).max()),
            "median_change": float(np.median(change)),
            # face pairs the sweeps crossed and the guard undid (None: not checked)
            "crossings": (int(sum(h["crossings"] for h in s.history))
                          if all("crossings" in h for h in s.history) else None),
            "undone": int(sum(h.get("undone", False) for h in s.history))}


def ball_lattice(faces):
    """A voxel staircase of about ``faces`` faces, closed, one surface: a lattice of
    k^3 balls of radius 11 voxels (about the grains' size), 24 voxels apart."""
    import trimesh

    import trimesh_conserve as tc

    k = max(1, int(np.round((faces / 4560.0) ** (1.0 / 3.0))))
    n = 24 * k
    c = (np.arange(n) % 24) - 11.5
    inside = (c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2) < 121.0
    mesh, regions = tc.interfaces_from_labels(inside.astype(np.int64))
    keep = (regions == 1).any(axis=1) & (regions == 0).any(axis=1)
    f = mesh.faces[keep].copy()
    flip = regions[keep, 0] == 1  # the normal out of the balls
    f[flip] = f[flip][:, ::-1]
    out = trimesh.Trimesh(mesh.vertices, f, process=False)
    out.remove_unreferenced_vertices()
    return out


def run_single(faces, sweeps, kind):
    """The single-surface smoothers on a mesh of about ``faces`` faces (a noisy
    icosphere, or the voxel staircase of ``ball_lattice``): set-up of volume-edge,
    ms per sweep (median over ``sweeps``) of volume-edge, volume-node and tsur."""
    import trimesh

    import trimesh_conserve as tc

    if kind == "balls":
        m = ball_lattice(faces)
    else:
        sub = int(np.round(np.log(faces / 20) / np.log(4)))
        m = trimesh.creation.icosphere(sub)
        rng = np.random.default_rng(0)
        m.vertices += rng.normal(size=m.vertices.shape) * 0.1 * m.edges_unique_length.mean()
    out = {"faces": len(m.faces)}
    for method in ("volume-edge", "volume-node", "tsur"):
        cls = tc.REGISTRY[(method, "surface")]
        cls(trimesh.creation.icosphere(2)).run(1)  # compile
        t0 = time.perf_counter()
        s = cls(m)
        if method == "volume-edge":
            out["setup"] = time.perf_counter() - t0
        s.run(sweeps)
        out[f"ms_{method}"] = 1e3 * float(np.median([h["seconds"] for h in s.history]))
    out["ms_sweep"] = out["ms_volume-edge"]
    return out


def run_timing(labels, sweeps, method):
    """ms per sweep of one region method (no quality measured)."""
    import trimesh_conserve as tc
    from trimesh_conserve.api import make_smoother

    warm_up(labels, method)
    mesh, regions = tc.interfaces_from_labels(labels)
    s = make_smoother(mesh, method, regions=regions)
    s.run(sweeps)
    return {"faces": len(mesh.faces),
            "ms_sweep": 1e3 * float(np.median([h["seconds"] for h in s.history]))}


def run_ratio(labels, warm, reps):
    """Sweep cost per face with regions against one surface, in one process: each
    method warmed ``warm`` sweeps on the grains, on the voxel balls of
    ``ball_lattice`` and on a noisy icosphere (about the same face count), then
    ``reps`` times one sweep from that same state, interleaved; the least time of
    each (a shared machine's load falls on all alike)."""
    import trimesh

    import trimesh_conserve as tc
    from trimesh_conserve.api import make_smoother

    mesh, regions = tc.interfaces_from_labels(labels)
    balls = ball_lattice(len(mesh.faces))
    sub = int(np.round(np.log(len(mesh.faces) / 20) / np.log(4)))
    ico = trimesh.creation.icosphere(sub)
    rng = np.random.default_rng(0)
    ico.vertices += rng.normal(size=ico.vertices.shape) * 0.1 * ico.edges_unique_length.mean()
    out = {}
    for m in ("volume-edge", "volume-node", "tsur"):
        cls = tc.REGISTRY[(m, "surface")]
        runs = {"regions": (make_smoother(mesh, m, regions=regions), len(mesh.faces)),
                "balls": (cls(balls), len(balls.faces)), "icosphere": (cls(ico), len(ico.faces))}
        if m == "volume-edge":  # a sweep of one pass of the pairs (the default: two)
            runs["one pass"] = (make_smoother(mesh, m, regions=regions), len(mesh.faces))
            runs["one pass"][0].pair_passes = 1
        start = {}
        for k, (s, _) in runs.items():
            s.run(warm)
            start[k] = s.geometry.positions.copy()
        best = dict.fromkeys(runs, np.inf)
        for _ in range(reps):
            for k, (s, _) in runs.items():
                s.geometry.positions[:] = start[k]
                s.sweep()
                best[k] = min(best[k], s.history[-1]["seconds"])
                del s.history[-1]
        out[m] = {k: 1e9 * best[k] / runs[k][1] for k in runs}
        del runs
    return out


def run_vtk(labels):
    import vtk
    from vtk.util import numpy_support

    vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(1)
    # a layer of background (0) around, so that the grains at the border close
    labels = np.pad(labels, 1)
    base = start_peak()
    t0 = time.perf_counter()
    img = vtk.vtkImageData()
    img.SetDimensions(*labels.shape)
    arr = numpy_support.numpy_to_vtk(labels.ravel(order="F").astype(np.int32), deep=True)
    img.GetPointData().SetScalars(arr)
    nets = vtk.vtkSurfaceNets3D()
    nets.SetInputData(img)
    nets.GenerateLabels(int(labels.max()), 1, int(labels.max()))
    nets.SetOutputMeshTypeToTriangles()
    nets.Update()  # default smoothing on
    seconds = time.perf_counter() - t0
    out = nets.GetOutput()
    pts = numpy_support.vtk_to_numpy(out.GetPoints().GetData()).astype(np.float64)
    faces = numpy_support.vtk_to_numpy(out.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    faces = faces.astype(np.int64)
    lab2 = numpy_support.vtk_to_numpy(out.GetCellData().GetArray("BoundaryLabels"))
    lab2 = lab2.astype(np.int64)
    peak = peak_mib() - base  # VTK's run and its result as arrays, not the measures
    # VTK's triangles face from their first boundary label to the second: in this
    # package's terms back = first, front = second, the background (0) outside. So
    # every grain's volume is the sigma-sum (as trimesh's volume of the grain's own
    # mesh with its winding fixed, to 1e-11 on a 40^3 volume) and the sheet dihedral
    # is measured as ours: pairs of faces of one label pair sharing an edge
    # (VTK's grains are not always closed with consistent orientation: measured
    # without that check)
    import trimesh

    import trimesh_conserve as tc

    mesh = trimesh.Trimesh(pts, faces, process=False)
    regions = np.column_stack((lab2[:, 1], lab2[:, 0]))
    vols = tc.region_volumes(mesh, regions, outside=0)
    counts = dict(zip(*np.unique(labels[labels > 0], return_counts=True)))
    change = np.array([vols[k] / counts[k] - 1 for k in counts])
    small = min(counts, key=counts.get)
    return {"faces": len(faces), "seconds": seconds, "peak_added": peak,
            "median_change": float(np.median(change)),
            "worst_change": float(change[np.argmax(np.abs(change))]),
            "smallest_grain_change": float(vols[small] / counts[small] - 1),
            "dihedral": sheet_dihedral(pts, faces, regions)}


def sheet_dihedral(pts, faces, regions):
    """Mean angle (degrees) between the faces of one label pair that share an edge
    (the pairs of exactly two such faces), the second turned where the two are not
    oriented alike."""
    from trimesh_conserve.arrays import triangle_edges, unique_rows

    _, he_edge, _, _ = triangle_edges(faces, len(pts))
    face = np.repeat(np.arange(len(faces)), 3)
    lo, hi = regions.min(axis=1)[face], regions.max(axis=1)[face]
    _, group, count = unique_rows(np.column_stack((he_edge, lo, hi)), return_inverse=True,
                                  return_counts=True)
    group = group.reshape(-1)
    two = count[group] == 2
    pairs = face[two][np.argsort(group[two], kind="stable")].reshape(-1, 2)
    a = pts[faces[:, 0]]
    n = np.cross(pts[faces[:, 1]] - a, pts[faces[:, 2]] - a)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    sign = np.where(regions[pairs[:, 0], 0] == regions[pairs[:, 1], 0], 1.0, -1.0)
    c = np.einsum("ij,ij->i", n[pairs[:, 0]], n[pairs[:, 1]]) * sign
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))).mean())


def child(args):
    labels = volume(args.size, args.grains, args.potts)
    if args.one == "vtk":
        out = run_vtk(labels)
    elif args.one.startswith("single:"):
        out = run_single(args.faces, args.sweeps, args.one[7:])
    elif args.one == "ratio":
        out = run_ratio(labels, args.sweeps, 7)
    elif args.one.startswith("time:"):
        out = run_timing(labels, args.sweeps, args.one[5:])
    else:  # a method, or "volume-edge+N": N target passes
        method, _, passes = args.one.partition("+")
        options = {"target_passes": int(passes)} if passes else {}
        out = run_ours(labels, args.sweeps, method, args.target, **options)
    print(json.dumps(out))


def fresh(args, one, **extra):
    cmd = [sys.executable, os.path.abspath(__file__), "--one", one, "--size", str(args.size),
           "--grains", str(args.grains), "--sweeps", str(args.sweeps)]
    if args.potts:
        cmd.append("--potts")
    for k, v in extra.items():
        cmd += [f"--{k}", str(v)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode:
        print(res.stderr[-2000:])
        return None
    return json.loads(res.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--grains", type=int, default=300)
    ap.add_argument("--sweeps", type=int, default=10)
    ap.add_argument("--potts", action="store_true")
    ap.add_argument("--one", default=None)
    ap.add_argument("--faces", type=int, default=0)
    ap.add_argument("--target", type=float, default=0.0)
    args = ap.parse_args()
    if args.one:
        return child(args)
    kind = "Potts" if args.potts else "Voronoi"
    try:
        import vtk  # noqa: F401  (the peer runs only where it is installed)
        have_vtk = True
    except ImportError:
        have_vtk = False
    v = fresh(args, "vtk") if have_vtk else None
    target = 1.5 * v["dihedral"] if v else 0.0
    ours = fresh(args, "volume-edge", target=target)
    shared = fresh(args, f"volume-edge+{PASSES}", target=target)
    lap = fresh(args, "laplacian", target=target)
    singles = {kind: fresh(args, f"single:{kind}", faces=ours["faces"])
               for kind in ("icosphere", "balls")}
    other = {m: fresh(args, f"time:{m}") for m in ("volume-node", "tsur")}
    other["volume-edge"] = ours
    print(f"{kind} {args.size}^3, {args.grains} grains, {ours['faces']} interface faces, "
          f"{args.sweeps} sweeps; fresh process each\n")
    rows = []
    for name, r in (("ours: volume-edge with regions (6 target passes, 2 pair passes)", ours),
                     ("ours: the same, own targets (target_passes=0)", shared),
                     ("laplacian with regions (DREAM.3D-like)", lap)):
        rows.append({"method": name, "extract s": f"{r['extract']:.2f}",
                     "set-up s": f"{r['setup']:.2f}", "ms / sweep": f"{r['ms_sweep']:.0f}",
                     "total s": f"{r['total']:.1f}",
                     "sweeps to quality": r["sweeps_to_quality"] or "not reached",
                     "s to quality": (f"{r['time_to_quality']:.1f}"
                                      if r["time_to_quality"] else "-"),
                     "peak MiB added": f"{r['peak_added']:.0f}",
                     "dihedral after": f"{r['dihedral'][-1]:.2f}",
                     "crossings undone": (f"{r['crossings']}, {r['undone']} sweeps"
                                          if r.get("crossings") is not None else "-"),
                     "grain change": f"worst {r['worst_drift']:.1e}"})
    if v:
        rows.append({"method": "VTK SurfaceNets, default smoothing, 1 thread",
                     "total s": f"{v['seconds']:.2f}", "s to quality": f"{v['seconds']:.2f}",
                     "peak MiB added": f"{v['peak_added']:.0f}",
                     "dihedral after": f"{v['dihedral']:.2f}",
                     "grain change": f"median {100 * v['median_change']:+.2f} %, worst "
                                     f"{100 * v['worst_change']:+.2f} %, smallest grain "
                                     f"{100 * v['smallest_grain_change']:+.2f} %"})
    names = {"icosphere": "a noisy icosphere", "balls": "voxel balls (a staircase)"}
    for kind, single in singles.items():
        rows.append({"method": f"volume-edge, one surface: {names[kind]}, "
                               f"{single['faces']} faces",
                     "set-up s": f"{single['setup']:.2f}",
                     "ms / sweep": f"{single['ms_sweep']:.0f}"})
    from _common import print_table

    print_table(rows, ["method", "extract s", "set-up s", "ms / sweep", "total s",
                       "sweeps to quality", "s to quality", "peak MiB added",
                       "dihedral after", "crossings undone", "grain change"])
    pf = lambda r, ms: 1e3 * ms / r["faces"]  # noqa: E731  (us per face)
    print("\nper face, regions against one surface (median sweep of each run):")
    for m in ("volume-edge", "volume-node", "tsur"):
        r = other[m]
        if not r:
            continue
        parts = [f"{m}: {pf(r, r['ms_sweep']):.3f} us with regions"]
        for kind, single in singles.items():
            one = pf(single, single[f"ms_{m}"])
            parts.append(f"{names[kind]} {one:.3f} us ({pf(r, r['ms_sweep']) / one:.2f}x)")
        print("  " + "; ".join(parts))
    ratio = fresh(args, "ratio")
    if ratio:
        print(f"per face, one sweep after {args.sweeps} from the same state, interleaved, "
              "least of 7 (one process):")
        for m, r in ratio.items():
            print(f"  {m}: {r['regions']:.0f} ns with regions; {names['balls']} "
                  f"{r['balls']:.0f} ns ({r['regions'] / r['balls']:.2f}x); "
                  f"{names['icosphere']} {r['icosphere']:.0f} ns "
                  f"({r['regions'] / r['icosphere']:.2f}x)")
            if "one pass" in r:
                one = r["one pass"]
                print(f"    one pass of the pairs per sweep: {one:.0f} ns "
                      f"({one / r['balls']:.2f}x, {one / r['icosphere']:.2f}x)")
    for kind, single in singles.items():
        print(f"  set-up: {1e3 * pf(ours, ours['setup']):.2f} us per face with regions, "
              f"{names[kind]} {1e3 * pf(single, single['setup']):.2f} us "
              f"({ours['setup'] / ours['faces'] / (single['setup'] / single['faces']):.2f}x)")
    for name, r in (("6 target passes, 2 pair passes (default)", ours), ("own targets", shared)):
        if v and r:
            print(f"{name}: labels -> result {r['total'] / v['seconds']:.0f}x VTK's time; "
                  f"memory {r['peak_added'] / max(v['peak_added'], 1):.1f}x; quality target "
                  f"{target:.2f} deg: "
                  + (f"{r['time_to_quality'] / v['seconds']:.0f}x VTK's time"
                     if r["time_to_quality"] else "not reached"))
        if r:
            print(f"dihedral per sweep, {name}:", " ".join(f"{x:.2f}" for x in r["dihedral"]))


if __name__ == "__main__":
    main()
