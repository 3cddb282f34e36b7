"""
Files of the region wing: label images in (NumPy, TIFF, NIfTI, NRRD, VTK image
data), interface meshes with regions out and back in (PLY with ``front`` / ``back``
face properties; ``.vtu`` / ``.vtk`` through meshio).
"""

import os
import tempfile

import numpy as np
import trimesh

from ..atomic import file_extension as _extension, write_bytes_atomic
from ..options import need
from .chunkfiles import is_chunk_folder, load_chunked
from .lazy import is_lazy_input, lazy_labels
from .measure import check_regions, region_volumes

__all__ = ["LABEL_EXTENSIONS", "REGION_OUTPUTS", "load_labels", "save_regions", "load_regions",
           "check_region_output"]


#: file types that hold a mesh with regions
REGION_OUTPUTS = (".ply", ".vtu", ".vtk")
#: file types read as label images
LABEL_EXTENSIONS = (".npy", ".npz", ".tif", ".tiff", ".nii", ".nii.gz", ".nrrd", ".nhdr",
                    ".vti", ".png")


def load_labels(path, affine=False, lazy=False):
    """
    A label image from a file, with where it lies in space.

    ``.npy``; ``.npz`` (the array ``labels``, or its only array, with optional
    ``spacing`` and ``origin``, the corner of voxel (0, 0, 0)); TIFF stacks
    (``tifffile``), NIfTI ``.nii`` / ``.nii.gz`` (``nibabel``) and NRRD (``pynrrd``)
    with the ``images`` extra; VTK ``.vti`` (``vtk``) with the ``vti`` extra. Arrays
    keep the axis order of the file; a trailing axis of length 1 is dropped.

    Volumes too big to read whole come back as lazy ``dask.array`` objects (the
    ``dask`` extra; nothing is read until computed): ``.zarr`` stores (zarr v2 and
    v3; a group's ``labels`` array or its OME-Zarr first dataset, with the spacing
    and corner of its ``coordinateTransformations`` or ``spacing`` / ``origin``
    attributes) and folders of TIFF slices (slice i is ``labels[i]``) always, and
    ``.npy`` through a memory map with ``lazy=True``. :func:`smooth_labels` smooths
    them chunk by chunk.

    Parameters
    ----------
    affine : bool
      Return the file's full geometry as a 4 x 4 affine instead of a spacing and
      an origin: what :func:`interfaces_from_labels` takes to put the mesh in world
      coordinates (flipped axes and rotations included).
    lazy : bool
      A ``.npy`` file as a lazy ``dask.array`` on a memory map.

    Returns
    -------
    labels : (nx, ny, nz) array
    spacing : (3,) float or None
      The voxel size the file states (the lengths of its axes), if any.
    origin : (3,) float or None
      The corner of voxel (0, 0, 0) (not its centre), if the file states a position.
    affine : (4, 4) float
      With ``affine=True``, in place of ``spacing`` and ``origin``: it maps the index
      ``(i, j, k)`` of a voxel's *centre* to world coordinates, as
      ``nibabel.affines.apply_affine`` does (NIfTI: the image's affine, RAS+; NRRD:
      ``space directions`` and ``space origin``; VTK image data: its spacing,
      direction matrix and origin, the origin being the centre of point data or the
      corner of cell data; files without a geometry: ``spacing`` and ``origin`` as
      stored, else unit voxels with voxel (0, 0, 0) from the origin to (1, 1, 1)).

    Raises
    ------
    ValueError
      For a missing file, an unknown type, a missing optional reader (naming the
      extra to install) or an unreadable file.
    """
    path = os.fspath(path)
    if is_lazy_input(path) or (lazy and path.lower().endswith(".npy")):
        labels, spacing, corner = lazy_labels(path)
        if not affine:
            return labels, spacing, corner
        s = np.ones(3) if spacing is None else np.asarray(spacing, dtype=np.float64)
        A = np.eye(4)
        A[:3, :3] = np.diag(s)
        A[:3, 3] = (np.zeros(3) if corner is None else corner) + 0.5 * s
        return labels, A
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    if ext not in LABEL_EXTENSIONS:
        raise ValueError(f"{path}: not a label image ({', '.join(LABEL_EXTENSIONS)})")
    spacing = corner = None
    A = None  # voxel centre index -> world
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
                corner = z["origin"] if "origin" in names else None
        elif ext in (".tif", ".tiff"):
            tifffile = need("tifffile", "images", "TIFF stacks")
            labels = tifffile.imread(path)
        elif ext == ".png":  # a 2-D label image (8 or 16 bit); pillow is a dependency
            from PIL import Image  # (imported here: only PNG labels need it)

            with Image.open(path) as im:
                labels = np.asarray(im)
        elif ext in (".nii", ".nii.gz"):
            nib = need("nibabel", "images", "NIfTI images")
            img = nib.load(path)
            labels = np.asanyarray(img.dataobj)
            A = np.asarray(img.affine, dtype=np.float64)
        elif ext in (".nrrd", ".nhdr"):
            nrrd = need("nrrd", "images", "NRRD images")
            labels, header = nrrd.read(path)
            A = _nrrd_affine(header, labels.ndim)
        else:  # .vti
            need("vtkmodules.vtkIOXML", "vti", "VTK image data")
            labels, A = _read_vti(path)
    except ValueError as exc:
        if path in str(exc):
            raise
        # numpy's own (a truncated .npy): with the path, which it does not name
        raise ValueError(f"cannot read {path}: the file is corrupt or truncated ({exc})") \
            from exc
    except Exception as exc:
        raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
    labels = np.asarray(labels)
    while labels.ndim > 3 and labels.shape[-1] == 1:  # (X, Y, Z, 1): one volume
        labels = labels[..., 0]
    if A is None:
        s = np.ones(3) if spacing is None else np.asarray(spacing, dtype=np.float64)
        o = np.zeros(3) if corner is None else np.asarray(corner, dtype=np.float64)
        A = np.eye(4)
        A[:3, :3] = np.diag(s)
        A[:3, 3] = o + 0.5 * s
    else:
        spacing = np.linalg.norm(A[:3, :3], axis=0)
        corner = A[:3, :3] @ np.full(3, -0.5) + A[:3, 3]
    if affine:
        return labels, A
    return labels, spacing, corner


