"""
The one-off entry point ``smooth`` and the method registry.
"""

import inspect

import trimesh

from .checks import not_a_geometry
from .smoothers import (
    AreaEdgeSmoother, AreaNodeSmoother, GlobalLaplacianSmoother, LaplacianSmoother,
    TaubinSmoother, TsurSmoother, VolumeEdgeSmoother, VolumeNodeSmoother,
)
from .smoothers.base import _is_path2d
from .tables import CurveTable

__all__ = ["smooth", "METHODS", "SURFACE_METHODS", "CURVE_METHODS", "smoother_class",
           "register"]

#: method name -> (class for surfaces or None, class for curves or None)
_REGISTRY = {
    "laplacian": (LaplacianSmoother, LaplacianSmoother),
    "taubin": (TaubinSmoother, TaubinSmoother),
    "global-laplacian": (GlobalLaplacianSmoother, GlobalLaplacianSmoother),
    "area-node": (None, AreaNodeSmoother),
    "area-edge": (None, AreaEdgeSmoother),
    "volume-node": (VolumeNodeSmoother, None),
    "volume-edge": (VolumeEdgeSmoother, None),
    # TSUR 2-D is the curve edge relaxation (thesis Alg 6 = Alg 3)
    "tsur": (TsurSmoother, AreaEdgeSmoother),
}

#: every method name
METHODS = tuple(_REGISTRY)
#: methods that apply to meshes
SURFACE_METHODS = tuple(m for m, (s, _) in _REGISTRY.items() if s is not None)
#: methods that apply to curves
CURVE_METHODS = tuple(m for m, (_, c) in _REGISTRY.items() if c is not None)
#: methods that conserve volume or area exactly
CONSERVING_METHODS = ("area-node", "area-edge", "volume-node", "volume-edge", "tsur")


def _kind(obj):
    if isinstance(obj, trimesh.Trimesh):
        return "surface"
    if _is_path2d(obj) or isinstance(obj, CurveTable):
        return "curve"
    raise not_a_geometry(obj)


def smoother_class(method, obj):
    """The smoother class that runs ``method`` on ``obj``."""
    if method not in _REGISTRY:
        raise ValueError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    kind = _kind(obj)
    cls = _REGISTRY[method][0 if kind == "surface" else 1]
    if cls is None:
        if kind == "surface":
            raise ValueError(
                f"method {method!r} smooths curves (Path2D), not meshes: use one of "
                f"{', '.join(SURFACE_METHODS)}")
        raise ValueError(
            f"method {method!r} smooths meshes (Trimesh), not curves: use one of "
            f"{', '.join(CURVE_METHODS)}")
    return cls


def _options(cls):
    sig = inspect.signature(cls.__init__)
    names = {p for p in sig.parameters if p not in ("self", "geometry", "kwargs")}
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        # subclasses that forward **kwargs take the options of the volume base class
        for base in cls.__mro__[1:]:
            if "__init__" in vars(base):
                names |= _options(base)
                break
    return names


def make_smoother(obj, method=None, **options):
    """Build the smoother for ``method`` on ``obj`` (default method by type)."""
    if method is None:
        method = "volume-edge" if _kind(obj) == "surface" else "area-edge"
    cls = smoother_class(method, obj)
    allowed = _options(cls)
    given = {k: v for k, v in options.items() if v is not None}
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise ValueError(
            f"method {method!r} takes no option {', '.join(map(repr, unknown))}; "
            f"its options are: {', '.join(sorted(allowed))}")
    return cls(obj, **given)


def smooth(obj, method=None, sweeps=10, tol=None, progress=False, **options):
    """
    Smooth a mesh or a 2-D path and return a new object.

    Parameters
    ----------
    obj : trimesh.Trimesh or trimesh.path.Path2D
      Not modified.
    method : str, optional
      One of :data:`METHODS`; default ``"volume-edge"`` for meshes and ``"area-edge"``
      for paths.
    sweeps : int
      Number of sweeps (every local operation once per sweep).
    tol : float, optional
      Stop early when the largest move of a sweep is below ``tol`` times the mean
      edge length.
    progress : bool
      Show a progress bar (tqdm) over the sweeps.
    **options
      Options of the method's smoother class: ``relax``, ``fixed``,
      ``feature_angle``, ``guard``, ``backend`` for the conserving methods; ``lamb``,
      ``weights``, ``mu``, ``pass_band``, ... for the baselines. ``None`` means the
      default.

    Returns
    -------
    out : trimesh.Trimesh or trimesh.path.Path2D

    Examples
    --------
    >>> import trimesh, trimesh_conserve as tc
    >>> m = trimesh.creation.box().subdivide().subdivide()
    >>> out = tc.smooth(m, "volume-edge", sweeps=10)
    >>> bool(abs(out.volume - m.volume) < 1e-12 * m.volume)
    True
    """
    s = make_smoother(obj, method, **options)
    s.run(sweeps=sweeps, tol=tol, progress=progress)
    return s.result()


def _trimesh_smooth_conserving(self, method="volume-edge", sweeps=10, **options):
    """
    Smooth this mesh without changing its volume (trimesh_conserve).

    Returns a new Trimesh; this mesh is not modified. Same as
    ``trimesh_conserve.smooth(mesh, method, sweeps, **options)``.
    """
    return smooth(self, method=method, sweeps=sweeps, **options)


def _path_smooth_conserving(self, method="area-edge", sweeps=10, **options):
    """
    Smooth this path without changing the area of any loop (trimesh_conserve).

    Returns a new Path2D; this path is not modified. Same as
    ``trimesh_conserve.smooth(path, method, sweeps, **options)``.
    """
    return smooth(self, method=method, sweeps=sweeps, **options)


def register():
    """
    Add ``smooth_conserving`` to ``trimesh.Trimesh`` and ``trimesh.path.Path2D``.

    Called on import. Nothing of trimesh's own is replaced: if trimesh ever defines an
    attribute of that name, it is left alone.
    """
    done = []
    targets = [(trimesh.Trimesh, _trimesh_smooth_conserving)]
    try:
        from trimesh.path import Path2D

        targets.append((Path2D, _path_smooth_conserving))
    except Exception:  # pragma: no cover - trimesh.path needs networkx
        pass
    for cls, func in targets:
        current = getattr(cls, "smooth_conserving", None)
        if current is None or getattr(current, "__module__", None) == __name__:
            cls.smooth_conserving = func
            done.append(cls)
    return done
