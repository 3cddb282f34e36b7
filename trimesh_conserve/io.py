"""
Loading, measuring and safely writing geometry for the command line and batches.

Outputs are written to a temporary file in the destination folder and renamed into
place, so an interrupted run never leaves a partial file; nothing is overwritten
unless asked for. Temporary files are named ``.<name>.<random>.<pid>.tc-partial``:
no loader picks them up, and :func:`remove_stale_partials` deletes those whose
process has died.
"""

import os
import re
import tempfile

import numpy as np
import trimesh

from . import checks

__all__ = ["PATH_EXTENSIONS", "MESH_EXTENSIONS", "SCENE_EXTENSIONS", "load_geometry",
           "describe", "measure", "write_atomic", "write_bytes_atomic", "check_output",
           "check_output_type", "check_writable", "format_losses", "ply_double",
           "remove_stale_partials"]

#: file types loaded as 2-D drawings (Path2D)
PATH_EXTENSIONS = (".dxf", ".svg")
#: file types that hold a scene (named nodes with transforms), kept as one
SCENE_EXTENSIONS = (".glb", ".gltf", ".3mf", ".dae")
#: file types read as meshes (and picked up when a folder is given)
MESH_EXTENSIONS = (".stl", ".ply", ".obj", ".off") + SCENE_EXTENSIONS
#: what each kind can be written as
OUTPUTS = {
    "surface": (".ply", ".obj", ".off", ".stl", ".glb", ".3mf"),
    "scene": (".glb", ".3mf"),
    "curve": (".dxf", ".svg"),
}
#: formats that store coordinates as float32
FLOAT32 = (".stl", ".glb", ".gltf", ".3mf")
_PARTIAL = ".tc-partial"


def _extension(path):
    return os.path.splitext(str(path))[1].lower()


def _kind(geom):
    if isinstance(geom, trimesh.Scene):
        return "scene"
    return "surface" if isinstance(geom, trimesh.Trimesh) else "curve"


def check_output_type(path, kind=None):
    """
    Refuse an output file type that cannot hold ``kind`` ("surface", "scene",
    "curve"; any of them when None), before any work is done.

    Raises
    ------
    ValueError
    """
    ext = _extension(path)
    kinds = [kind] if kind else list(OUTPUTS)
    if not ext:
        raise ValueError(
            f"the output {path} has no extension: name the format, e.g. .ply (float64, "
            "keeps the volume exactly) for a mesh or .dxf for a drawing")
    if not any(ext in OUTPUTS[k] for k in kinds):
        allowed = sorted(set(e for k in kinds for e in OUTPUTS[k]))
        what = {"surface": "a mesh", "scene": "a scene of several meshes",
                "curve": "a 2-D drawing"}
        raise ValueError(
            f"cannot write {what.get(kind, 'the result')} as {ext} ({path}): use one of "
            + ", ".join(allowed))


def _merge(mesh):
    """trimesh's ``merge_vertices`` at a tolerance relative to the mesh's size."""
    from .adapters import weld_digits

    v = mesh.vertices
    if len(v) == 0:
        return mesh
    digits = weld_digits(v)
    if np.abs(v).max() * 10.0 ** digits < 2.0 ** 62:
        mesh.merge_vertices(digits_vertex=digits)
        return mesh
    # far from the origin: round about the centroid, or int64 overflows and every
    # vertex merges into one
    c = v.mean(axis=0)
    mesh.apply_translation(-c)
    mesh.merge_vertices(digits_vertex=digits)
    mesh.apply_translation(c)
    return mesh


def _check_stl(path):
    """A binary STL's size must match the triangle count in its header."""
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(84)
    if len(head) < 84:
        if not head.lstrip().startswith(b"solid"):
            raise ValueError(f"cannot read {path}: the file is corrupt or truncated "
                             f"({size} bytes, shorter than an STL header)")
        return
    count = int(np.frombuffer(head[80:84], dtype="<u4")[0])
    if size == 84 + 50 * count:
        return  # binary, complete
    if head.lstrip().startswith(b"solid"):
        return  # ASCII STL (trimesh reads it, or says what is wrong)
    raise ValueError(
        f"cannot read {path}: the file is corrupt or truncated (its header promises "
        f"{count} triangles, {84 + 50 * count} bytes; it has {size})")


