"""
Labelled volumes (a label per voxel: Potts grain growth, CT/MRI segmentations) and
the interface meshes between their labels.

The data model is that of multi-region interface meshes: one ``trimesh.Trimesh``
holding every interface face once, and ``regions``, an (F, 2) int array with
``regions[f] = (front, back)``: the face's normal points into ``front`` and out of
``back``. Everything outside the grid is one more label, ``outside``; the grid's outer
faces are ``(outside, label)``, so every real region is closed. The sign of face f
for region R is sigma(f, R) = +1 if R is its back, -1 if R is its front, and the
volume of R is ``V_R = 1/6 sum_f sigma(f, R) det(p_f, q_f, r_f)``.

Where a region touches itself only along a voxel edge or at a corner (checkerboard
configurations), the mesh is non-manifold there; the labels are never changed, since
that would change the volumes.
"""

import os

import numpy as np
import trimesh

__all__ = ["interfaces_from_labels", "region_volumes", "region_meshes", "check_labels",
           "check_regions", "label_counts", "junctions", "load_labels", "save_regions",
           "load_regions", "LABEL_EXTENSIONS"]

#: file types read as label images
LABEL_EXTENSIONS = (".npy", ".npz", ".tif", ".tiff", ".nii", ".nii.gz", ".nrrd", ".nhdr",
                    ".vti")


