"""
trimesh_conserve: smooth meshes and curves without changing what they enclose.

Volume-conserving smoothing of triangle surfaces and area-conserving smoothing of
curves, exact to round-off and local by construction (Kuprat et al. 2001; TSUR),
plus the Laplacian, Taubin and global least-squares baselines.

>>> import trimesh, trimesh_conserve as tc
>>> mesh = trimesh.creation.icosphere(3)
>>> out = mesh.smooth_conserving(method="volume-edge", sweeps=10)
"""

from ._version import __version__
from .adapters import MeshAdapter, PathAdapter
from .api import register, smooth, smooth_scene
from .labels import (
    interfaces_from_labels, load_labels, load_regions, region_meshes, region_volumes,
    save_regions,
)
from .noise import noise_level
from .potts import potts_grains
from .registry import CONSERVING_METHODS, CURVE_METHODS, METHODS, REGISTRY, SURFACE_METHODS
from .schedule import Schedule, edge_schedule, node_schedule
from .smoothers import (
    AreaEdgeSmoother, AreaNodeSmoother, BilateralSmoother, GlobalLaplacianSmoother,
    LaplacianSmoother,
    Smoother, TaubinSmoother, TsurSmoother, VolumeEdgeSmoother, VolumeNodeSmoother,
    smooth_polygon_3d,
)
from .tables import CurveTable, SurfaceTable

__all__ = [
    "__version__", "smooth", "smooth_scene", "smooth_polygon_3d", "METHODS", "SURFACE_METHODS",
    "CURVE_METHODS", "CONSERVING_METHODS", "Smoother", "LaplacianSmoother",
    "TaubinSmoother", "GlobalLaplacianSmoother", "AreaNodeSmoother", "AreaEdgeSmoother",
    "VolumeNodeSmoother", "VolumeEdgeSmoother", "TsurSmoother", "BilateralSmoother", "SurfaceTable",
    "CurveTable", "MeshAdapter", "PathAdapter", "Schedule", "node_schedule",
    "edge_schedule", "register", "REGISTRY", "interfaces_from_labels", "region_volumes",
    "region_meshes", "load_labels", "save_regions", "load_regions", "potts_grains",
    "noise_level",
]

register()
