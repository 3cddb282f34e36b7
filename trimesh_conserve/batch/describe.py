"""
What ``trimesh-conserve info`` says of label images (2-D and 3-D), of volumes read
lazily (zarr stores, folders of TIFF slices) and of the folder of a chunked run.
"""

import json
import os

import numpy as np

from ..atomic import file_extension
from ..regions import check_labels, interfaces_from_labels, junctions, load_labels
from ..regions.chunkfiles import MANIFEST, is_chunk_folder
from ..regions.lazy import is_lazy_input, open_labels
from ..regions.maps import load_label_image
from .maps import describe_image

__all__ = ["describe_labels", "is_label_input", "free_label"]


def is_label_input(path, extensions):
    """A label image file, a lazily read volume, or a chunked run's folder."""
    return (file_extension(path) in extensions or is_lazy_input(path)
            or is_chunk_folder(path))


def free_label(labels):
    """-1, or a label below every label of the image when -1 is one of them."""
    labels = np.asarray(labels)
    return int(labels.min()) - 1 if (labels == -1).any() else -1


def describe_labels(path, outside=None):
    """The ``info`` of a label image, a lazy volume (nothing read) or a chunked run."""
    if is_chunk_folder(path):
        with open(os.path.join(path, MANIFEST)) as fh:
            m = json.load(fh)
        return {"kind": "chunked run (folder)", "shape": "x".join(map(str, m["shape"])),
                "spacing": m["spacing"], "origin": m["origin"], "method": m["method"],
                "sweeps_per_pass": m["sweeps"], "passes": m["passes"],
                "chunk_size": m["chunk_size"], "chunk_files": len(m["files"]), "faces": m["faces"],
                "regions": m["n_regions"], "worst_drift": m["worst_drift"]}
    if is_lazy_input(path):
        source, spacing, origin = open_labels(path)
        return {"kind": f"label volume, read in chunks ({source.kind})",
                "shape": "x".join(map(str, source.shape)),
                "spacing": None if spacing is None else [float(x) for x in spacing],
                "origin": None if origin is None else [float(x) for x in origin],
                "voxels": int(np.prod(source.shape))}
    labels, spacing, origin = load_labels(path)
    outside = free_label(labels) if outside is None else outside
    if np.ndim(labels) == 2:  # read again as a map: a GeoTIFF's place and CRS
        image, pixel, corner, crs = load_label_image(path)
        info = describe_image(check_labels(image, outside=outside, ndim=(2,)), outside)
        info.update({"pixel_size": [float(x) for x in pixel],
                     "corner": [float(x) for x in corner], "crs": crs})
        return info
    lab = check_labels(labels, outside=outside)
    values, counts = np.unique(lab, return_counts=True)
    mesh, _ = interfaces_from_labels(lab, outside=outside)
    j = junctions(lab, outside=outside)
    return {
        "kind": "labels",
        "shape": "x".join(map(str, lab.shape)),
        "spacing": None if spacing is None else [float(x) for x in spacing],
        "origin": None if origin is None else [float(x) for x in origin],
        "outside": int(outside),
        "regions": int(len(values)),
        "voxel_counts": [f"{int(v)}: {int(c)}" for v, c in zip(values, counts)],
        "interface_faces": int(len(mesh.faces)),
        "triple_line_edges": j["triple_line_edges"],
        "quadruple_points": j["quadruple_points"],
    }