def _check_spacing(spacing, name="spacing"):
    try:
        s = np.asarray(spacing, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be three positive numbers, got {spacing!r}") from None
    if s.shape != (3,) or not np.all(np.isfinite(s)) or not np.all(s > 0):
        raise ValueError(f"`{name}` must be three positive finite numbers (the voxel size "
                         f"along each axis), got {spacing!r}")
    return s


def _check_origin(origin):
    try:
        o = np.asarray(origin, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`origin` must be three numbers, got {origin!r}") from None
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise ValueError(f"`origin` must be three finite numbers, got {origin!r}")
    return o


def check_labels(labels, outside=-1):
    """
    A label volume as a 3-D int64 array, checked.

    Raises
    ------
    ValueError
      For labels that are not 3-D, not integer or bool, empty, or that use the
      ``outside`` label.
    """
    a = np.asarray(labels)
    if a.dtype == bool:
        a = a.astype(np.int64)
    elif not np.issubdtype(a.dtype, np.integer):
        raise ValueError(
            f"labels must be integer or bool, got dtype {a.dtype}: round or cast a label "
            "image first (`labels.astype(int)`); a float image is not a labelling")
    if a.ndim != 3:
        raise ValueError(f"labels must be a 3-D array (one label per voxel), got shape "
                         f"{a.shape}; a 2-D image: `labels[:, :, None]`")
    if a.size == 0:
        raise ValueError("labels are empty: there is nothing to mesh")
    if not isinstance(outside, (int, np.integer)) or isinstance(outside, bool):
        raise ValueError(f"`outside` must be an integer label, got {outside!r}")
    if np.issubdtype(a.dtype, np.unsignedinteger) and a.max(initial=0) > np.iinfo(np.int64).max:
        raise ValueError("labels do not fit in int64")
    a = a.astype(np.int64, copy=False)
    if (a == outside).any():
        raise ValueError(
            f"the label {outside} (`outside`, what lies beyond the grid) is used inside the "
            f"volume ({int((a == outside).sum())} voxels): pass another `outside` (e.g. "
            f"{int(min(a.min(), 0)) - 1}) or relabel those voxels")
    return a


def interfaces_from_labels(labels, spacing=(1, 1, 1), origin=(0, 0, 0), outside=-1):
    """
    The interfaces between the labels of a voxel volume, as one mesh with regions.

    Every voxel face between two different labels becomes two triangles, and so does
    every face on the grid's outer box (between ``outside`` and a label). Vertices are
    the used corners of the grid, in world coordinates: voxel ``(i, j, k)`` spans
    ``origin + [i, i+1] x [j, j+1] x [k, k+1] * spacing``.

    Parameters
    ----------
    labels : (nx, ny, nz) int or bool
    spacing : (3,) float
      Voxel size along each axis.
    origin : (3,) float
      The corner of voxel (0, 0, 0).
    outside : int
      The label of everything beyond the grid; must not occur in ``labels``.

    Returns
    -------
    mesh : trimesh.Trimesh
      ``process=False``; non-manifold where three or more regions meet, and where a
      region touches itself across a voxel edge or corner.
    regions : (F, 2) int64
      ``(front, back)`` of every face: its normal points into ``front``.

    Notes
    -----
    Every region's staircase volume (:func:`region_volumes`) equals its voxel count
    times the voxel volume to round-off.
    """
    lab = check_labels(labels, outside)
    spacing = _check_spacing(spacing)
    origin = _check_origin(origin)
    small = (np.iinfo(np.int32).min < min(lab.min(), outside)
             and max(lab.max(), outside) < np.iinfo(np.int32).max)
    p = np.pad(lab.astype(np.int32 if small else np.int64), 1, constant_values=outside)
    flat_p = p.reshape(-1)
    corner_shape = tuple(int(x) + 1 for x in lab.shape)
    cstride = np.array([corner_shape[1] * corner_shape[2], corner_shape[2], 1])
    pstride = np.array([p.shape[1] * p.shape[2], p.shape[2], 1])
    keys, fronts, backs = [], [], []
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis] = slice(0, -1)
        hi[axis] = slice(1, None)
        diff = p[tuple(lo)] != p[tuple(hi)]
        i, j, k = np.unravel_index(np.flatnonzero(diff), diff.shape)  # lower voxel
        del diff
        lower = i * pstride[0] + j * pstride[1] + k * pstride[2]
        backs.append(flat_p[lower])                     # the normal leaves the lower voxel
        fronts.append(flat_p[lower + pstride[axis]])    # and enters the upper one
        del lower
        # the face lies in the plane between padded voxels i and i + 1 along `axis`:
        # corner index i there, and j - 1, k - 1 (padded to grid) along the others
        c = [i - 1, j - 1, k - 1]
        c[axis] = c[axis] + 1
        base = c[0] * cstride[0] + c[1] * cstride[1] + c[2] * cstride[2]
        del i, j, k, c
        du, dv = cstride[(axis + 1) % 3], cstride[(axis + 2) % 3]
        # (base, base+u, base+u+v, base+v) turns about +axis
        keys.append(np.stack((base, base + du, base + du + dv, base + dv), axis=1))
        del base
    key = np.concatenate(keys)                           # (q, 4) corner keys
    del keys
    front = np.concatenate(fronts).astype(np.int64)
    back = np.concatenate(backs).astype(np.int64)
    used = np.zeros(int(np.prod(corner_shape)), dtype=bool)
    used[key.reshape(-1)] = True
    cells = np.flatnonzero(used)
    compact = np.zeros(len(used), dtype=np.int32 if len(cells) < 2 ** 31 else np.int64)
    compact[cells] = np.arange(len(cells), dtype=compact.dtype)
    del used
    ids = compact[key]
    del key, compact
    faces = np.zeros((2 * len(ids), 3), np.int64)
    faces[0::2] = ids[:, [0, 1, 2]]
    faces[1::2] = ids[:, [0, 2, 3]]
    del ids
    grid = np.column_stack(np.unravel_index(cells, corner_shape)).astype(np.float64)
    vertices = origin + grid * spacing
    regions = np.repeat(np.column_stack((front, back)), 2, axis=0)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return mesh, regions


def unique_rows(rows, return_inverse=False, return_counts=False):
    """
    ``np.unique(rows, axis=0)`` for integer rows, through one int64 key per row (much
    faster than numpy's sort of row views); falls back to it when the key would
    overflow.
    """
    rows = np.asarray(rows, dtype=np.int64)
    lo = rows.min(axis=0) if len(rows) else np.zeros(rows.shape[1], np.int64)
    span = (rows.max(axis=0) - lo + 1) if len(rows) else np.ones(rows.shape[1], np.int64)
    if float(np.prod(span.astype(np.float64))) >= 2.0 ** 62:
        out = np.unique(rows, axis=0, return_inverse=return_inverse,
                        return_counts=return_counts)
        if return_inverse:
            out = list(out)
            out[1] = np.asarray(out[1]).reshape(-1)
            out = tuple(out)
        return out
    key = np.zeros(len(rows), dtype=np.int64)
    for c in range(rows.shape[1]):
        key = key * span[c] + (rows[:, c] - lo[c])
    uniq, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True,
                                             return_counts=True)
    out = [rows[first]]
    if return_inverse:
        out.append(inverse.reshape(-1))
    if return_counts:
        out.append(counts)
    return out[0] if len(out) == 1 else tuple(out)