def _nrrd_affine(header, ndim):
    """Voxel centre index -> world of an NRRD header (space directions and origin)."""
    A = np.eye(4)
    if "space directions" in header:
        d = np.asarray(header["space directions"], dtype=np.float64)
        d = d[np.isfinite(d).all(axis=1)]  # a "none" row (a list axis) has no direction
        if d.shape != (3, 3):
            raise ValueError(f"NRRD space directions of shape {d.shape}: a 3-D label image "
                             "needs three")
        A[:3, :3] = d.T  # row i of the header is the direction of index axis i
    elif "spacings" in header:
        A[:3, :3] = np.diag(np.asarray(header["spacings"], dtype=np.float64)[:3])
    if "space origin" in header:
        A[:3, 3] = np.asarray(header["space origin"], dtype=np.float64)  # a sample's centre
    return A


def _read_vti(path):
    # optional: VTK is the vti extra, checked by `_need` before this is called
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader  # (the same extra)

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
    cells = bool(data.GetNumberOfArrays())
    shape = [max(d - 1, 1) for d in dims] if cells else list(dims)
    # VTK orders x fastest
    labels = values.reshape(shape[::-1]).transpose(2, 1, 0)
    spacing = np.asarray(image.GetSpacing(), dtype=np.float64)
    direction = np.eye(3)
    if hasattr(image, "GetDirectionMatrix"):
        m = image.GetDirectionMatrix()
        direction = np.array([[m.GetElement(r, c) for c in range(3)] for r in range(3)])
    A = np.eye(4)
    A[:3, :3] = direction * spacing  # the columns: the index axes in space
    # point data: the origin is a sample (a voxel centre); cell data: the corner of
    # the first cell, half a voxel before its centre
    A[:3, 3] = np.asarray(image.GetOrigin()) + (A[:3, :3] @ np.full(3, 0.5) if cells else 0.0)
    return labels, A


def check_region_output(path):
    """
    Refuse an output that cannot hold a mesh with regions, before any work.

    Raises
    ------
    ValueError
    """
    ext = _extension(path)
    if ext not in REGION_OUTPUTS:
        what = ext or "a file without an extension"
        raise ValueError(f"cannot write a mesh with regions as {what} ({path}): use "
                         + " or ".join(REGION_OUTPUTS) + " (.vtu / .vtk with meshio)")
    return ext


def _label_dtype(r):
    """int32 where every label fits (what other PLY readers know), else int64."""
    small = r.size == 0 or (np.iinfo(np.int32).min <= r.min()
                            and r.max() <= np.iinfo(np.int32).max)
    return np.int32 if small else np.int64


def save_regions(mesh, regions, path):
    """
    Write a mesh with regions, losslessly.

    ``.ply``: binary, double coordinates and ``front`` / ``back`` face properties,
    ``int`` (int32) when every label fits, else ``int64`` (:func:`load_regions`
    reads both back). ``.vtu`` / ``.vtk``: through ``meshio`` (the ``fem`` extra),
    with ``front`` and ``back`` cell arrays, for ParaView and Gmsh. Checked before
    anything is written (the regions must close up, as :func:`load_regions` asks);
    the file is written atomically.

    Raises
    ------
    ValueError
      For an output type that cannot hold regions, a missing folder, an empty mesh,
      or regions that do not close up.
    """
    path = os.fspath(path)
    ext = check_region_output(path)
    if len(mesh.faces) == 0:
        raise ValueError(f"the mesh has no faces: nothing to write to {path}")
    r = check_regions(mesh, regions, closed=True)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the output folder {folder} does not exist")
    if ext == ".ply":
        write_bytes_atomic(_ply_bytes(mesh, r), path)
        return path
    meshio = need("meshio", "fem", "and writing .vtu/.vtk files")
    fd, tmp = tempfile.mkstemp(prefix=".", suffix=ext, dir=folder)
    os.close(fd)
    dtype = _label_dtype(r)
    try:
        meshio.write(tmp, meshio.Mesh(
            np.asarray(mesh.vertices, dtype=np.float64),
            [("triangle", np.asarray(mesh.faces, dtype=np.int64))],
            cell_data={"front": [r[:, 0].astype(dtype)], "back": [r[:, 1].astype(dtype)]}))
        with open(tmp, "rb") as fh:
            data = fh.read()
    finally:
        os.unlink(tmp)
    write_bytes_atomic(data, path)
    return path


