"""
Denoising quality: how close each smoother brings a noisy mesh back to its clean
surface, the conserving methods next to trimesh's own filters (and Open3D's or
PyMeshLab's Taubin when installed), in the same run.

Protocol: noise of 0.25 mean edge lengths (seeded), along the vertex normals or
isotropic. The figure is the symmetric mean surface distance, in mean edge
lengths: the mean of (smoothed vertices -> clean surface) and (clean vertices ->
smoothed surface); the second term keeps a filter that collapses thin parts from
looking good. Every method gets its best sweep (iteration) count from
{1, 2, 3, 5, 8, 13, 20, 30, 50}. Prints the table and writes a PNG of error against
sweeps per mesh. Every conserving method runs at its default options (``lowpass``:
the filter chosen by cross-validation, N its following sweeps); "lowpass (degree
N)" is also searched as the VTK peer is, its degree N over the same counts and its
pass band over the peer's, followed until it settles. "default
call" is ``tc.smooth(noisy)`` with no knob (the method picked from the mesh, its
sweeps by the noise level), and "auto ratio" is that result over the best peer's
("vs taubin": over trimesh's Taubin at its best N).
The peers: trimesh's Laplacian, Taubin and Humphrey filters, Open3D's Taubin when
installed, and VTK's windowed sinc (``vtkWindowedSincPolyDataFilter``, which
pyvista's ``smooth_taubin`` calls) at pass bands 0.01, 0.05 and 0.1 when vtk is.

    python benchmarks/bench_denoise.py [--meshes fandisk torus ...] [--png FILE]
        [--seeds 0 1 2] [--default-only]

``--seeds`` repeats every case with other noise seeds (the table's seed column);
``--default-only`` runs the default call and the peers alone (no best N of ours),
which is how the choice of method is checked across seeds.
"""

import argparse
import os

import numpy as np
import trimesh

from _common import print_table

import trimesh_conserve as tc

COUNTS = (1, 2, 3, 5, 8, 13, 20, 30, 50)
CONSERVING = ("volume-node", "volume-edge", "tsur", "bilateral", "lowpass")
PEERS = ("trimesh", "open3d", "vtk")
#: lowpass searched as the VTK peer is: degree N and pass band (the filter given)
LOWPASS_N = "lowpass (degree N)"
#: pass bands of VTK's windowed sinc filter (its own default is 0.1)
PASS_BANDS = (0.01, 0.05, 0.1)
SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared",
                      "meshes")
SAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "sample_meshes")


def load_meshes(names):
    """The clean meshes: shared ones when present, the project's samples, an icosphere."""
    out = {}
    shared = {"fandisk": "fandisk.obj", "torus": "torus.STL", "featuretype": "featuretype.STL",
              "rabbit": "rabbit.obj", "bunny": "bunny.ply"}
    for name in names:
        if name == "icosphere":
            out[name] = trimesh.creation.icosphere(4)
        elif name in shared and os.path.exists(os.path.join(SHARED, shared[name])):
            m = trimesh.load(os.path.join(SHARED, shared[name]), force="mesh")
            m.merge_vertices()
            if name == "rabbit":  # its largest closed body
                bodies = [b for b in m.split(only_watertight=True)]
                m = max(bodies, key=lambda b: len(b.faces)) if bodies else m
            if name == "bunny":  # duplicate faces out; its holes stay (boundary fixed)
                m.update_faces(m.unique_faces())
                m.remove_unreferenced_vertices()
            out[name] = m
        elif os.path.exists(os.path.join(SAMPLES, name + ".ply")):
            out[name] = trimesh.load(os.path.join(SAMPLES, name + ".ply"), force="mesh")
    return out


def add_noise(mesh, kind, seed=0, amount=0.25):
    rng = np.random.default_rng(seed)
    el = mesh.edges_unique_length.mean()
    if kind == "normal":
        d = mesh.vertex_normals * rng.normal(0, amount * el, (len(mesh.vertices), 1))
    else:
        d = rng.normal(0, amount * el / np.sqrt(3), mesh.vertices.shape)
    return trimesh.Trimesh(mesh.vertices + d, mesh.faces, process=False)


def distance(a, clean, el):
    """Symmetric mean surface distance in mean edge lengths (inf for a blown-up result)."""
    if not np.isfinite(a.vertices).all() or np.ptp(a.vertices, axis=0).max() > 10 * np.ptp(
            clean.vertices, axis=0).max():
        return float("inf")
    _, d1, _ = trimesh.proximity.closest_point(clean, a.vertices)
    _, d2, _ = trimesh.proximity.closest_point(a, clean.vertices)
    return 0.5 * (d1.mean() + d2.mean()) / el


