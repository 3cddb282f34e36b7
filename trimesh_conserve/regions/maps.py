"""
Region maps (2-D) in files. In: 2-D label images with where they lie in the plane
(GeoTIFF through rasterio, the ``geo`` extra; every label image type of
:func:`load_labels`). Out: GeoJSON (one feature per region, its ``label`` and
``area``), SVG and DXF (trimesh's path export of the chains), GeoPackage (geopandas,
the ``geo`` extra). Every file is written atomically.
"""

import importlib
import json
import os
import warnings

import numpy as np
import shapely

from ..atomic import check_output, write_bytes_atomic
from .extract import COLOUR_HINT
from .files import load_labels
from .plane import region_areas, region_polygons

__all__ = ["MAP_OUTPUTS", "check_map_output", "save_map", "load_label_image"]

#: TIFF tags that place an image on the earth (GeoTIFF)
_GEO_TAGS = (33550, 33922, 34264, 34735)


def load_label_image(path):
    """
    A 2-D label image from a file, with where it lies in the plane.

    A GeoTIFF (``.tif`` / ``.tiff`` with a georeference; ``rasterio``, the ``geo``
    extra) gives its pixel size and position from its affine transform and its
    coordinate reference system. Its rows run down the map (the y step of a
    north-up raster is negative), while :func:`interfaces_from_labels` puts row
    ``i`` at ``y = origin[1] + i * dy`` with ``dy > 0``: such an image comes back
    with its rows in reverse, so that every pixel lands where the file places it.
    Every other label image is read by :func:`load_labels`.

    Returns
    -------
    image : (ny, nx) array
      The labels, row ``i`` at increasing y.
    spacing : (2,) float
      ``(dx, dy)``, both positive.
    origin : (2,) float
      The corner ``(x, y)`` of pixel (0, 0) of ``image``.
    crs : str or None
      The coordinate reference system (``"EPSG:32633"``, or its WKT), if the file
      has one.

    Raises
    ------
    ValueError
      For what :func:`load_labels` refuses, a volume, a GeoTIFF of several bands, or
      a rotated or sheared raster.
    """
    path = os.fspath(path)
    if path.lower().endswith((".tif", ".tiff")) and os.path.isfile(path):
        geo = _read_geotiff(path)
        if geo is not None:
            return geo
    labels, A = load_labels(path, affine=True)
    if labels.ndim != 2:
        if labels.ndim == 3 and labels.shape[-1] in (3, 4) and labels.dtype == np.uint8:
            raise ValueError(f"{path} is an RGB(A) colour image, not a label image: "
                             f"{COLOUR_HINT}, and save `lab` as .npy or a 16-bit PNG")
        raise ValueError(f"{path} holds a {labels.ndim}-D volume: a polygon map comes "
                         "from a 2-D image; write a volume's interfaces as .ply or .vtu")
    # rows are y (the file's second axis of space), columns x (its first)
    d = np.array([np.linalg.norm(A[:3, 1]), np.linalg.norm(A[:3, 0])])
    centre = np.array([A[1, 3], A[0, 3]])
    return labels, d, centre - 0.5 * d, None


def _read_geotiff(path):
    """``load_label_image``'s answer for a georeferenced TIFF, or None for a plain one."""
    try:
        rasterio = importlib.import_module("rasterio")
    except ImportError:
        if _has_geo_tags(path):
            warnings.warn(f"{path} is a GeoTIFF, read without its georeference (pixel "
                          "coordinates, no CRS): install rasterio to place the map, "
                          "pip install 'trimesh-conserve[geo]'", stacklevel=3)
        return None
    from rasterio.errors import NotGeoreferencedWarning  # (rasterio is here)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as src:
                T, crs, bands = src.transform, src.crs, src.count
                if crs is None and T.is_identity:
                    return None  # a plain TIFF (or a stack): tifffile reads it
                dtype = np.dtype(src.dtypes[0])
                data = src.read(1) if bands == 1 else None
    except rasterio.errors.RasterioError as exc:
        raise ValueError(f"cannot read {path}: {exc}") from exc
    if bands != 1:
        if bands in (3, 4) and dtype == np.uint8:
            raise ValueError(f"{path} is an RGB(A) colour GeoTIFF, not a label image: "
                             f"{COLOUR_HINT}")
        raise ValueError(f"{path} is a GeoTIFF of {bands} bands: a label map has one "
                         "(take it with `gdal_translate -b 1`)")
    if T.b != 0 or T.d != 0:
        raise ValueError(f"{path} is a rotated or sheared raster ({tuple(T)[:6]}): warp it "
                         "north-up first (`gdalwarp` with its -t_srs)")
    h, w = data.shape
    x0, dx = (T.c, T.a) if T.a > 0 else (T.c + w * T.a, -T.a)
    y0, dy = (T.f, T.e) if T.e > 0 else (T.f + h * T.e, -T.e)
    if T.a < 0:
        data = data[:, ::-1]
    if T.e < 0:
        data = data[::-1]
    name = None if crs is None else crs.to_string()
    return np.ascontiguousarray(data), np.array([dx, dy]), np.array([x0, y0]), name


