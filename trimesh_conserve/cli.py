"""
The ``trimesh-conserve`` command line: ``smooth``, ``batch``, ``info``, ``demo``.
"""

import argparse
import json
import os
import sys

import trimesh

from . import plots
from .render import _vtk as render_extra
from ._version import __version__
from .api import smooth
from .atomic import check_output, check_writable, file_extension as _extension
from .atomic import write_bytes_atomic
from .batch import (
    check_report_path, labels_file, load_previous_report, run_batch, smooth_file,
)
from .geometry import input_kind
from .io import check_output_type, load_geometry
from .options import BACKENDS, NON_MANIFOLD
from .regions import LABEL_EXTENSIONS
from .batch.chunked import chunked_report_lines, smooth_labels
from .batch.describe import describe_labels, is_label_input
from .batch.maps import map_file, map_report_lines
from .regions.lazy import is_lazy_input
from .regions.files import check_region_output
from .regions.maps import MAP_OUTPUTS, check_map_output
from .registry import default_method, methods
from .report import describe, measure
from .samples import SAMPLES, load_sample
from .smoothers.laplacian import WEIGHTS

__all__ = ["main"]


def _add_smoothing_options(p):
    p.add_argument("--method", choices=methods(), default=None,
                   help="smoothing method (default: picked from a mesh, volume-edge for "
                        "voxel staircases, lowpass for smooth noisy surfaces and bilateral "
                        "for the rest, both with --sweeps auto; area-edge for 2-D "
                        "drawings, volume-edge for label images)")
    p.add_argument("--sweeps", type=_sweeps_arg, default=None,
                   help="number of sweeps (default 10, or 'auto' with the picked "
                        "denoiser), or 'auto': until the surface has moved by the noise "
                        "level estimated from the input (meshes)")
    p.add_argument("--relax", type=float, default=None,
                   help="under-relaxation factor in (0, 1] (conserving methods)")
    p.add_argument("--tol", type=float, default=None,
                   help="stop when a sweep lowers the roughness by less than TOL x itself "
                        "(or raises it), or moves nothing by more than TOL x mean edge length")
    p.add_argument("--feature-angle", type=float, default=None, metavar="DEG",
                   help="keep creases sharper than DEG degrees (meshes)")
    p.add_argument("--sigma", type=float, default=None,
                   help="bilateral: range of the normal weights (default: 0.25, about 15 "
                        "degrees, up to 0.8 on coarse low-poly meshes); larger smooths "
                        "more and keeps fewer creases")
    p.add_argument("--degree", type=_whole_or_auto, default=None,
                   help="lowpass: degree of the windowed-sinc filter (default: chosen with "
                        "the pass band by cross-validation)")
    p.add_argument("--pass-band", type=float, default=None, metavar="K",
                   help="lowpass and taubin: pass band (lowpass default: chosen by "
                        "cross-validation)")
    p.add_argument("--target-passes", type=int, default=None, metavar="N", help="volume-edge "
                   "with regions: pair targets from N region Laplacian passes (default 6); 0 "
                   "takes each vertex class's own targets (the thesis's), in about 3x the sweeps")
    p.add_argument("--allow-rougher", action="store_true",
                   help="keep sweeps that raise the mean dihedral angle (by default such a "
                        "sweep is undone and smoothing stops: a clean mesh never gets "
                        "rougher)")
    p.add_argument("--no-guard", action="store_true",
                   help="do not refuse moves that would invert faces")
    p.add_argument("--backend", choices=BACKENDS, default=None)
    p.add_argument("--weights", choices=WEIGHTS, default=None,
                   help="Laplacian target: ring centroid (default), inverse edge length, "
                        "or cotangent (baselines only)")
    p.add_argument("--non-manifold", choices=NON_MANIFOLD, default=None,
                   help="edges shared by more than two faces (e.g. voxels touching along "
                        "an edge): fail (default) or hold their vertices fixed (meshes)")
    p.add_argument("--no-weld", action="store_true",
                   help="keep every vertex of the file apart: merge nothing on loading and "
                        "do not weld coincident vertices for topology (meshes)")
    p.add_argument("--report", metavar="FILE.json", default=None,
                   help="write a JSON report")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw a picture of the result: a rendering of every face before "
                        "and after (needs the plot extra: matplotlib and VTK)")
    p.add_argument("--overwrite", action="store_true",
                   help="allow replacing existing files (never implied)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def _whole_or_auto(text):
    try:
        return text if text == "auto" else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number or 'auto', got {text!r}") from None


def _sweeps_arg(text):
    value = _whole_or_auto(text)
    if value != "auto" and value < 0:
        raise argparse.ArgumentTypeError("--sweeps must be >= 0")
    return value


def _options(args):
    opts = {"relax": args.relax, "feature_angle": args.feature_angle,
            "backend": args.backend, "non_manifold": args.non_manifold,
            "weights": args.weights, "sigma": args.sigma, "degree": args.degree,
            "pass_band": args.pass_band, "target_passes": args.target_passes}
    if args.no_guard:
        opts["guard"] = False
    if getattr(args, "allow_rougher", False):
        opts["monotone"] = False
    if getattr(args, "no_weld", False):
        opts["weld"] = False
    return {k: v for k, v in opts.items() if v is not None}


def _progress(args):
    return (not args.quiet) and sys.stderr.isatty()


def _write_json(data, path):
    """Write a report atomically; its path was checked before the work began."""
    write_bytes_atomic(json.dumps(data, indent=2, default=float) + "\n", path)


def _check_paths(args, resume=False, regions=False):
    """
    Check --report, --plot and the output's type before any work: folders, existing
    files, matplotlib (``regions``: the output holds a mesh with regions).
    """
    check_report_path(args.report, overwrite=args.overwrite, resume=resume)
    if args.plot:
        if os.path.splitext(args.plot)[1].lower() != ".png":
            raise ValueError(f"--plot {args.plot}: the picture is written as PNG; name it .png")
        check_output(args.plot, overwrite=args.overwrite)
        _need_plot(args)
    if getattr(args, "output", None):
        if regions and _extension(args.output) in MAP_OUTPUTS:
            check_map_output(args.output)
        elif regions:
            check_region_output(args.output)
        else:
            check_output_type(args.output)


def _describe_quantity(rec):
    q = rec["quantity"]
    if rec.get("apex") is not None:
        a = ", ".join(f"{x:.6g}" for x in rec["apex"])
        q = f"{q} from ({a})"
    return q


def _print_warnings(rec):
    for w in rec.get("warnings") or []:
        print(f"  warning: {w}")


def _need_plot(args):
    """Fail before any work when --plot is asked for and matplotlib is missing."""
    if getattr(args, "plot", None):
        plots._pyplot()
        render_extra()


def _failed(args, rec):
    """One line on stderr, the report if asked for; exit status 1."""
    print(f"trimesh-conserve: {rec['error']}", file=sys.stderr)
    if args.report:
        _write_json({"version": __version__, "files": [rec]}, args.report)
    return 1


def _finish(args, rec, plot):
    """Write the report and the picture of one finished file."""
    if args.report:
        _write_json({"version": __version__, "files": [rec]}, args.report)
    if args.plot:
        extra = {"hide": args.hide} if getattr(args, "hide", None) is not None else {}
        getattr(plots, plot)(rec, args.plot, overwrite=args.overwrite, **extra)
    return 0


def _cmd_smooth(args):
    _check_paths(args)
    task = {"input": args.input, "output": args.output, "method": args.method,
            "sweeps": args.sweeps, "tol": args.tol, "options": _options(args),
            "overwrite": args.overwrite, "progress": _progress(args),
            "roughness_history": bool(args.plot)}
    rec = smooth_file(task)
    if rec["status"] != "ok":
        return _failed(args, rec)
    if not args.quiet:
        print(f"{rec['input']} -> {rec['output']}  [{rec['method']}, "
              f"{rec['sweeps_done']} sweeps, {rec['seconds']:.2f} s]")
        if rec.get("chosen"):
            print(f"  method picked: {rec['chosen']}")
        print(f"  {_describe_quantity(rec)}: {rec['before']:.12g} -> {rec['after']:.12g}  "
              f"(relative drift {rec['drift']:.2e})")
        if rec.get("trimesh_volume_before") is not None:
            print(f"  trimesh volume (not conserved, open surface): "
                  f"{rec['trimesh_volume_before']:.12g} -> {rec['trimesh_volume_after']:.12g}")
        print(f"  roughness {rec['roughness_before']:.3f} -> {rec['roughness_after']:.3f} deg"
              f"   rejected moves {rec['rejected']}")
        _print_warnings(rec)
    return _finish(args, rec, "plot_file")


def _cmd_batch(args):
    _check_paths(args, resume=args.resume)
    previous = load_previous_report(args.report) if args.resume else {}
    report = run_batch(args.inputs, args.out_dir, method=args.method,
                       sweeps=args.sweeps, tol=args.tol, options=_options(args),
                       jobs=args.jobs, scheduler=args.scheduler, resume=args.resume,
                       overwrite=args.overwrite, progress=_progress(args), previous=previous)
    for r in report["files"]:
        if r["status"] == "failed":  # even with --quiet: what went wrong is an error
            print(f"FAILED   {r['input']}: {r['error']}", file=sys.stderr if args.quiet
                  else sys.stdout)
    if not args.quiet:
        for r in report["files"]:
            if r["status"] == "ok":
                again = "  (from the earlier report)" if r.get("resumed") else ""
                seconds = f"  {r['seconds']:.2f} s" if r.get("seconds") is not None else ""
                print(f"ok       {r['input']} -> {r['output']}  {r['quantity']} drift "
                      f"{r['drift']:.2e}{seconds}{again}")
                _print_warnings(r)
            elif r["status"] == "skipped":
                print(f"skipped  {r['input']} (output exists)")
        print(f"{report['succeeded']} ok, {report['failed']} failed, "
              f"{report['skipped']} skipped in {report['seconds']:.2f} s")
    if args.report:
        _write_json(report, args.report)
    if report["interrupted"]:
        where = f"; partial report in {args.report}" if args.report else ""
        print(f"trimesh-conserve: interrupted: {report['succeeded'] + report['failed']} of "
              f"{len(report['files'])} files finished{where}", file=sys.stderr)
        return 130
    if args.plot:
        plots.plot_batch(report, args.plot, overwrite=args.overwrite)
    return 1 if report["failed"] else 0


def _chunked(args):
    """A label volume of any size, chunk by chunk on Dask, into a folder."""
    check_report_path(args.report, overwrite=args.overwrite, resume=args.resume)
    m = smooth_labels(args.input, args.output, spacing=args.spacing, outside=args.outside,
                      method=args.method or "volume-edge",
                      chunks=128 if args.chunks is None else args.chunks,
                      sweeps=10 if args.sweeps is None else args.sweeps, passes=args.passes,
                      scheduler=args.scheduler, resume=args.resume, overwrite=args.overwrite,
                      progress=_progress(args), **_options(args))
    if not args.quiet:
        print("\n".join(chunked_report_lines(m)))
    if args.report:
        _write_json({"version": __version__, "files": [m]}, args.report)
    return 0 if m["worst_drift"] <= 1e-9 else 1


def _cmd_labels(args):
    if args.chunks is not None or is_lazy_input(args.input) or not _extension(args.output):
        return _chunked(args)
    _check_paths(args, regions=True)
    if args.split_dir:
        if not os.path.isdir(args.split_dir):
            raise ValueError(f"--split-dir {args.split_dir} does not exist")
        check_writable(args.split_dir, "--split-dir")
    if args.spacing is not None and len(args.spacing) not in (2, 3):
        raise ValueError(f"--spacing takes 3 numbers for a volume, 2 (dx dy) for an image, "
                         f"got {len(args.spacing)}")
    task = {"input": args.input, "output": args.output, "spacing": args.spacing,
            "outside": args.outside, "sweeps": 10 if args.sweeps is None else args.sweeps,
            "split_dir": args.split_dir,
            "overwrite": args.overwrite, "method": args.method, "tol": args.tol,
            "options": _options(args), "progress": _progress(args)}
    if _extension(args.output) in MAP_OUTPUTS:
        if args.fix_junctions:
            task["options"]["fix_junctions"] = True
        return _map_report(args, map_file({**task, "plot": args.plot}))
    if args.fix_junctions:
        raise ValueError("--fix-junctions applies to 2-D maps (a .geojson, .svg, .dxf or "
                         ".gpkg output)")
    rec = labels_file(task)
    if rec["status"] != "ok":
        return _failed(args, rec)
    if not args.quiet:
        shape = "x".join(map(str, rec["shape"]))
        print(f"{rec['input']} -> {rec['output']}  [{shape} voxels, {rec['n_regions']} "
              f"regions, {rec['faces']} faces, {rec['seconds']:.2f} s]")
        done = (f"{rec['method']}, {rec['sweeps_done']} sweeps, roughness "
                f"{rec['roughness_before']:.2f} -> {rec['roughness_after']:.2f} deg, "
                f"rejected {rec['rejected']}, skipped {rec['skipped']}"
                if rec["sweeps_done"] else "not smoothed (--sweeps 0)")
        print(f"  triple-line edges {rec['triple_line_edges']}, quadruple points "
              f"{rec['quadruple_points']}; {done}")
        print(f"  {'region':>8} {'voxels':>9} {'voxel volume':>14} {'in the file':>16} "
              f"{'rel. drift':>10}")
        for lab, r in rec["regions"].items():
            print(f"  {lab:>8} {r['voxels']:>9} {r['voxel_volume']:>14.8g} "
                  f"{r['after']:>16.10g} {r['drift']:>10.1e}")
        print(f"  worst relative drift {rec['drift']:.1e}")
        _print_warnings(rec)
    return _finish(args, rec, "plot_regions")


def _map_report(args, rec):
    """The report of a 2-D map: every region's area before and after, the worst drift."""
    if rec["status"] != "ok":
        return _failed(args, rec)
    if not args.quiet:
        print("\n".join(map_report_lines(rec)))
        _print_warnings(rec)
    if args.report:
        _write_json({"version": __version__, "files": [rec]}, args.report)
    return 0


def _cmd_info(args):
    try:
        if is_label_input(args.input, LABEL_EXTENSIONS):
            info = describe_labels(args.input, outside=args.outside)
        else:
            info = describe(load_geometry(args.input))
    except ValueError as exc:
        print(f"trimesh-conserve: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    width = max(len(k) for k in info)
    for k, v in info.items():
        if isinstance(v, list):
            v = ", ".join(map(str, v)) if v else "none"
        elif v is None:
            v = "n/a"
        print(f"{k.replace('_', ' '):<{width}}  {v}")
    return 0


def demo_table(sweeps=10):
    """Rows of the demo: every bundled sample smoothed with its conserving method."""
    rows = []
    for name in SAMPLES:
        geom = load_sample(name)
        method = default_method(input_kind(geom))
        m0 = measure(geom)
        out = smooth(geom, method=method, sweeps=sweeps)
        m1 = measure(out, like=m0)
        q, before, rough0, after, rough1 = (m0["quantity"], m0["value"], m0["roughness"],
                                            m1["value"], m1["roughness"])
        row = {"sample": name, "method": method, "quantity": q, "before": before,
               "after": after, "drift": abs(after / before - 1) if before else abs(after),
               "rough0": rough0, "rough1": rough1, "laplacian_drift": None}
        if isinstance(geom, trimesh.Trimesh):
            lap = trimesh.smoothing.filter_laplacian(
                geom.copy(), lamb=0.5, iterations=sweeps, volume_constraint=False)
            row["laplacian_drift"] = lap.volume / before - 1
        rows.append(row)
    return rows


def _cmd_demo(args):
    rows = demo_table(args.sweeps)
    if args.quiet:
        return 0
    print(f"trimesh-conserve {__version__}: {args.sweeps} sweeps on the bundled samples\n")
    head = (f"{'sample':<16} {'method':<12} {'quantity':<10} {'before':>14} {'after':>14} "
            f"{'rel. drift':>10} {'roughness (deg)':>17} {'laplacian':>10}")
    print(head)
    print("-" * len(head))
    for r in rows:
        lap = "" if r["laplacian_drift"] is None else f"{r['laplacian_drift']:+.2%}"
        rough = f"{r['rough0']:6.2f} -> {r['rough1']:5.2f}"
        print(f"{r['sample']:<16} {r['method']:<12} {r['quantity']:<10} {r['before']:>14.8f} "
              f"{r['after']:>14.8f} {r['drift']:>10.1e} {rough:>17} {lap:>10}")
    print("\nrel. drift: |after/before - 1| of trimesh's own volume / Path2D.area; "
          "laplacian: trimesh.smoothing.filter_laplacian\n(volume_constraint=False) with "
          "the same number of iterations, for comparison.")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(
        prog="trimesh-conserve",
        description="Smooth meshes and 2-D drawings without changing the volume or "
                    "area they enclose.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("smooth", help="smooth one mesh or drawing",
                       description="Smooth one mesh (any format trimesh reads) or 2-D "
                                   "drawing (DXF, SVG) into OUTPUT.")
    p.add_argument("input", metavar="INPUT")
    p.add_argument("output", metavar="OUTPUT")
    _add_smoothing_options(p)
    p.set_defaults(func=_cmd_smooth)

    p = sub.add_parser("batch", help="smooth many files, locally or on a Dask cluster",
                       description="Smooth files, folders or glob patterns into --out-dir. "
                                   "A file that fails is recorded and the rest go on; the "
                                   "exit status is 1 if any failed.")
    p.add_argument("inputs", nargs="+", metavar="INPUT")
    p.add_argument("--out-dir", required=True, metavar="DIR")
    p.add_argument("--jobs", type=int, default=None,
                   help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true",
                   help="skip inputs whose output already exists (outputs are written "
                        "atomically, so an existing one is complete); an existing --report "
                        "is merged: skipped files keep their earlier records")
    _add_smoothing_options(p)
    p.set_defaults(func=_cmd_batch)

    p = sub.add_parser("labels", help="interfaces of a label image, with their regions",
                       description="Extract the interfaces between the labels of a 3-D "
                                   "label image (.npy, .npz, TIFF, NIfTI, NRRD, .vti) as one "
                                   "mesh whose faces keep the two regions they separate, "
                                   "and report every region's volume.")
    p.add_argument("input", metavar="INPUT")
    p.add_argument("output", metavar="OUTPUT", help=".ply (regions as face properties), "
                                                    ".vtu or .vtk (meshio); for a 2-D "
                                                    "image .geojson, .svg, .dxf or .gpkg")
    p.add_argument("--spacing", type=float, nargs="+", default=None, metavar="D",
                   help="voxel size DX DY DZ, or pixel size DX DY of a 2-D image (default: "
                        "the file's, else 1)")
    p.add_argument("--fix-junctions", action="store_true",
                   help="2-D maps: hold the triple junctions (by default they move in "
                        "exact pairs)")
    p.add_argument("--outside", type=int, default=-1,
                   help="label of everything beyond the grid (default -1)")
    p.add_argument("--split-dir", default=None, metavar="DIR",
                   help="also write every region's closed surface into DIR")
    p.add_argument("--chunks", type=int, default=None, metavar="N",
                   help="any size: chunks of N voxels (default 128 for .zarr, TIFF folders "
                        "or a folder OUTPUT) on Dask, into the folder OUTPUT")
    p.add_argument("--passes", type=int, default=2, help="--chunks: decompositions, "
                   "each shifted by half a chunk (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="--chunks: a Dask cluster (default: local processes)")
    p.add_argument("--resume", action="store_true", help="--chunks: keep whole chunks")
    p.add_argument("--hide", type=int, nargs="+", default=None, metavar="LABEL",
                   help="--plot: labels not to draw (default: the background, the region "
                        "that covers most of the outer box)")
    _add_smoothing_options(p)
    p.set_defaults(func=_cmd_labels)

    p = sub.add_parser("info", help="what a file holds and which methods apply",
                       description="Vertices, faces, bodies, watertightness, winding, "
                                   "boundary and non-manifold edges, volume or area, and "
                                   "the methods that apply.")
    p.add_argument("input", metavar="INPUT")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--outside", type=int, default=None,
                   help="label images: the label beyond the grid (default -1, or below "
                        "every label when -1 is used)")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("demo", help="smooth the bundled samples and print a table",
                       description="Smooth the bundled samples and print volume/area "
                                   "before and after, drift and roughness.")
    p.add_argument("--sweeps", type=int, default=10)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    if isinstance(getattr(args, "sweeps", None), int) and args.sweeps < 0:
        parser.error("--sweeps must be >= 0")
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        parser.error("--jobs must be >= 1")
    try:
        return args.func(args)
    except ValueError as exc:  # what the user can fix: one line, no traceback
        print(f"trimesh-conserve: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder gone read-only or full while working
        name = f" {exc.filename}" if exc.filename else ""
        print(f"trimesh-conserve: cannot write{name}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trimesh-conserve: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