def check_regions(mesh, regions, closed=True):
    """
    ``regions`` as an (F, 2) int64 array for ``mesh``, checked.

    Parameters
    ----------
    closed : bool
      Also check that every region's faces close up with consistent orientation:
      each directed edge of a region's boundary is met once in each direction.

    Raises
    ------
    ValueError
      For a shape that does not match the faces, non-integer labels, a face with the
      same label on both sides, or regions whose faces do not close.
    """
    r = np.asarray(regions)
    n_faces = len(mesh.faces)
    if r.ndim != 2 or r.shape != (n_faces, 2):
        raise ValueError(f"`regions` must have shape ({n_faces}, 2), one (front, back) pair "
                         f"per face, got {r.shape}")
    if r.size and not np.issubdtype(r.dtype, np.integer):
        raise ValueError(f"`regions` must hold integer labels, got dtype {r.dtype}")
    r = r.astype(np.int64, copy=False)
    same = np.flatnonzero(r[:, 0] == r[:, 1])
    if len(same):
        raise ValueError(f"{len(same)} faces have the same region on both sides (e.g. face "
                         f"{int(same[0])}, region {int(r[same[0], 0])}): an interface face "
                         "separates two different regions")
    if closed and n_faces:
        f = np.asarray(mesh.faces, dtype=np.int64)
        a = f.reshape(-1)
        b = np.roll(f, -1, axis=1).reshape(-1)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        sign = np.where(a < b, 1, -1)
        # back: the face's own orientation, front: reversed
        label = np.concatenate((np.repeat(r[:, 1], 3), np.repeat(r[:, 0], 3)))
        s = np.concatenate((sign, -sign))
        keys = np.column_stack((label, np.tile(lo, 2), np.tile(hi, 2)))
        _, inverse = unique_rows(keys, return_inverse=True)
        total = np.bincount(inverse.reshape(-1), weights=s)
        if np.any(total != 0):
            bad = keys[np.flatnonzero(total[inverse.reshape(-1)] != 0)[0]]
            raise ValueError(
                f"the regions disagree with the faces: region {int(bad[0])} is not closed "
                f"with consistent orientation at the edge {int(bad[1])}-{int(bad[2])} (a "
                "face's front and back swapped, or faces missing)")
    return r


_CHUNK = 1 << 20


def region_volumes(mesh, regions, outside=-1):
    """
    The volume of every region, by the sigma-sum (see the module notes).

    Each region's cones are taken from its own apex (one of its vertices), which
    changes nothing for a closed region and keeps a small grain's volume exact in a
    large volume; each cone is ``p . ((q - p) x (r - p)) / 6`` with p relative to the
    apex. Faces are summed in pieces, to bound the memory.

    Returns
    -------
    volumes : dict
      ``{label: volume}`` for every label but ``outside``, in increasing order.
    """
    r = check_regions(mesh, regions, closed=False)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    labels, inverse = np.unique(r, return_inverse=True)
    inverse = inverse.reshape(r.shape)
    # apex of every region: the first vertex of one of its faces
    apex = np.zeros((len(labels), 3))
    for side in (0, 1):
        apex[inverse[:, side]] = v[f[:, 0]]
    vol = np.zeros(len(labels))
    for lo in range(0, len(f), _CHUNK):
        ff = f[lo:lo + _CHUNK]
        p, q, s = v[ff[:, 0]], v[ff[:, 1]], v[ff[:, 2]]
        area = np.cross(q - p, s - p)
        for side, sign in ((1, 1.0), (0, -1.0)):  # back: +, front: -
            lab = inverse[lo:lo + _CHUNK, side]
            cone6 = np.einsum("ij,ij->i", p - apex[lab], area)  # 6 x the cone
            vol += sign * np.bincount(lab, weights=cone6, minlength=len(labels))
    # divided once: sums of grid-exact terms stay exact (a staircase on a unit grid)
    vol /= 6.0
    return {int(k): float(x) for k, x in zip(labels, vol) if k != outside}


