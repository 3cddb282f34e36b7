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
configurations), the vertices there are split per region side, so that every
region's own mesh is a closed 2-manifold; the labels are never changed, since that
would change the volumes.

The package has one module per job: :mod:`.extract` (label volumes to interface
meshes, junction counts), :mod:`.measure` (region volumes and meshes, the check of
``regions``), :mod:`.files` (label images in, meshes with regions out and in) and
:mod:`.geometry` (:class:`RegionGeometry`, what the region smoothers of
:mod:`trimesh_conserve.smoothers.regions` work on); for 2-D label images,
:mod:`.plane` (boundary chains, areas, polygons), :mod:`.pairs` (the junction moves)
and :mod:`.maps` (images in, polygon maps out).
"""

from .extract import check_labels, interfaces_from_labels, junctions, label_counts
from .files import LABEL_EXTENSIONS, load_labels, load_regions, save_regions
from .geometry import RegionGeometry
from .maps import load_label_image, save_map
from .measure import check_regions, region_meshes, region_volumes
from .plane import region_areas, region_polygons

__all__ = ["interfaces_from_labels", "region_volumes", "region_meshes", "check_labels",
           "check_regions", "label_counts", "junctions", "load_labels", "save_regions",
           "load_regions", "LABEL_EXTENSIONS", "RegionGeometry", "region_areas",
           "region_polygons", "load_label_image", "save_map"]
