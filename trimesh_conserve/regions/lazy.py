"""
Label volumes too big to read whole: zarr stores (v2 and v3, OME-Zarr included),
folders of TIFF slices and ``.npy`` files through a memory map, as lazy
``dask.array`` objects, and :class:`LabelSource`, which a chunk task opens on its
worker to read one box of voxels.
"""

import glob
import json
import os

import numpy as np

from ..options import need

__all__ = ["LabelSource", "open_labels", "lazy_labels", "is_lazy_input"]

#: slice files of a folder of TIFF slices
_SLICES = ("*.tif", "*.tiff")


def is_lazy_input(path):
    """A ``.zarr`` store or a folder of TIFF slices (read lazily, never whole)."""
    path = os.fspath(path).rstrip("/" + os.sep)
    return path.lower().endswith(".zarr") or (os.path.isdir(path) and bool(_slices(path)))


def _slices(folder):
    files = sorted({f for pattern in _SLICES for f in glob.glob(os.path.join(folder, pattern))})
    return files


def _zarr_geometry(attrs):
    """``(spacing, corner)`` from a store's attributes: OME-Zarr ``multiscales``
    ``coordinateTransformations`` (scale, and translation of the first voxel's
    centre) of the first dataset, or plain ``spacing`` and ``origin`` (the corner)."""
    attrs = dict(attrs)
    ome = attrs.get("ome", attrs)  # OME-Zarr 0.5 nests it under "ome"
    spacing = corner = None
    if "multiscales" in ome:
        ms = ome["multiscales"][0]
        transforms = list(ms.get("coordinateTransformations", []))
        datasets = ms.get("datasets") or [{}]
        transforms = list(datasets[0].get("coordinateTransformations", [])) + transforms
        scale = np.ones(3)
        shift = np.zeros(3)
        for t in transforms:
            if t.get("type") == "scale":
                scale = scale * np.asarray(t["scale"], dtype=np.float64)[-3:]
            elif t.get("type") == "translation":
                shift = shift + np.asarray(t["translation"], dtype=np.float64)[-3:]
        spacing, corner = scale, shift - 0.5 * scale
    if "spacing" in attrs:
        spacing = np.asarray(attrs["spacing"], dtype=np.float64)
    if "origin" in attrs:
        corner = np.asarray(attrs["origin"], dtype=np.float64)
    return spacing, corner


def _open_zarr(path):
    """The label array of a store (a group: its ``labels`` array, or the first
    dataset of its OME-Zarr multiscales, or its only array) and its geometry."""
    zarr = need("zarr", "dask", "reading .zarr stores")
    try:
        node = zarr.open(path, mode="r")
    except Exception as exc:
        raise ValueError(f"cannot open the zarr store {path}: {exc}") from exc
    attrs = dict(node.attrs)
    if hasattr(node, "shape"):
        return node, attrs, ""
    ome = attrs.get("ome", attrs)
    names = [k for k, _ in node.arrays()] if hasattr(node, "arrays") else list(node)
    if "labels" in names:
        key = "labels"
    elif "multiscales" in ome:
        key = ome["multiscales"][0]["datasets"][0]["path"]
    elif len(names) == 1:
        key = names[0]
    else:
        raise ValueError(f"{path} is a zarr group of {len(names)} arrays and none is called "
                         "`labels`: name the one to read")
    arr = node[key]
    return arr, {**dict(arr.attrs), **attrs}, key


class LabelSource:
    """
    Where a chunk task reads its voxels: a zarr store, a folder of TIFF slices, a
    ``.npy`` file (memory-mapped) or a ``dask.array``. Picklable: each worker opens
    the file itself, and reads only the boxes it is given.

    Attributes
    ----------
    shape : (3,) int
    """

    def __init__(self, kind, path=None, key="", array=None, shape=None):
        self.kind, self.path, self.key, self.array = kind, path, key, array
        self.shape = tuple(int(x) for x in shape)
        self._open = None

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_open"] = None
        return state

    def read(self, start, stop):
        """The labels of the box ``[start, stop)``, as a numpy array."""
        box = tuple(slice(int(a), int(b)) for a, b in zip(start, stop))
        if self.kind == "dask":
            return np.asarray(self.array[box].compute(scheduler="sync"))
        if self.kind == "array":
            return np.array(self.array[box])
        if self.kind == "npy":
            if self._open is None:
                self._open = np.load(self.path, mmap_mode="r", allow_pickle=False)
            return np.array(self._open[box])
        if self.kind == "zarr":
            if self._open is None:
                self._open = _open_zarr(self.path)[0]
            return np.asarray(self._open[box])
        # a folder of TIFF slices: slice i is labels[i]
        import tifffile  # (the images extra, checked by open_labels)

        files = _slices(self.path)[box[0]]
        return np.stack([tifffile.imread(f)[box[1:]] for f in files])