def _ply_bytes(mesh, regions):
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.asarray(mesh.faces, dtype="<i4")
    dtype = _label_dtype(regions)
    code, name = ("<i4", "int") if dtype == np.int32 else ("<i8", "int64")
    face = np.zeros(len(f), dtype=[("n", "u1"), ("idx", "<i4", (3,)), ("front", code),
                                   ("back", code)])
    face["n"] = 3
    face["idx"] = f
    face["front"] = regions[:, 0]
    face["back"] = regions[:, 1]
    header = "\n".join([
        "ply", "format binary_little_endian 1.0",
        "comment regions: the face normal points into `front`, out of `back`",
        f"element vertex {len(v)}", "property double x", "property double y",
        "property double z", f"element face {len(f)}",
        "property list uchar int vertex_indices", f"property {name} front",
        f"property {name} back", "end_header"]) + "\n"
    return header.encode("ascii") + v.tobytes() + face.tobytes()


#: cell types of a .vtu / .vtk that are not faces, passed over when reading regions
_NOT_FACES = ("vertex", "line", "line3", "polyline")


def _read_meshio(path):
    meshio = need("meshio", "fem", "and writing .vtu/.vtk files")
    try:
        m = meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio calls sys.exit on some bad files
        raise ValueError(f"cannot read {path}: the file is corrupt, truncated or empty "
                         f"({type(exc).__name__}: {exc})") from None
    other = sorted({c.type for c in m.cells} - {"triangle", *_NOT_FACES})
    if other:
        raise ValueError(f"{path} holds {', '.join(other)} cells: a mesh with regions is made "
                         "of triangles only (triangulate it first)")
    tri = [i for i, c in enumerate(m.cells) if c.type == "triangle"]
    if not tri or "front" not in m.cell_data or "back" not in m.cell_data:
        raise ValueError(f"{path} holds no triangles with `front` and `back` cell data")
    faces = np.concatenate([m.cells[i].data for i in tri]).astype(np.int64)
    front = np.concatenate([np.asarray(m.cell_data["front"][i]).reshape(-1) for i in tri])
    back = np.concatenate([np.asarray(m.cell_data["back"][i]).reshape(-1) for i in tri])
    mesh = trimesh.Trimesh(np.asarray(m.points, dtype=np.float64), faces, process=False)
    return mesh, np.column_stack((front, back))


def load_regions(path):
    """
    Read a mesh with regions written by :func:`save_regions` (or any PLY with
    integer ``front`` / ``back`` face properties, or a ``.vtu`` / ``.vtk`` with
    ``front`` and ``back`` cell arrays: every triangle block is read, vertex and
    line cells are passed over), or the folder of a chunked run
    (:func:`smooth_labels`), its chunks stitched by their global vertex ids.

    Returns
    -------
    mesh : trimesh.Trimesh
    regions : (F, 2) int64

    Raises
    ------
    ValueError
      When the file is missing, corrupt or has no regions, when they disagree with
      its faces, or when a region encloses a negative volume (``front`` and ``back``
      swapped).
    """
    path = os.fspath(path)
    if is_chunk_folder(path):
        return load_chunked(path)
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = _extension(path)
    if ext in (".vtu", ".vtk"):
        mesh, regions = _read_meshio(path)
    elif ext == ".ply":
        try:
            mesh = trimesh.load(path, process=False, force="mesh")
        except Exception as exc:
            raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from exc
        raw = (mesh.metadata or {}).get("_ply_raw", {}).get("face", {})
        data = raw.get("data") if raw else None
        names = (data.dtype.names if isinstance(data, np.ndarray) else list(data or ()))
        if not names or "front" not in names or "back" not in names:
            raise ValueError(f"{path} has no `front` and `back` face properties: it is not "
                             "a mesh with regions (write one with `tc.save_regions`)")
        regions = np.column_stack((np.asarray(data["front"]), np.asarray(data["back"])))
    else:
        raise ValueError(f"{path}: meshes with regions are read from "
                         + " or ".join(REGION_OUTPUTS))
    regions = check_regions(mesh, regions)
    # every label, the one beyond the grid too: that one (the largest in size) holds
    # minus the others' volume; swapped columns turn every sign
    vol = np.array(list(region_volumes(mesh, regions, outside=None).values()))
    negative = np.flatnonzero(vol < 0)
    if len(vol) and ((len(negative) == len(vol))
                     or (len(negative) and vol[np.argmax(np.abs(vol))] > 0)):
        raise ValueError(f"{path}: {len(negative)} of {len(vol)} regions enclose a "
                         "negative volume: `front` and `back` are swapped (the normal must "
                         "point into `front`); swap the two columns")
    return mesh, regions