def ours(noisy, method, clean, el):
    """Distance and relative drift after every count of sweeps (default options)."""
    s = tc.api.make_smoother(noisy, method, non_manifold="pin")  # the bunny has such edges
    out, drift, done = {}, {}, 0
    for n in COUNTS:
        s.run(sweeps=n - done)
        done = n
        out[n] = distance(s.to_trimesh(), clean, el)
        drift[n] = s.history[-1]["drift"]
    return out, drift


def lowpass_filters(noisy, clean, el):
    """``lowpass`` on VTK's terms: its degree N in the counts and every pass band of the
    peer, followed until it settles (``sweeps="auto"``); the best band per N."""
    out, drift = {}, {}
    for n in COUNTS:
        if n < 2:  # degree 1 does not keep the shape
            continue
        best = None
        for band in PASS_BANDS:
            s = tc.LowpassSmoother(noisy, degree=n, pass_band=band, non_manifold="pin")
            s.run("auto")
            d = distance(s.to_trimesh(), clean, el)
            if best is None or d < best[0]:
                best = (d, s.history[-1]["drift"] if s.history else 0.0)
        out[n], drift[n] = best
    return out, drift


def default_call(noisy, clean, el):
    """Distance, sweeps, drift and method of the call without knobs, ``tc.smooth(noisy)``."""
    s = tc.api.make_smoother(noisy, None, non_manifold="pin")  # the bunny needs the pin
    s.run(tc.api.default_sweeps(s, None))
    return distance(s.to_trimesh(), clean, el), len(s.history), s.history[-1]["drift"], s.method


def trimesh_filter(noisy, name, clean, el):
    out, vol = {}, {}
    for n in COUNTS:
        m = noisy.copy()
        if name == "laplacian":
            trimesh.smoothing.filter_laplacian(m, lamb=0.5, iterations=n,
                                               volume_constraint=False)
        elif name == "taubin":
            trimesh.smoothing.filter_taubin(m, lamb=0.5, nu=0.53, iterations=n)
        else:
            trimesh.smoothing.filter_humphrey(m, alpha=0.1, beta=0.5, iterations=n)
        out[n] = distance(m, clean, el)
        vol[n] = m.volume / noisy.volume - 1 if noisy.is_watertight else float("nan")
    return out, vol


def other_taubin(noisy, clean, el):
    """Open3D's Taubin filter, when Open3D is installed."""
    try:
        import open3d as o3d
    except ImportError:
        return None
    out, vol = {}, {}
    for n in COUNTS:
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(noisy.vertices),
                                      o3d.utility.Vector3iVector(noisy.faces))
        m = m.filter_smooth_taubin(number_of_iterations=n)
        smoothed = trimesh.Trimesh(np.asarray(m.vertices), noisy.faces, process=False)
        out[n] = distance(smoothed, clean, el)
        vol[n] = smoothed.volume / noisy.volume - 1 if noisy.is_watertight else float("nan")
    return out, vol


