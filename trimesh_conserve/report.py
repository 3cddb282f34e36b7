"""
Reports: what a user needs to know of a geometry before smoothing (:func:`describe`)
and the conserved quantity and roughness of one (:func:`measure`), both as plain
values for the command line's JSON reports and the batch records.
"""

import numpy as np
import shapely
import trimesh

from . import checks
from .adapters import MeshAdapter, PathAdapter, weld_groups
from .registry import conserving_methods, methods_for

__all__ = ["describe", "measure", "crossing_loops"]


def describe(geom):
    """What a user needs to know before smoothing: a dict of plain values."""
    SURFACE_METHODS, CURVE_METHODS = methods_for("surface"), methods_for("curve")
    CONSERVING_METHODS = conserving_methods()
    if isinstance(geom, trimesh.Scene):
        parts = {name: describe(g) for name, g in geom.geometry.items()}
        return {
            "kind": "scene",
            "meshes": len(parts),
            "names": list(parts),
            "vertices": sum(p["vertices"] for p in parts.values()),
            "faces": sum(p["faces"] for p in parts.values()),
            "nodes": len(geom.graph.nodes_geometry),
            "methods": list(SURFACE_METHODS),
            "conserving_methods": [m for m in SURFACE_METHODS if m in CONSERVING_METHODS],
            "note": "every mesh of the scene is smoothed on its own and written back "
                    "into the scene (nodes, names and transforms kept)",
        }
    if isinstance(geom, trimesh.Trimesh):
        info = {
            "kind": "surface",
            "vertices": int(len(geom.vertices)),
            "faces": int(len(geom.faces)),
        }
        problem = None
        try:
            adapter = MeshAdapter(geom)
            t = adapter.table
            info["welded_vertices"] = int(t.n_vertices)
            info["boundary_edges"] = int(t.boundary_edges.sum())
            info["non_manifold_edges"] = 0
            info["winding_consistent"] = True
        except ValueError as exc:
            problem = str(exc)
            info["winding_consistent"] = bool(geom.is_winding_consistent)
            edges = np.sort(geom.edges, axis=1)
            _, counts = np.unique(edges, axis=0, return_counts=True)
            info["non_manifold_edges"] = int(np.count_nonzero(counts > 2))
            info["boundary_edges"] = int(np.count_nonzero(counts == 1))
        info["bodies"] = int(geom.body_count)
        info["watertight"] = bool(geom.is_watertight)
        info["volume"] = float(geom.volume) if geom.is_watertight else None
        info["area"] = float(geom.area)
        if problem is None:
            info["methods"] = list(SURFACE_METHODS)
            info["conserving_methods"] = [m for m in SURFACE_METHODS if m in CONSERVING_METHODS]
            if info["boundary_edges"]:
                info["note"] = ("open surface: boundary vertices stay fixed and the signed "
                                "cone volume is conserved")
        else:
            info["methods"] = []
            info["conserving_methods"] = []
            info["problem"] = problem
        return info
    adapter = PathAdapter(geom)
    c = adapter.curves
    return {
        "kind": "curve",
        "vertices": int(len(geom.vertices)),
        "entities": int(len(geom.entities)),
        "closed_loops": int(c.closed.sum()),
        "open_curves": int((~c.closed).sum()),
        "points": int(c.n_points),
        "discretised": bool(adapter.discretised),
        "area": float(geom.area),
        "methods": list(CURVE_METHODS),
        "conserving_methods": [m for m in CURVE_METHODS if m in CONSERVING_METHODS],
    }


def _parts(geom):
    """World-space meshes of a scene (or the mesh itself)."""
    if isinstance(geom, trimesh.Scene):
        return list(geom.dump())
    return [geom]