def open_labels(path_or_array):
    """
    A :class:`LabelSource` for a label volume, with the spacing and corner its file
    states (None where it states none).

    Takes a ``.zarr`` store, a folder of TIFF slices, a ``.npy`` file, a
    ``dask.array`` or a numpy array.

    Returns
    -------
    source : LabelSource
    spacing, origin : (3,) float or None
    """
    x = path_or_array
    if isinstance(x, (str, os.PathLike)):
        path = os.fspath(x).rstrip("/" + os.sep)
        if path.lower().endswith(".zarr"):
            if not os.path.exists(path):
                raise ValueError(f"no such zarr store: {path}")
            arr, attrs, key = _open_zarr(path)
            spacing, corner = _zarr_geometry(attrs)
            return LabelSource("zarr", path, key, shape=arr.shape), spacing, corner
        if os.path.isdir(path):
            files = _slices(path)
            if not files:
                raise ValueError(f"{path} holds no TIFF slices (*.tif, *.tiff)")
            try:
                import tifffile
            except ImportError as exc:
                raise ValueError("reading TIFF slices needs tifffile: pip install "
                                 "'trimesh-conserve[images]'") from exc
            shapes = []
            for f in files:  # headers only: every slice one 2-D image of one shape
                try:
                    with tifffile.TiffFile(f) as t:
                        shapes.append((tuple(t.pages[0].shape), len(t.pages)))
                except Exception as exc:
                    raise ValueError(f"cannot read the slice {f}: {exc}") from exc
                if len(shapes[-1][0]) != 2 or shapes[-1][1] != 1:
                    raise ValueError(
                        f"{f} holds {shapes[-1][1]} page(s) of shape {shapes[-1][0]}: a "
                        "folder of slices holds one 2-D image per file (read a stack file "
                        "itself with tc.load_labels)")
                if shapes[-1][0] != shapes[0][0]:
                    raise ValueError(f"{f} is a slice of shape {shapes[-1][0]}, the first "
                                     f"({files[0]}) of {shapes[0][0]}: slices must agree")
            shape = (len(files), *shapes[0][0])
            spacing = corner = None
            meta = os.path.join(path, "spacing.json")
            if os.path.isfile(meta):
                try:
                    with open(meta) as fh:
                        m = json.load(fh)
                    spacing = np.asarray(m["spacing"], float) if "spacing" in m else None
                    corner = np.asarray(m["origin"], float) if "origin" in m else None
                except (ValueError, TypeError) as exc:
                    raise ValueError(f"{meta} is damaged ({exc}): it holds a JSON object "
                                     "with `spacing` and `origin` (3 numbers each)") from None
            return LabelSource("tiff", path, shape=shape), spacing, corner
        if path.lower().endswith(".npy"):
            if not os.path.isfile(path):
                raise ValueError(f"no such file: {path}")
            a = np.load(path, mmap_mode="r", allow_pickle=False)
            return LabelSource("npy", path, shape=a.shape), None, None
        raise ValueError(f"{path}: a chunked run reads .zarr stores, folders of TIFF slices "
                         "and .npy files (or a dask or numpy array)")
    if hasattr(x, "dask") and hasattr(x, "compute"):
        return LabelSource("dask", array=x, shape=x.shape), None, None
    a = np.asarray(x)
    return LabelSource("array", array=a, shape=a.shape), None, None


def lazy_labels(path):
    """
    A label volume as a lazy ``dask.array`` (nothing is read until computed), with
    its spacing and corner: ``.zarr`` (zarr v2 and v3), a folder of TIFF slices
    (slice i is ``labels[i]``; an optional ``spacing.json`` with ``spacing`` and
    ``origin``), or ``.npy`` through a memory map.

    Returns
    -------
    labels : dask.array.Array
    spacing, origin : (3,) float or None
    """
    da = need("dask.array", "dask", "a lazy label volume")
    source, spacing, corner = open_labels(path)
    if source.kind == "zarr":
        arr = _open_zarr(source.path)[0]
        return da.from_zarr(arr), spacing, corner
    if source.kind == "npy":
        return da.from_array(np.load(source.path, mmap_mode="r"), chunks="auto"), None, None
    import dask  # (the dask extra, checked by need above)
    import tifffile  # checked by open_labels

    files = _slices(source.path)
    first = tifffile.imread(files[0])
    parts = [da.from_delayed(dask.delayed(tifffile.imread)(f), first.shape, first.dtype)
             for f in files]
    return da.stack(parts), spacing, corner