def vtk_sinc(noisy, clean, el, pass_band):
    """VTK's windowed sinc filter (pyvista's ``smooth_taubin``), when vtk is importable."""
    try:
        from vtkmodules.util.numpy_support import (numpy_to_vtk, numpy_to_vtkIdTypeArray,
                                                   vtk_to_numpy)
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkFiltersCore import vtkWindowedSincPolyDataFilter
    except ImportError:
        return None
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(noisy.vertices, dtype=np.float64), deep=True))
    f = np.asarray(noisy.faces, dtype=np.int64)
    offsets = np.arange(0, 3 * len(f) + 1, 3, dtype=np.int64)
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(f.ravel(), deep=True))
    poly = vtkPolyData()
    poly.SetPoints(pts)
    poly.SetPolys(cells)
    out, vol = {}, {}
    for n in COUNTS:
        filt = vtkWindowedSincPolyDataFilter()
        filt.SetInputData(poly)
        filt.SetNumberOfIterations(n)
        filt.SetPassBand(pass_band)
        filt.NormalizeCoordinatesOn()  # as VTK's documentation recommends
        filt.FeatureEdgeSmoothingOff()
        filt.BoundarySmoothingOn()
        filt.Update()
        v = vtk_to_numpy(filt.GetOutput().GetPoints().GetData()).astype(np.float64)
        smoothed = trimesh.Trimesh(v, noisy.faces, process=False)
        if np.abs(v - noisy.vertices).max() > 20 * el:  # diverged (the bunny's odd edges)
            out[n], vol[n] = float("inf"), float("nan")
            continue
        out[n] = distance(smoothed, clean, el)
        vol[n] = smoothed.volume / noisy.volume - 1 if noisy.is_watertight else float("nan")
    return out, vol


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", nargs="+",
                    default=["icosphere", "torus", "fandisk", "featuretype", "rabbit",
                             "bunny", "voxel_ball", "noisy_box"])
    ap.add_argument("--noise", nargs="+", default=["normal", "isotropic"])
    ap.add_argument("--png", default="bench_denoise.png")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--default-only", action="store_true")
    args = ap.parse_args()
    meshes = load_meshes(args.meshes)
    rows, curves = [], {}
    for name, clean in meshes.items():
        el = clean.edges_unique_length.mean()
        for kind, seed in ((k, sd) for k in args.noise for sd in args.seeds):
            noisy = add_noise(clean, kind, seed=seed)
            results = {}
            mine = () if args.default_only else CONSERVING
            for method in mine:
                results[method] = ours(noisy, method, clean, el)
            if mine:
                results[LOWPASS_N] = lowpass_filters(noisy, clean, el)
            a = default_call(noisy, clean, el)
            for f in ("laplacian", "taubin", "humphrey"):
                results["trimesh " + f] = trimesh_filter(noisy, f, clean, el)
            o3d = other_taubin(noisy, clean, el)
            if o3d is not None:
                results["open3d taubin"] = o3d
            for band in PASS_BANDS:
                sinc = vtk_sinc(noisy, clean, el, band)
                if sinc is not None:
                    results[f"vtk sinc {band:g}"] = sinc
            curves[(name, kind, seed)] = {k: v[0] for k, v in results.items()}

            def best(keys):
                k = min(keys, key=lambda k: min(results[k][0].values()))
                n = min(results[k][0], key=results[k][0].get)
                return k, n, results[k][0][n], results[k][1][n]

            p = best([k for k in results if k.startswith(PEERS)])  # the best peer
            c = best(list(CONSERVING) + [LOWPASS_N]) if mine else None
            b = best(["bilateral"]) if mine else None
            rows.append({
                "mesh": name, "noise": kind, "seed": seed, "vertices": len(clean.vertices),
                "best conserving": f"{c[2]:.4f} ({c[0]}, N={c[1]}, drift {c[3]:.0e})"
                if c else "-",
                "bilateral": f"{b[2]:.3f} (N={b[1]})" if b else "-",
                "default call": f"{a[0]:.4f} ({a[3]}, N={a[1]})",
                "best peer": f"{p[2]:.4f} ({p[0]}, N={p[1]}, volume {p[3]:+.1%})",
                "ratio": f"{c[2] / p[2]:.3f}" if c else "-",
                "auto ratio": f"{a[0] / p[2]:.3f}",
                "vs taubin": f"{a[0] / min(results['trimesh taubin'][0].values()):.3f}",
            })
            print(f"{name} / {kind} / seed {seed}: " + ", ".join(
                f"{k} {min(v[0].values()):.3f}" for k, v in results.items()), flush=True)
    print()
    print_table(rows, ["mesh", "noise", "seed", "vertices", "best conserving", "bilateral",
                       "default call", "best peer", "ratio", "auto ratio", "vs taubin"])
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        keys = list(curves)
        cols = 2
        rows_n = (len(keys) + cols - 1) // cols
        fig, axes = plt.subplots(rows_n, cols, figsize=(11, 3.2 * rows_n), squeeze=False)
        for ax, key in zip(axes.ravel(), keys):
            for method, values in curves[key].items():
                style = "-" if method in CONSERVING + (LOWPASS_N,) else "--"
                ax.plot(list(values), list(values.values()), style, marker=".", label=method)
            ax.set_xscale("log")
            ax.set_title(f"{key[0]}, noise {key[1]}, seed {key[2]}")
            ax.set_xlabel("sweeps / iterations")
            ax.set_ylabel("distance (edge lengths)")
        axes.ravel()[0].legend(fontsize=7)
        for ax in axes.ravel()[len(keys):]:
            ax.set_visible(False)
        fig.tight_layout()
        fig.savefig(args.png, dpi=100)
        print(f"\nplot: {args.png}")
    except ImportError:
        pass


if __name__ == "__main__":
    main()
