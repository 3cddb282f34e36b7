"""
trimesh_conserve: smooth meshes and curves without changing what they enclose.

Volume-conserving smoothing of triangle surfaces and area-conserving smoothing of
curves, exact to round-off and local by construction (Kuprat et al. 2001; TSUR),
plus the Laplacian, Taubin and global least-squares baselines; every region's
volume of multi-region interface meshes from label volumes.

>>> import trimesh, trimesh_conserve as tc
>>> mesh = trimesh.creation.icosphere(3)
>>> out = mesh.smooth_conserving(method="volume-edge", sweeps=10)
"""

from . import registry, smoothers
from ._version import __version__
from .adapters import MeshAdapter, PathAdapter
from .api import register, smooth, smooth_scene
from .batch.chunked import smooth_labels
from .choice import choose_method
from .noise import noise_level
from .potts import potts_grains
from .regions import (
    RegionGeometry, interfaces_from_labels, load_label_image, load_labels, load_regions,
    region_areas, region_meshes, region_polygons, region_volumes, save_map, save_regions,
)
from .registry import REGISTRY
from .schedule import Schedule, edge_schedule, node_schedule
from .smoothers import Smoother, smooth_polygon_3d
from .tables import CurveTable, SurfaceTable

#: every method name (registry order)
METHODS = registry.methods()
#: methods that apply to meshes
SURFACE_METHODS = registry.methods_for("surface")
#: methods that apply to curves
CURVE_METHODS = registry.methods_for("curve")
#: methods that apply to multi-region interface meshes (``regions=``)
REGION_METHODS = registry.methods_for("regions")
#: methods that conserve the enclosed volume or area exactly on every kind they serve
CONSERVING_METHODS = registry.conserving_methods()

# every smoother class, by its name, as its module registered it
# (tc.VolumeEdgeSmoother, tc.RegionEdgeSmoother, ...)
globals().update(smoothers.CLASSES)

__all__ = [
    "__version__", "smooth", "smooth_scene", "smooth_polygon_3d", "METHODS",
    "SURFACE_METHODS", "CURVE_METHODS", "REGION_METHODS", "CONSERVING_METHODS", "Smoother",
    "SurfaceTable", "CurveTable", "MeshAdapter", "PathAdapter", "Schedule", "node_schedule",
    "edge_schedule", "register", "REGISTRY", "interfaces_from_labels", "region_volumes",
    "region_meshes", "region_areas", "region_polygons", "load_labels", "load_label_image",
    "save_map", "save_regions", "load_regions", "potts_grains", "smooth_labels",
    "noise_level", "choose_method", "RegionGeometry", *smoothers.CLASSES,
]

register()