def region_meshes(mesh, regions, outside=-1):
    """
    Every region's closed boundary as its own mesh, normals pointing out of it.

    Returns
    -------
    meshes : dict
      ``{label: trimesh.Trimesh}``. A region that touches itself only along a voxel
      edge or at a corner has non-manifold edges there, so trimesh does not judge it
      watertight, although it is closed; every other region is watertight.
    """
    r = check_regions(mesh, regions, closed=False)
    f = np.asarray(mesh.faces, dtype=np.int64)
    # a face belongs to its back region as it is, to its front region reversed
    label = np.concatenate((r[:, 1], r[:, 0]))
    tri = np.concatenate((f, f[:, ::-1]))
    keep = label != outside
    label, tri = label[keep], tri[keep]
    order = np.argsort(label, kind="stable")
    label, tri = label[order], tri[order]
    cuts = np.flatnonzero(np.diff(label)) + 1
    starts = np.concatenate(([0], cuts))
    out = {}
    v = np.asarray(mesh.vertices)
    for lab, faces in zip(label[starts], np.split(tri, cuts)):
        used, inverse = np.unique(faces, return_inverse=True)
        out[int(lab)] = trimesh.Trimesh(v[used], inverse.reshape(-1, 3), process=False)
    return out


def label_counts(labels):
    """``{label: voxel count}`` of a label volume."""
    values, counts = np.unique(np.asarray(labels), return_counts=True)
    return {int(k): int(c) for k, c in zip(values, counts)}


def junctions(labels, outside=-1):
    """
    Where three or more labels meet in a label volume (``outside`` counted as one).

    Returns
    -------
    counts : dict
      ``triple_line_edges``: grid edges around which three or more labels meet;
      ``quadruple_points``: grid corners around which four or more labels meet.
    """
    lab = check_labels(labels, outside)
    p = np.pad(lab, 1, constant_values=outside)
    edges = 0
    for axis in range(3):
        # the 4 voxels around a grid edge along `axis`
        o = [ax for ax in range(3) if ax != axis]
        sl = []
        for d0 in (0, 1):
            for d1 in (0, 1):
                s = [slice(None)] * 3
                s[o[0]] = slice(d0, p.shape[o[0]] - 1 + d0)
                s[o[1]] = slice(d1, p.shape[o[1]] - 1 + d1)
                sl.append(p[tuple(s)])
        edges += int(np.count_nonzero(_distinct(sl) >= 3))
    corners = 0
    for x in range(p.shape[0] - 1):  # slabs bound the memory of the 8-voxel stacks
        sl = [p[x + dx, dy:p.shape[1] - 1 + dy, dz:p.shape[2] - 1 + dz]
              for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
        corners += int(np.count_nonzero(_distinct(sl) >= 4))
    return {"triple_line_edges": edges, "quadruple_points": corners}


def _distinct(arrays):
    """Number of distinct values across a list of equal-shape arrays, elementwise."""
    s = np.sort(np.stack(arrays, axis=-1), axis=-1)
    return 1 + np.count_nonzero(np.diff(s, axis=-1), axis=-1)


# ---------------------------------------------------------------- files

def _extension(path):
    name = os.fspath(path).lower()
    return ".nii.gz" if name.endswith(".nii.gz") else os.path.splitext(name)[1]


def _need(module, extra, what):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"reading {what} needs {module.split('.')[0]}: "
                         f"pip install 'trimesh-conserve[{extra}]'") from exc