def load_geometry(path, weld=True):
    """
    Load a mesh (any format trimesh reads), a scene (GLB, glTF, 3MF, DAE) or a 2-D
    drawing (DXF, SVG).

    Meshes are loaded as trimesh does, except that coincident vertices are merged
    at 1e-8 of the mesh's size (not at an absolute 1e-8) and PLY files keep their
    vertices as they are, so that their extra vertex properties stay aligned.
    ``weld=False`` merges nothing.

    Returns
    -------
    geometry : trimesh.Trimesh, trimesh.Scene or trimesh.path.Path2D

    Raises
    ------
    ValueError
      If the file is missing, unreadable, or holds no triangles / no 2-D curves.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    if ext == ".stl":
        _check_stl(path)
    try:
        if ext in PATH_EXTENSIONS:
            geom = trimesh.load(path)
        elif ext in SCENE_EXTENSIONS:
            geom = trimesh.load(path, process=False)
        else:
            geom = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:
        raise ValueError(
            f"cannot read {path}: the file is corrupt, truncated or not a {ext or 'known'} "
            f"file ({type(exc).__name__}: {exc})") from exc
    from trimesh.path import Path2D, Path3D

    if isinstance(geom, Path3D):
        try:
            geom, _ = geom.to_2D()
        except Exception as exc:
            raise ValueError(f"{path} holds 3-D curves that are not planar: {exc}") from exc
    if isinstance(geom, trimesh.Scene):
        meshes = {k: g for k, g in geom.geometry.items() if isinstance(g, trimesh.Trimesh)}
        if not meshes or not any(len(g.faces) for g in meshes.values()):
            raise ValueError(f"{path} holds no triangles")
        if len(meshes) != len(geom.geometry):
            raise ValueError(f"{path} mixes meshes with other geometry (curves, points): "
                             "export the meshes alone")
        if weld:
            for g in meshes.values():
                _merge(g)
        return geom
    if isinstance(geom, trimesh.Trimesh):
        if len(geom.faces) == 0:
            hint = (" (is it truncated or corrupt?)" if os.path.getsize(path) > 0
                    else ": the file is empty")
            raise ValueError(f"{path} holds no triangles{hint}")
        if weld and ext != ".ply":
            _merge(geom)
        return geom
    if isinstance(geom, Path2D):
        if len(geom.entities) == 0:
            raise ValueError(f"{path} holds no curves")
        return geom
    raise ValueError(f"{path} holds a {type(geom).__name__}, not a mesh or a 2-D drawing")


def describe(geom):
    """What a user needs to know before smoothing: a dict of plain values."""
    from .registry import CONSERVING_METHODS, CURVE_METHODS, SURFACE_METHODS

    if isinstance(geom, trimesh.Scene):
        parts = {name: describe(g) for name, g in geom.geometry.items()}
        return {
            "kind": "scene",
            "meshes": len(parts),
            "names": list(parts),
            "vertices": sum(p["vertices"] for p in parts.values()),
            "faces": sum(p["faces"] for p in parts.values()),
            "nodes": len(geom.graph.nodes_geometry),
            "methods": list(SURFACE_METHODS),
            "conserving_methods": [m for m in SURFACE_METHODS if m in CONSERVING_METHODS],
            "note": "every mesh of the scene is smoothed on its own and written back "
                    "into the scene (nodes, names and transforms kept)",
        }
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


def _parts(geom):
    """World-space meshes of a scene (or the mesh itself)."""
    if isinstance(geom, trimesh.Scene):
        return list(geom.dump())
    return [geom]


def _closed(mesh):
    """Closed once coincident vertices (UV seams) are welded, as the smoothers see it."""
    from .adapters import weld_groups

    if len(mesh.faces) == 0:
        return False
    inverse = np.asarray(weld_groups(mesh.vertices)[1])
    f = inverse[np.asarray(mesh.faces)]
    edges = np.sort(np.concatenate((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]])), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def crossing_loops(curves, points=None):
    """Indices of closed loops that cross or touch themselves (shapely's is_simple)."""
    import shapely

    P = curves.points if points is None else points
    closed = np.flatnonzero(curves.closed)
    if len(closed) == 0:
        return np.zeros(0, dtype=np.int64)
    sizes = curves.sizes[closed]
    idx = np.concatenate([np.arange(curves.offsets[c], curves.offsets[c + 1]) for c in closed])
    rings = shapely.linearrings(P[idx], indices=np.repeat(np.arange(len(closed)), sizes))
    return closed[~shapely.is_simple(rings)]


def measure(geom, like=None):
    """
    The conserved quantity and the roughness of a geometry.

    * a closed mesh: ``"volume"``, trimesh's ``Trimesh.volume``;
    * an open mesh (boundary fixed by the smoothers): ``"cone volume"``, the signed
      volume of the cones from a fixed ``apex`` (the centroid of the input's
      vertices) over the triangles, which the conserving methods keep.
      trimesh's own volume is given as ``trimesh_volume``: for an open surface it
      is taken about the centroid of the current triangles, which moves, so it is
      not conserved;
    * a scene: the same over its meshes in world coordinates;
    * a drawing: ``"area"`` (``Path2D.area``); ``"chord area"`` for open curves
      only; ``"signed area"`` (the sum of the loops' shoelace areas, which the
      smoothers keep) when a loop crosses itself, since its enclosed area is then
      not defined.

    Parameters
    ----------
    like : dict, optional
      The measure of the input: the same quantity and apex are used.

    Returns
    -------
    measure : dict
      ``quantity``, ``value``, ``roughness`` and, where they apply, ``apex``,
      ``trimesh_volume``, ``note``.
    """
    if isinstance(geom, (trimesh.Trimesh, trimesh.Scene)):
        parts = _parts(geom)
        rough = float(np.mean([checks.roughness(m) for m in parts]))
        closed = all(_closed(m) for m in parts)
        quantity = like["quantity"] if like else ("volume" if closed else "cone volume")
        out = {"quantity": quantity, "roughness": rough}
        total = float(sum(m.volume for m in parts))
        if quantity == "volume":
            out["value"] = total
            return out
        apex = (np.asarray(like["apex"]) if like else
                np.concatenate([m.vertices for m in parts]).mean(axis=0))
        # not trimesh's volume: for an open surface it is taken about the centroid of
        # the current triangles, an apex that moves with the vertices
        value = float(sum(checks.signed_volume(m.vertices, m.faces, apex) for m in parts))
        out.update({"value": value, "apex": [float(a) for a in apex],
                    "trimesh_volume": total,
                    "quantity_note": "open surface: the signed cone volume from `apex` is "
                                     "conserved; trimesh_volume is not"})
        return out
    from .adapters import PathAdapter

    curves = PathAdapter(geom).curves
    angles = [checks.turning_angles(curves.points[a:b], closed=bool(c))
              for a, b, c in zip(curves.offsets[:-1], curves.offsets[1:], curves.closed)]
    a = np.concatenate(angles) if angles else np.zeros(1)
    rough = float(np.degrees(a.mean())) if len(a) else 0.0
    out = {"roughness": rough}
    crossing = crossing_loops(curves)
    if like is not None:
        quantity = like["quantity"]
    elif len(crossing):
        quantity = "signed area"
    elif curves.closed.any():
        quantity = "area"
    else:
        quantity = "chord area"
    out["quantity"] = quantity
    if quantity == "signed area":
        out["value"] = float(curves.signed_areas()[curves.closed].sum())
    elif quantity == "area":
        out["value"] = float(geom.area)
    else:  # open curves only: the area between every curve and its chord
        out["value"] = float(np.abs(curves.signed_areas()).sum())
    if len(crossing):
        out["note"] = (f"loop {int(crossing[0])} crosses itself ({len(crossing)} such "
                       "loops): its enclosed area is not defined; the signed (shoelace) "
                       "area is what the smoothers keep")
    return out


def check_output(path, overwrite=False, inputs=()):
    """
    Refuse to write ``path`` if it exists (unless ``overwrite``) or is an input, or
    if its folder is missing or not writable.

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
        if os.path.isdir(path):
            raise ValueError(f"the output {path} is a folder: give a file name")
        if not overwrite:
            raise ValueError(f"refusing to overwrite {path}: it exists; pass --overwrite")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the output folder {folder} does not exist")
    check_writable(folder)


def check_writable(folder, what="the output folder"):
    """
    Refuse a folder where no file can be created: try it (permissions alone do not
    tell, e.g. for root on a read-only filesystem).

    Raises
    ------
    ValueError
    """
    try:
        fd, probe = tempfile.mkstemp(prefix=".", suffix=f".{os.getpid()}{_PARTIAL}",
                                     dir=folder)
    except OSError as exc:
        raise ValueError(f"{what} {folder} is not writable: {exc.strerror or exc}") from exc
    os.close(fd)
    os.unlink(probe)


# ---------------------------------------------------------------- what a file keeps

def _ply_raw(mesh):
    """The input PLY's extra vertex and face properties that still line up, or {}."""
    raw = (mesh.metadata or {}).get("_ply_raw") if isinstance(mesh, trimesh.Trimesh) else None
    out = {"vertex": {}, "face": {}}
    if not raw:
        return out
    for element, n, skip in (("vertex", len(mesh.vertices), ("x", "y", "z")),
                             ("face", len(mesh.faces), ("vertex_indices", "vertex_index"))):
        el = raw.get(element)
        if not el or el.get("length") != n:
            continue
        data = el["data"]
        names = data.dtype.names if isinstance(data, np.ndarray) else list(data)
        for name in names:
            if name in skip:
                continue
            arr = np.asarray(data[name])
            if arr.ndim == 1 and arr.dtype.kind in "iuf" and len(arr) == n:
                out[element][name] = arr
    return out


def _has_uv(mesh):
    return (getattr(mesh.visual, "kind", None) == "texture"
            and getattr(mesh.visual, "uv", None) is not None and len(mesh.visual.uv))


def format_losses(geom, path):
    """
    What writing ``geom`` as ``path``'s type cannot keep: a list of sentences
    (empty when it keeps everything).
    """
    ext = _extension(path)
    lost = []
    if isinstance(geom, trimesh.Scene):
        return lost  # written as a scene (glb, 3mf): nodes, names and visuals kept
    if not isinstance(geom, trimesh.Trimesh):
        return lost
    kind = getattr(geom.visual, "kind", None)
    raw = _ply_raw(geom)
    extra = sorted(set(raw["vertex"]) | set(raw["face"]))
    if ext == ".stl":
        if kind == "vertex":
            lost.append("vertex colours (STL has none)")
        elif kind == "face":
            lost.append("face colours (STL has none)")
        elif kind == "texture":
            lost.append("UVs and texture (STL has none)")
    if ext == ".off" and kind in ("face", "texture"):
        lost.append("face colours, UVs and textures (written OFF has vertex colours at most)")
    if ext in (".obj", ".glb", ".off", ".stl", ".3mf") and extra:
        lost.append(f"PLY properties {', '.join(extra)} (only PLY keeps them)")
    if ext == ".obj" and kind == "face":
        lost.append("face colours (OBJ has vertex colours and materials only)")
    return lost


_PLY_TYPES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double", "i8": "int64", "u8": "uint64"}


def ply_double(mesh):
    """
    Binary PLY bytes with float64 coordinates (trimesh writes float32, which moves a
    volume by about 1e-7 relative).

    Kept: vertex and face colours, UVs (``s``, ``t``), and every other numeric
    vertex or face property of an input PLY (as read by trimesh); vertex normals,
    if the input had them, are those of the new positions.
    """
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.asarray(mesh.faces, dtype="<i4")
    raw = _ply_raw(mesh)
    vcols = [("x", v[:, 0]), ("y", v[:, 1]), ("z", v[:, 2])]
    fcols = []
    kind = getattr(mesh.visual, "kind", None)
    if kind == "vertex":
        c = np.asarray(mesh.visual.vertex_colors, dtype=np.uint8)
        vcols += [(n, c[:, i]) for i, n in enumerate(("red", "green", "blue", "alpha"))]
    elif kind == "face":
        c = np.asarray(mesh.visual.face_colors, dtype=np.uint8)
        fcols += [(n, c[:, i]) for i, n in enumerate(("red", "green", "blue", "alpha"))]
    if _has_uv(mesh):
        uv = np.asarray(mesh.visual.uv, dtype=np.float64)
        vcols += [("s", uv[:, 0]), ("t", uv[:, 1])]
    have = {n for n, _ in vcols}
    if {"nx", "ny", "nz"} <= set(raw["vertex"]):
        n = np.asarray(mesh.vertex_normals)
        raw["vertex"].update(nx=n[:, 0].astype(raw["vertex"]["nx"].dtype),
                             ny=n[:, 1].astype(raw["vertex"]["ny"].dtype),
                             nz=n[:, 2].astype(raw["vertex"]["nz"].dtype))
    if _has_uv(mesh):  # written as s, t above, whatever the input called them
        have |= {"u", "v", "s", "t", "texture_u", "texture_v"}
    vcols += [(n, a) for n, a in raw["vertex"].items() if n not in have]
    have_f = {n for n, _ in fcols}
    fcols += [(n, a) for n, a in raw["face"].items() if n not in have_f]

    def table(cols, count, lead=()):
        dtype = list(lead) + [(n, np.asarray(a).dtype.newbyteorder("<")) for n, a in cols]
        out = np.zeros(count, dtype=dtype)
        for n, a in cols:
            out[n] = a
        props = [f"property {_PLY_TYPES[np.dtype(d[1]).str[1:]]} {d[0]}" for d in dtype
                 if d[0] not in ("n", "idx")]
        return out, props

    vert, vprops = table(vcols, len(v))
    face, fprops = table(fcols, len(f), lead=[("n", "u1"), ("idx", "<i4", (3,))])
    face["n"] = 3
    face["idx"] = f
    header = "\n".join(["ply", "format binary_little_endian 1.0",
                        f"element vertex {len(v)}", *vprops,
                        f"element face {len(f)}", "property list uchar int vertex_indices",
                        *fprops, "end_header"]) + "\n"
    return header.encode("ascii") + vert.tobytes() + face.tobytes()


def export_files(geom, path):
    """
    The bytes to write for ``geom`` at ``path``: ``{path: bytes}``, the main file
    last. An OBJ comes with its material file and textures, named after it.
    """
    path = os.fspath(path)
    ext = _extension(path)
    file_type = ext.lstrip(".")
    if isinstance(geom, trimesh.Scene):
        return {path: geom.export(file_type=file_type)}
    if isinstance(geom, trimesh.Trimesh):
        if file_type == "ply":
            return {path: ply_double(geom)}
        if file_type == "obj":
            folder, base = os.path.split(path)
            stem = os.path.splitext(base)[0]
            text, files = trimesh.exchange.obj.export_obj(
                geom, return_texture=True, mtl_name=f"{stem}.mtl", digits=17)
            out = {}
            renames = {n: f"{stem}_{n}" for n in files if n != f"{stem}.mtl"}
            for name, data in files.items():
                if name == f"{stem}.mtl":
                    for old, new in renames.items():
                        data = re.sub(rb"(\s)" + re.escape(old.encode()) + rb"(\s|$)",
                                      rb"\g<1>" + new.encode() + rb"\g<2>", data)
                    out[os.path.join(folder, name)] = data
                else:
                    out[os.path.join(folder, renames[name])] = data
            out[path] = text
            return out
        if file_type == "off":
            return {path: geom.export(file_type="off", digits=17)}
    return {path: geom.export(file_type=file_type)}


def _file_mode(path):
    """The mode a plain ``open(path, "w")`` would leave: the file's own, or 666 - umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_bytes_atomic(data, path):
    """Write ``data`` to ``path`` through a temporary file in its folder and a rename."""
    path = os.fspath(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    folder, base = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".{os.getpid()}{_PARTIAL}",
                               dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_atomic(geom, path, overwrite=True):
    """
    Export ``geom`` to ``path`` (and an OBJ's material and textures beside it)
    through temporary files and renames.

    An interrupted write leaves no partial file at ``path``; companion files are
    written first, so an existing ``path`` is complete. PLY is written with float64
    coordinates and OBJ/OFF with 17 digits, so a conserved volume survives the round
    trip through the file; STL, GLB and 3MF store float32 by definition.

    Returns
    -------
    written : list of str
      Every file written, ``path`` last.
    """
    files = export_files(geom, path)
    for extra in files:
        if extra != os.fspath(path):
            check_output(extra, overwrite=overwrite)
    for name, data in files.items():
        write_bytes_atomic(data, name)
    return list(files)


def remove_stale_partials(folder):
    """
    Delete this package's temporary files in ``folder`` whose writing process is
    gone (killed mid-write). Returns the paths removed.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(".") and name.endswith(_PARTIAL)):
            continue
        pid = name[: -len(_PARTIAL)].rsplit(".", 1)[-1]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # still running
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # another user's live process
        try:
            os.unlink(os.path.join(folder, name))
            removed.append(os.path.join(folder, name))
        except OSError:
            pass
    return removed
