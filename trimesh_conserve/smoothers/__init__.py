"""One module per family of smoothers; see :mod:`trimesh_conserve.api` for `smooth`."""

from .area import AreaEdgeSmoother, AreaNodeSmoother, smooth_polygon_3d
from .base import Smoother
from .bilateral import BilateralSmoother
from .laplacian import GlobalLaplacianSmoother, LaplacianSmoother, TaubinSmoother
from .volume import TsurSmoother, VolumeEdgeSmoother, VolumeNodeSmoother

__all__ = [
    "Smoother", "LaplacianSmoother", "TaubinSmoother", "GlobalLaplacianSmoother",
    "AreaNodeSmoother", "AreaEdgeSmoother", "VolumeNodeSmoother", "VolumeEdgeSmoother",
    "TsurSmoother", "BilateralSmoother", "smooth_polygon_3d",
]
