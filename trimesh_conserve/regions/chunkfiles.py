"""
The files of a chunked run (:func:`trimesh_conserve.smooth_labels`): one binary PLY
per chunk (double coordinates, an ``int64 gid`` vertex property, ``front`` /
``back`` face properties; trimesh and ParaView read it) and ``manifest.json``; the
stitched mesh, per-region meshes and every region's volume read from them, one
file at a time where they can be.

A chunk file's size is checked when it is read, so that a truncated file is found.
"""

import json
import os

import numpy as np
import trimesh

from ..atomic import write_bytes_atomic

__all__ = ["MANIFEST", "write_chunk", "read_chunk", "load_chunked", "chunked_volumes",
           "partial_volumes", "is_chunk_folder", "run_outside"]

#: the file that describes a folder of chunks
MANIFEST = "manifest.json"


def is_chunk_folder(path):
    """A folder written by a chunked run (it has a manifest)."""
    return os.path.isdir(path) and os.path.isfile(os.path.join(path, MANIFEST))


def _ply_header(n_vertices, n_faces, comment):
    return ("\n".join([
        "ply", "format binary_little_endian 1.0", f"comment {comment}",
        f"element vertex {n_vertices}", "property double x", "property double y",
        "property double z", "property int64 gid", f"element face {n_faces}",
        "property list uchar int vertex_indices", "property int64 front",
        "property int64 back", "end_header"]) + "\n").encode("ascii")


_VERTEX = np.dtype([("x", "<f8", (3,)), ("gid", "<i8")])
_FACE = np.dtype([("n", "u1"), ("idx", "<i4", (3,)), ("front", "<i8"), ("back", "<i8")])


def write_chunk(path, vertices, gid, faces, regions, comment="chunk"):
    """Write a chunk file atomically (binary PLY with global ids and regions)."""
    v = np.zeros(len(vertices), dtype=_VERTEX)
    v["x"], v["gid"] = vertices, gid
    f = np.zeros(len(faces), dtype=_FACE)
    f["n"], f["idx"] = 3, faces
    f["front"], f["back"] = regions[:, 0], regions[:, 1]
    data = _ply_header(len(v), len(f), comment) + v.tobytes() + f.tobytes()
    write_bytes_atomic(data, path)


def read_chunk(path):
    """
    A chunk file back: ``(vertices, gid, faces, regions)``.

    Raises
    ------
    ValueError
      When the file is missing, is not a chunk file, or is truncated or too long.
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise ValueError(f"cannot read the chunk file {path}: {exc}") from exc
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path} is not a chunk file (no PLY header)")
    head = data[:end].decode("ascii", "replace").split("\n")
    counts = {w[1]: int(w[2]) for w in (line.split() for line in head)
              if len(w) == 3 and w[0] == "element"}
    if "property int64 gid" not in head or set(counts) != {"vertex", "face"}:
        raise ValueError(f"{path} is not a chunk file (no gid, front and back)")
    body = end + len(b"end_header\n")
    want = counts["vertex"] * _VERTEX.itemsize + counts["face"] * _FACE.itemsize
    if len(data) - body != want:
        raise ValueError(f"{path} is truncated or damaged: {len(data) - body} bytes of data, "
                         f"{want} expected")
    v = np.frombuffer(data, dtype=_VERTEX, count=counts["vertex"], offset=body)
    f = np.frombuffer(data, dtype=_FACE, count=counts["face"],
                      offset=body + counts["vertex"] * _VERTEX.itemsize)
    faces = f["idx"].astype(np.int64)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(v)):
        raise ValueError(f"{path} is damaged: a face names a vertex it does not have")
    return (v["x"].copy(), v["gid"].copy(), faces,
            np.column_stack([f["front"], f["back"]]).astype(np.int64))


def _chunk_files(folder):
    folder = os.fspath(folder)
    path = os.path.join(folder, MANIFEST)
    if not os.path.isfile(path):
        raise ValueError(f"{folder} is not a folder of chunks: it has no {MANIFEST} (an "
                         "unfinished job: run it again with resume)")
    with open(path) as fh:
        manifest = json.load(fh)
    return manifest, [os.path.join(folder, c["file"]) for c in manifest["files"]]


def load_chunked(folder, labels=None):
    """
    A folder of chunks stitched into one mesh with regions: vertices merged by
    their global ids (exact: every chunk wrote the same coordinates for a shared
    vertex).

    Parameters
    ----------
    labels : sequence of int, optional
      Only the faces of these regions (the others are dropped as each file is read).

    Returns
    -------
    mesh : trimesh.Trimesh
    regions : (F, 2) int64
    """
    _, files = _chunk_files(folder)
    parts = []
    for path in files:
        v, g, f, r = read_chunk(path)
        if labels is not None:
            keep = np.isin(r, np.asarray(list(labels), dtype=np.int64)).any(axis=1)
            f, r = f[keep], r[keep]
            used, inverse = np.unique(f, return_inverse=True)
            v, g, f = v[used], g[used], inverse.reshape(-1, 3)
        parts.append((v, g, f, r))
    if not parts:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64),
                               process=False), np.zeros((0, 2), np.int64)
    gid = np.concatenate([p[1] for p in parts])
    verts = np.concatenate([p[0] for p in parts])
    offsets = np.cumsum([0] + [len(p[1]) for p in parts])[:-1]
    faces = np.concatenate([p[2] + o for p, o in zip(parts, offsets)])
    regions = np.concatenate([p[3] for p in parts])
    uniq, first, inverse = np.unique(gid, return_index=True, return_inverse=True)
    mesh = trimesh.Trimesh(verts[first], inverse.reshape(-1)[faces], process=False)
    return mesh, regions


def partial_volumes(vertices, faces, regions, centre):
    """``(labels, 6 x volume)`` of the faces of one chunk, cones from ``centre``."""
    p, q, r = (vertices[faces[:, c]] - centre for c in range(3))
    cone6 = np.einsum("ij,ij->i", p, np.cross(q - p, r - p))
    labels, inverse = np.unique(regions, return_inverse=True)
    inverse = inverse.reshape(regions.shape)
    vol = (np.bincount(inverse[:, 1], weights=cone6, minlength=len(labels))
           - np.bincount(inverse[:, 0], weights=cone6, minlength=len(labels)))
    return labels, vol


def run_outside(folder):
    """The ``outside`` label a chunked run used (its manifest)."""
    return int(_chunk_files(folder)[0]["outside"])


def chunked_volumes(folder, outside=None):
    """
    Every region's volume from a folder of chunks, one file at a time (the whole
    mesh is never loaded): the sigma-sum over each chunk's faces, cones from the
    grid's centre, added over the chunks. ``outside`` defaults to the run's.
    """
    manifest, files = _chunk_files(folder)
    outside = int(manifest["outside"]) if outside is None else outside
    grid = np.asarray(manifest["shape"], dtype=np.float64)
    centre = (np.asarray(manifest["origin"], dtype=np.float64)
              + 0.5 * grid * np.asarray(manifest["spacing"], dtype=np.float64))
    total = {}
    for path in files:
        v, _, f, r = read_chunk(path)
        if not len(f):
            continue
        labels, vol = partial_volumes(v, f, r, centre)
        for k, x in zip(labels.tolist(), vol.tolist()):
            total[k] = total.get(k, 0.0) + x
    return {k: total[k] / 6.0 for k in sorted(total) if k != outside}