def load_labels(path):
    """
    A label image from a file.

    ``.npy``; ``.npz`` (the array ``labels``, or its only array, with optional
    ``spacing`` and ``origin``); TIFF stacks (``tifffile``), NIfTI ``.nii`` /
    ``.nii.gz`` (``nibabel``; spacing and origin from the header) and NRRD
    (``pynrrd``) with the ``images`` extra; VTK ``.vti`` (``vtk``) with the ``vti``
    extra. Arrays keep the axis order of the file.

    Returns
    -------
    labels : (nx, ny, nz) array
    spacing : (3,) float or None
      The voxel size the file states, if any.
    origin : (3,) float or None

    Raises
    ------
    ValueError
      For a missing file, an unknown type, a missing optional reader (naming the
      extra to install) or an unreadable file.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    if ext not in LABEL_EXTENSIONS:
        raise ValueError(f"{path}: not a label image ({', '.join(LABEL_EXTENSIONS)})")
    spacing = origin = None
    try:
        if ext == ".npy":
            labels = np.load(path, allow_pickle=False)
        elif ext == ".npz":
            with np.load(path, allow_pickle=False) as z:
                names = list(z.files)
                key = "labels" if "labels" in names else (names[0] if len(names) == 1
                                                          else None)
                if key is None:
                    raise ValueError(f"{path} holds several arrays ({', '.join(names)}) and "
                                     "none is called `labels`")
                labels = z[key]
                spacing = z["spacing"] if "spacing" in names else None
                origin = z["origin"] if "origin" in names else None
        elif ext in (".tif", ".tiff"):
            tifffile = _need("tifffile", "images", "TIFF stacks")
            labels = tifffile.imread(path)
        elif ext in (".nii", ".nii.gz"):
            nib = _need("nibabel", "images", "NIfTI images")
            img = nib.load(path)
            labels = np.asanyarray(img.dataobj)
            spacing = np.asarray(img.header.get_zooms()[:3], dtype=np.float64)
            origin = np.asarray(img.affine[:3, 3], dtype=np.float64)
        elif ext in (".nrrd", ".nhdr"):
            nrrd = _need("nrrd", "images", "NRRD images")
            labels, header = nrrd.read(path)
            if "spacings" in header:
                spacing = np.asarray(header["spacings"], dtype=np.float64)
            elif "space directions" in header:
                d = np.asarray(header["space directions"], dtype=np.float64)
                spacing = np.linalg.norm(d, axis=1)
            if "space origin" in header:
                origin = np.asarray(header["space origin"], dtype=np.float64)
        else:  # .vti
            _need("vtkmodules.vtkIOXML", "vti", "VTK image data")
            labels, spacing, origin = _read_vti(path)
    except ValueError:
        raise
    except Exception as exc:
        raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
    return np.asarray(labels), spacing, origin


def _read_vti(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader

    reader = vtkXMLImageDataReader()
    reader.SetFileName(path)
    reader.Update()
    image = reader.GetOutput()
    dims = image.GetDimensions()
    data = image.GetCellData()
    arrays = data if data.GetNumberOfArrays() else image.GetPointData()
    if arrays.GetNumberOfArrays() == 0:
        raise ValueError(f"{path} holds no data arrays")
    values = vtk_to_numpy(arrays.GetArray(0))
    shape = [max(d - 1, 1) for d in dims] if data.GetNumberOfArrays() else list(dims)
    # VTK orders x fastest
    labels = values.reshape(shape[::-1]).transpose(2, 1, 0)
    return labels, np.asarray(image.GetSpacing()), np.asarray(image.GetOrigin())


def save_regions(mesh, regions, path):
    """
    Write a mesh with regions, losslessly.

    ``.ply``: binary, double coordinates and int32 ``front`` / ``back`` face
    properties (:func:`load_regions` reads it back). ``.vtu`` / ``.vtk``: through
    ``meshio`` (the ``fem`` extra), with ``front`` and ``back`` cell arrays, for
    ParaView and Gmsh. The file is written atomically.
    """
    from .io import write_bytes_atomic

    r = check_regions(mesh, regions, closed=False)
    path = os.fspath(path)
    ext = _extension(path)
    if ext == ".ply":
        write_bytes_atomic(_ply_bytes(mesh, r), path)
        return path
    if ext in (".vtu", ".vtk"):
        meshio = _need("meshio", "fem", "and writing .vtu/.vtk files")
        import tempfile

        folder = os.path.dirname(os.path.abspath(path))
        fd, tmp = tempfile.mkstemp(prefix=".", suffix=ext, dir=folder)
        os.close(fd)
        try:
            meshio.write(tmp, meshio.Mesh(
                np.asarray(mesh.vertices, dtype=np.float64),
                [("triangle", np.asarray(mesh.faces, dtype=np.int64))],
                cell_data={"front": [r[:, 0].astype(np.int32)],
                           "back": [r[:, 1].astype(np.int32)]}))
            with open(tmp, "rb") as fh:
                data = fh.read()
        finally:
            os.unlink(tmp)
        write_bytes_atomic(data, path)
        return path
    what = ext or "a file without an extension"
    raise ValueError(f"cannot write a mesh with regions as {what} ({path}): use .ply "
                     "(or .vtu / .vtk with meshio)")


def _ply_bytes(mesh, regions):
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.asarray(mesh.faces, dtype="<i4")
    face = np.zeros(len(f), dtype=[("n", "u1"), ("idx", "<i4", (3,)), ("front", "<i4"),
                                   ("back", "<i4")])
    face["n"] = 3
    face["idx"] = f
    face["front"] = regions[:, 0]
    face["back"] = regions[:, 1]
    header = "\n".join([
        "ply", "format binary_little_endian 1.0",
        "comment regions: the face normal points into `front`, out of `back`",
        f"element vertex {len(v)}", "property double x", "property double y",
        "property double z", f"element face {len(f)}",
        "property list uchar int vertex_indices", "property int front", "property int back",
        "end_header"]) + "\n"
    return header.encode("ascii") + v.tobytes() + face.tobytes()


def load_regions(path):
    """
    Read a mesh with regions written by :func:`save_regions` (or any PLY with
    integer ``front`` / ``back`` face properties).

    Returns
    -------
    mesh : trimesh.Trimesh
    regions : (F, 2) int64

    Raises
    ------
    ValueError
      When the file has no regions, or they disagree with its faces.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    if ext in (".vtu", ".vtk"):
        meshio = _need("meshio", "fem", "and writing .vtu/.vtk files")
        m = meshio.read(path)
        tri = [i for i, c in enumerate(m.cells) if c.type == "triangle"]
        if not tri or "front" not in m.cell_data or "back" not in m.cell_data:
            raise ValueError(f"{path} holds no triangles with `front` and `back` cell data")
        i = tri[0]
        mesh = trimesh.Trimesh(m.points.astype(np.float64), m.cells[i].data, process=False)
        regions = np.column_stack((m.cell_data["front"][i], m.cell_data["back"][i]))
        return mesh, check_regions(mesh, regions)
    if ext != ".ply":
        raise ValueError(f"{path}: meshes with regions are read from .ply (or .vtu / .vtk)")
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:
        raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
    raw = (mesh.metadata or {}).get("_ply_raw", {}).get("face", {})
    data = raw.get("data") if raw else None
    names = (data.dtype.names if isinstance(data, np.ndarray) else list(data or ()))
    if not names or "front" not in names or "back" not in names:
        raise ValueError(f"{path} has no `front` and `back` face properties: it is not a "
                         "mesh with regions (write one with `tc.save_regions`)")
    regions = np.column_stack((np.asarray(data["front"]), np.asarray(data["back"])))
    return mesh, check_regions(mesh, regions)
