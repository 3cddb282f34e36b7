"""
Loading, measuring and safely writing geometry for the command line and batches.

Outputs are written to a temporary file in the destination folder and renamed into
place, so an interrupted run never leaves a partial file; nothing is overwritten
unless asked for.
"""

import os
import tempfile

import numpy as np
import trimesh

from . import checks

__all__ = ["PATH_EXTENSIONS", "load_geometry", "describe", "measure", "write_atomic",
           "check_output", "ply_double", "export_bytes"]

#: file types loaded as 2-D drawings (Path2D)
PATH_EXTENSIONS = (".dxf", ".svg")


def _extension(path):
    return os.path.splitext(str(path))[1].lower()


def load_geometry(path):
    """
    Load a mesh (any format trimesh reads) or a 2-D drawing (DXF, SVG).

    Returns
    -------
    geometry : trimesh.Trimesh or trimesh.path.Path2D

    Raises
    ------
    ValueError
      If the file is missing, unreadable, or holds no triangles / no 2-D curves.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    try:
        if ext in PATH_EXTENSIONS:
            geom = trimesh.load(path)
        else:
            geom = trimesh.load(path, force="mesh")
    except Exception as exc:
        raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
    from trimesh.path import Path2D, Path3D

    if isinstance(geom, Path3D):
        try:
            geom, _ = geom.to_planar()
        except Exception as exc:
            raise ValueError(f"{path} holds 3-D curves that are not planar: {exc}") from exc
    if isinstance(geom, trimesh.Trimesh):
        if len(geom.faces) == 0:
            raise ValueError(f"{path} holds no triangles")
        return geom
    if isinstance(geom, Path2D):
        if len(geom.entities) == 0:
            raise ValueError(f"{path} holds no curves")
        return geom
    raise ValueError(f"{path} holds a {type(geom).__name__}, not a mesh or a 2-D drawing")


def describe(geom):
    """What a user needs to know before smoothing: a dict of plain values."""
    from .registry import CONSERVING_METHODS, CURVE_METHODS, SURFACE_METHODS

    if isinstance(geom, trimesh.Trimesh):
        info = {
            "kind": "surface",
            "vertices": int(len(geom.vertices)),
            "faces": int(len(geom.faces)),
        }
        problem = None
        try:
            from .adapters import MeshAdapter

            adapter = MeshAdapter(geom)
            t = adapter.table
            info["welded_vertices"] = int(t.n_vertices)
            info["boundary_edges"] = int(t.boundary_edges.sum())
            info["non_manifold_edges"] = 0
            info["winding_consistent"] = True
        except ValueError as exc:
            problem = str(exc)
            info["winding_consistent"] = bool(geom.is_winding_consistent)
            edges = np.sort(geom.edges, axis=1)
            _, counts = np.unique(edges, axis=0, return_counts=True)
            info["non_manifold_edges"] = int(np.count_nonzero(counts > 2))
            info["boundary_edges"] = int(np.count_nonzero(counts == 1))
        info["bodies"] = int(geom.body_count)
        info["watertight"] = bool(geom.is_watertight)
        info["volume"] = float(geom.volume) if geom.is_watertight else None
        info["area"] = float(geom.area)
        if problem is None:
            info["methods"] = list(SURFACE_METHODS)
            info["conserving_methods"] = [m for m in SURFACE_METHODS if m in CONSERVING_METHODS]
            if info["boundary_edges"]:
                info["note"] = ("open surface: boundary vertices stay fixed and the signed "
                                "cone volume is conserved")
        else:
            info["methods"] = []
            info["conserving_methods"] = []
            info["problem"] = problem
        return info
    from .adapters import PathAdapter

    adapter = PathAdapter(geom)
    c = adapter.curves
    return {
        "kind": "curve",
        "vertices": int(len(geom.vertices)),
        "entities": int(len(geom.entities)),
        "closed_loops": int(c.closed.sum()),
        "open_curves": int((~c.closed).sum()),
        "points": int(c.n_points),
        "discretised": bool(adapter.discretised),
        "area": float(geom.area),
        "methods": list(CURVE_METHODS),
        "conserving_methods": [m for m in CURVE_METHODS if m in CONSERVING_METHODS],
    }


def measure(geom):
    """
    Conserved quantity and roughness of a geometry.

    Returns
    -------
    quantity_name : str
      ``"volume"`` (trimesh's ``volume``) or ``"area"`` (``Path2D.area``).
    quantity : float
    roughness : float
      Mean dihedral angle (meshes) or mean turning angle (paths), degrees.
    """
    if isinstance(geom, trimesh.Trimesh):
        return "volume", float(geom.volume), checks.roughness(geom)
    from .adapters import PathAdapter

    curves = PathAdapter(geom).curves
    angles = [checks.turning_angles(curves.points[a:b], closed=bool(c))
              for a, b, c in zip(curves.offsets[:-1], curves.offsets[1:], curves.closed)]
    a = np.concatenate(angles) if angles else np.zeros(1)
    rough = float(np.degrees(a.mean())) if len(a) else 0.0
    if curves.closed.any():
        return "area", float(geom.area), rough
    # open curves only: the area between every curve and its chord
    return "chord area", float(np.abs(curves.signed_areas()).sum()), rough


def check_output(path, overwrite=False, inputs=()):
    """
    Refuse to write ``path`` if it exists (unless ``overwrite``) or is an input.

    Raises
    ------
    ValueError
    """
    path = os.fspath(path)
    if os.path.exists(path):
        for src in inputs:
            if os.path.exists(src) and os.path.samefile(src, path) and not overwrite:
                raise ValueError(
                    f"refusing to overwrite the input {path}: choose another output or "
                    "pass --overwrite")
        if not overwrite:
            raise ValueError(f"refusing to overwrite {path}: it exists; pass --overwrite")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the output folder {folder} does not exist")


def ply_double(mesh):
    """
    Binary PLY bytes with float64 coordinates (trimesh writes float32, which moves a
    volume by about 1e-7 relative). Vertex colours, if any, are kept.
    """
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.asarray(mesh.faces, dtype="<i4")
    fields = [("xyz", "<f8", (3,))]
    props = ["property double x", "property double y", "property double z"]
    colors = None
    if getattr(mesh.visual, "kind", None) == "vertex":
        colors = np.asarray(mesh.visual.vertex_colors, dtype=np.uint8)
        fields.append(("rgba", "u1", (4,)))
        props += [f"property uchar {c}" for c in ("red", "green", "blue", "alpha")]
    vert = np.zeros(len(v), dtype=fields)
    vert["xyz"] = v
    if colors is not None:
        vert["rgba"] = colors
    face = np.zeros(len(f), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    face["n"] = 3
    face["idx"] = f
    header = "\n".join(["ply", "format binary_little_endian 1.0",
                        f"element vertex {len(v)}", *props,
                        f"element face {len(f)}", "property list uchar int vertex_indices",
                        "end_header"]) + "\n"
    return header.encode("ascii") + vert.tobytes() + face.tobytes()


def export_bytes(geom, file_type):
    """Bytes of ``geom`` in ``file_type``, keeping float64 precision where it can."""
    if isinstance(geom, trimesh.Trimesh) and file_type == "ply":
        return ply_double(geom)
    if isinstance(geom, trimesh.Trimesh) and file_type in ("obj", "off"):
        return geom.export(file_type=file_type, digits=17)
    return geom.export(file_type=file_type)


def write_atomic(geom, path, file_type=None):
    """
    Export ``geom`` to ``path`` through a temporary file and a rename.

    An interrupted write leaves no partial file at ``path``. PLY is written with
    float64 coordinates and OBJ/OFF with 17 digits, so a conserved volume survives
    the round trip through the file; STL and GLB store float32 by definition.
    """
    path = os.fspath(path)
    file_type = file_type or _extension(path).lstrip(".")
    data = export_bytes(geom, file_type)
    if isinstance(data, str):
        data = data.encode("utf-8")
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.basename(path), dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
