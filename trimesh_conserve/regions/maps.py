"""
Region maps (2-D) in files: GeoJSON (one feature per region, its ``label`` and
``area``), SVG and DXF (trimesh's path export of the chains), GeoPackage (geopandas,
the ``geo`` extra). Every file is written atomically.
"""

import json
import os
import warnings

import shapely

from ..atomic import check_output, write_bytes_atomic
from .plane import region_areas, region_polygons

__all__ = ["MAP_OUTPUTS", "check_map_output", "save_map"]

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
    if crs is not None:
        doc["crs"] = {"type": "name", "properties": {"name": str(crs)}}
    write_bytes_atomic(json.dumps(doc), filename)
    return os.fspath(filename)
