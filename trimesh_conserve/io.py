"""
Loading and writing geometry files: meshes (any format trimesh reads), scenes and
2-D drawings in; float64 PLY, 17-digit OBJ / OFF and every other format out, with
what each format cannot keep, written atomically (:mod:`trimesh_conserve.atomic`).
"""

import os
import re

import numpy as np
import trimesh
from trimesh.path import Path2D, Path3D

from .adapters import weld_digits
from .atomic import check_output, file_extension as _extension, write_bytes_atomic

__all__ = ["PATH_EXTENSIONS", "MESH_EXTENSIONS", "SCENE_EXTENSIONS", "OUTPUTS", "FLOAT32",
           "load_geometry", "write_atomic", "check_output_type", "format_losses",
           "ply_double", "export_files", "geometry_kind"]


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


def geometry_kind(geom):
    """``"scene"``, ``"surface"`` or ``"curve"`` for a loaded geometry."""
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


def write_atomic(geom, path, overwrite=True):
    """
    Export ``geom`` to ``path`` (and an OBJ's material and textures beside it)
    through temporary files and renames; an existing file (``path`` or a companion)
    is replaced only with ``overwrite``.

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
    for name in files:  # companion files and the file itself
        check_output(name, overwrite=overwrite)
    for name, data in files.items():
        write_bytes_atomic(data, name)
    return list(files)