def _has_geo_tags(path):
    try:
        tifffile = importlib.import_module("tifffile")
        with tifffile.TiffFile(path) as t:
            return any(tag in t.pages[0].tags for tag in _GEO_TAGS)
    except Exception:  # no tifffile, or not a TIFF it reads: load_labels will say
        return False

#: what a region map can be written as
MAP_OUTPUTS = (".geojson", ".json", ".svg", ".dxf", ".gpkg")


def _extension(path):
    return os.path.splitext(os.fspath(path))[1].lower()


def check_map_output(path):
    """Refuse an output that cannot hold a region map, before any work."""
    ext = _extension(path)
    if ext not in MAP_OUTPUTS:
        raise ValueError(f"a 2-D label image gives a polygon map, which cannot be written as "
                         f"{ext or 'a file without an extension'} ({path}): use "
                         + ", ".join(MAP_OUTPUTS))
    if ext == ".gpkg":
        try:
            import geopandas  # noqa: F401  (the geo extra)
        except ImportError as exc:
            raise ValueError("writing .gpkg needs geopandas: pip install "
                             "'trimesh-conserve[geo]', or write .geojson") from exc


def save_map(path, regions, filename, outside=-1, crs=None, overwrite=False):
    """
    Write a region map (``Path2D`` and ``regions``) to ``filename``.

    GeoJSON holds a FeatureCollection with one feature per region: its polygon
    (:func:`region_polygons`) and properties ``label`` and ``area``
    (:func:`region_areas`), and ``crs`` as a ``crs`` member when given (a name such
    as ``"EPSG:32633"``). SVG and DXF hold the chains as trimesh exports them.
    GeoPackage holds the polygons with ``label`` and ``area`` (geopandas).

    Returns
    -------
    filename : str
    """
    check_map_output(filename)
    check_output(filename, overwrite=overwrite)
    ext = _extension(filename)
    if ext in (".svg", ".dxf"):
        write_bytes_atomic(path.export(file_type=ext[1:]), filename)
        return os.fspath(filename)
    polygons = region_polygons(path, regions, outside=outside)
    areas = region_areas(path, regions, outside=outside)
    if ext == ".gpkg":
        import geopandas  # the geo extra, checked by check_map_output

        frame = geopandas.GeoDataFrame(
            {"label": list(polygons), "area": [areas[k] for k in polygons]},
            geometry=list(polygons.values()), crs=crs)
        tmp = os.fspath(filename) + f".{os.getpid()}.partial.gpkg"
        try:
            with warnings.catch_warnings():  # no crs given: a plain map, said in the docs
                warnings.filterwarnings("ignore", message=".*crs.*")
                frame.to_file(tmp, driver="GPKG")
            os.replace(tmp, filename)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return os.fspath(filename)
    features = [{"type": "Feature",
                 "properties": {"label": int(k), "area": float(areas[k])},
                 "geometry": json.loads(shapely.to_geojson(p))}
                for k, p in polygons.items()]
    doc = {"type": "FeatureCollection", "features": features}
    if crs is not None:  # the named form GDAL and QGIS read (RFC 7946 dropped it)
        name = str(crs)
        if name.upper().startswith("EPSG:"):
            name = f"urn:ogc:def:crs:EPSG::{name.split(':', 1)[1]}"
        doc["crs"] = {"type": "name", "properties": {"name": name}}
    write_bytes_atomic(json.dumps(doc), filename)
    return os.fspath(filename)