def _closed(mesh):
    """Closed once coincident vertices (UV seams) are welded, as the smoothers see it."""
    if len(mesh.faces) == 0:
        return False
    inverse = np.asarray(weld_groups(mesh.vertices)[1])
    f = inverse[np.asarray(mesh.faces)]
    edges = np.sort(np.concatenate((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]])), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def crossing_loops(curves, points=None):
    """Indices of closed loops that cross or touch themselves (shapely's is_simple)."""
    P = curves.points if points is None else points
    closed = np.flatnonzero(curves.closed)
    if len(closed) == 0:
        return np.zeros(0, dtype=np.int64)
    sizes = curves.sizes[closed]
    idx = np.concatenate([np.arange(curves.offsets[c], curves.offsets[c + 1]) for c in closed])
    rings = shapely.linearrings(P[idx], indices=np.repeat(np.arange(len(closed)), sizes))
    return closed[~shapely.is_simple(rings)]


def measure(geom, like=None):
    """
    The conserved quantity and the roughness of a geometry.

    * a closed mesh: ``"volume"``, trimesh's ``Trimesh.volume``;
    * an open mesh (boundary fixed by the smoothers): ``"cone volume"``, the signed
      volume of the cones from a fixed ``apex`` (the centroid of the input's
      vertices) over the triangles, which the conserving methods keep.
      trimesh's own volume is given as ``trimesh_volume``: for an open surface it
      is taken about the centroid of the current triangles, which moves, so it is
      not conserved;
    * a scene: the same over its meshes in world coordinates;
    * a drawing: ``"area"`` (``Path2D.area``); ``"chord area"`` for open curves
      only; ``"signed area"`` (the sum of the loops' shoelace areas, which the
      smoothers keep) when a loop crosses itself, since its enclosed area is then
      not defined.

    Parameters
    ----------
    like : dict, optional
      The measure of the input: the same quantity and apex are used.

    Returns
    -------
    measure : dict
      ``quantity``, ``value``, ``roughness`` and, where they apply, ``apex``,
      ``trimesh_volume``, ``note``.
    """
    if isinstance(geom, (trimesh.Trimesh, trimesh.Scene)):
        parts = _parts(geom)
        rough = float(np.mean([checks.roughness(m) for m in parts]))
        closed = all(_closed(m) for m in parts)
        quantity = like["quantity"] if like else ("volume" if closed else "cone volume")
        out = {"quantity": quantity, "roughness": rough}
        total = float(sum(m.volume for m in parts))
        if quantity == "volume":
            out["value"] = total
            return out
        apex = (np.asarray(like["apex"]) if like else
                np.concatenate([m.vertices for m in parts]).mean(axis=0))
        # not trimesh's volume: for an open surface it is taken about the centroid of
        # the current triangles, an apex that moves with the vertices
        value = float(sum(checks.signed_volume(m.vertices, m.faces, apex) for m in parts))
        out.update({"value": value, "apex": [float(a) for a in apex],
                    "trimesh_volume": total,
                    "quantity_note": "open surface: the signed cone volume from `apex` is "
                                     "conserved; trimesh_volume is not"})
        return out
    curves = PathAdapter(geom).curves
    angles = [checks.turning_angles(curves.points[a:b], closed=bool(c))
              for a, b, c in zip(curves.offsets[:-1], curves.offsets[1:], curves.closed)]
    a = np.concatenate(angles) if angles else np.zeros(1)
    rough = float(np.degrees(a.mean())) if len(a) else 0.0
    out = {"roughness": rough}
    crossing = crossing_loops(curves)
    if like is not None:
        quantity = like["quantity"]
    elif len(crossing):
        quantity = "signed area"
    elif curves.closed.any():
        quantity = "area"
    else:
        quantity = "chord area"
    out["quantity"] = quantity
    if quantity == "signed area":
        out["value"] = float(curves.signed_areas()[curves.closed].sum())
    elif quantity == "area":
        out["value"] = float(geom.area)
    else:  # open curves only: the area between every curve and its chord
        out["value"] = float(np.abs(curves.signed_areas()).sum())
    if len(crossing):
        out["note"] = (f"loop {int(crossing[0])} crosses itself ({len(crossing)} such "
                       "loops): its enclosed area is not defined; the signed (shoelace) "
                       "area is what the smoothers keep")
    return out
