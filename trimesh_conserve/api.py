"""
The one-off entry point ``smooth`` and the ``smooth_conserving`` methods that
trimesh objects get on import. Which class serves which method is the registry's
business (:mod:`trimesh_conserve.registry`).
"""

import inspect

import trimesh
from trimesh.path import Path2D

from .choice import choose_with_filter
from .geometry import input_kind
from .regions.plane import RegionPathAdapter
from .registry import check_method, default_method, smoother_class

__all__ = ["smooth", "smooth_scene", "make_smoother", "default_sweeps", "register"]


def make_smoother(obj, method=None, **options):
    """
    Build the smoother for ``method`` on ``obj`` from a dict of options (the form
    the command line and the batch runner hold them in). ``None`` values mean the
    method's default; an option the method's class does not take raises.
    """
    if isinstance(obj, trimesh.Scene):
        raise ValueError("a trimesh.Scene holds several meshes: use `tc.smooth(scene)` or "
                         "`smooth_scene`, or smooth one mesh (`scene.geometry[name]`)")
    kind = "regions" if options.get("regions") is not None else None
    if kind and isinstance(obj, Path2D):
        # a region map of the plane: one curve per chain, junctions held
        outside = options.pop("outside", None)
        obj = RegionPathAdapter(obj, options.pop("regions"), -1 if outside is None else outside)
        kind = None
    if kind and not isinstance(obj, trimesh.Trimesh):
        raise ValueError(f"`regions` label the faces of a trimesh.Trimesh or the entities "
                         f"of a Path2D, not the parts of a {type(obj).__name__}")
    choice = None
    if method is None:
        if kind is None and input_kind(obj) == "surface":
            method, sweeps, reason, found = choose_with_filter(obj)
            given = {k for k, v in options.items() if v is not None}
            other = sorted(given - set(smoother_class(method, "surface").options))
            takes = [m for m in ("lowpass", "bilateral", "volume-edge")
                     if other and not given - set(smoother_class(m, "surface").options)]
            if takes:
                # options of another method (bilateral's sigma, volume-edge's
                # feature_angle): it is what was meant
                method = takes[0]
                sweeps = 10 if method == "volume-edge" else "auto"
                reason = (f"{method}, {sweeps} sweeps: the options given "
                          f"({', '.join(other)}) are {method}'s")
            elif not given & set(found):  # the filter the choice found, unless one is given
                options = {**found, **{k: v for k, v in options.items() if v is not None}}
            choice = {"method": method, "sweeps": sweeps, "reason": reason}
        else:
            method = default_method(kind or input_kind(obj))
    cls = smoother_class(check_method(method), kind or input_kind(obj))
    given = {k: v for k, v in options.items() if v is not None}
    unknown = sorted(set(given) - set(cls.options))
    if unknown:
        raise ValueError(
            f"method {method!r} takes no option {', '.join(map(repr, unknown))}; "
            f"its options are: {', '.join(sorted(cls.options))}")
    s = cls(obj, **given)
    s.choice = choice
    return s


def smooth(obj, method=None, *, sweeps=None, tol=None, progress=False, relax=None,
           weights=None, fixed=None, feature_angle=None, guard=None, backend=None,
           weld=None, non_manifold=None, lamb=None, mu=None, pass_band=None,
           laplacian_weight=None, barycenter_weight=None, anchor_weight=None,
           regions=None, outside=None, lamb_line=None, sigma=None, monotone=None,
           fix_junctions=None, degree=None, target_passes=None):
    """
    Smooth a mesh or a 2-D path and return a new object.

    Parameters
    ----------
    obj : trimesh.Trimesh or trimesh.path.Path2D
      Not modified.
    method : str, optional
      One of :data:`METHODS`. Without it a mesh gets what :func:`choose_method`
      picks from the mesh itself: ``"volume-edge"`` for voxel and label staircases,
      the denoiser ``"lowpass"`` with ``sweeps="auto"`` for smooth noisy surfaces,
      ``"bilateral"`` with ``sweeps="auto"`` for the rest (creases; a clean mesh
      then stays nearly as it is); a path gets ``"area-edge"``, a region mesh
      ``"volume-edge"``.
    sweeps : int or "auto", optional
      Number of sweeps (every local operation once per sweep); ``"auto"`` (meshes,
      volume-conserving methods) sweeps until the surface has moved by the noise
      level estimated from the input (:func:`noise_level`, :meth:`Smoother.run`).
      Default: what the chosen method comes with when the method was picked, else 10.
    tol : float, optional
      Stop early when a sweep lowers the roughness by less than ``tol`` times
      itself (or raises it), or moves no point by more than ``tol`` times the mean
      edge length (see :meth:`Smoother.run`).
    progress : bool
      Show a progress bar (tqdm) over the sweeps.
    relax, weights, fixed, feature_angle, guard, backend, weld, non_manifold, monotone
      Options of the conserving smoothers (see :class:`VolumeEdgeSmoother`;
      the curve methods take ``fixed``, ``relax``, ``guard`` and ``backend``).
    lamb, mu, pass_band, laplacian_weight, barycenter_weight, anchor_weight
      Options of the baselines (:class:`LaplacianSmoother`, :class:`TaubinSmoother`,
      :class:`GlobalLaplacianSmoother`).
    degree, pass_band
      The low-pass filter of ``lowpass`` (:class:`LowpassSmoother`; ``"auto"`` by
      default: chosen by cross-validation).
    regions, outside, lamb_line
      A multi-region interface mesh: ``regions`` (F, 2) is the ``(front, back)`` label
      pair of every face (:func:`interfaces_from_labels`), ``outside`` the label beyond
      the grid. Methods ``volume-edge`` (default) and ``volume-node`` keep every
      region's volume exactly; ``laplacian`` and ``taubin`` (with ``lamb_line``, the
      step of triple-line vertices) smooth as DREAM.3D does, conserving nothing.
      With a Path2D, ``regions`` (E, 2) is the ``(left, right)`` pair of every entity
      of a region map (:func:`interfaces_from_labels` of a 2-D image): ``area-edge``,
      ``tsur`` and ``area-node`` keep every region's area exactly, border points
      slide along the border and image corners stay; ``laplacian`` and ``taubin``
      are the baselines (their junctions stay).
    target_passes
      ``volume-edge`` with ``regions`` (a region mesh): the pairs of a sweep move toward
      the positions after this many passes of the region Laplacian (default 6; 0:
      each class's own targets; see :class:`RegionEdgeSmoother`).
    fix_junctions
      Region maps (a Path2D with ``regions``): hold the triple junctions fixed. By
      default they move, each paired with a chain neighbour so that all three
      regions keep their areas exactly (:mod:`trimesh_conserve.regions.pairs`).
    sigma
      Range of the normal weights of ``method="bilateral"``
      (:class:`BilateralSmoother`), the feature-preserving denoiser.

      ``None`` means the method's default. An option that the method does not
      take raises a ``ValueError`` listing the ones it does.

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
    options = dict(
        relax=relax, weights=weights, fixed=fixed, feature_angle=feature_angle,
        guard=guard, backend=backend, weld=weld, non_manifold=non_manifold, lamb=lamb, mu=mu,
        pass_band=pass_band, laplacian_weight=laplacian_weight,
        barycenter_weight=barycenter_weight, anchor_weight=anchor_weight, regions=regions,
        outside=outside, lamb_line=lamb_line, sigma=sigma, monotone=monotone,
        fix_junctions=fix_junctions, degree=degree, target_passes=target_passes)
    if isinstance(obj, trimesh.Scene):
        if fixed is not None:
            raise ValueError("`fixed` indexes one mesh's vertices: smooth the scene's "
                             "meshes one by one to pin vertices")
        return smooth_scene(obj, method, sweeps=sweeps, tol=tol, progress=progress,
                            **options)[0]
    s = make_smoother(obj, method, **options)
    s.run(sweeps=default_sweeps(s, sweeps), tol=tol, progress=progress)
    return s.result()


def default_sweeps(smoother, sweeps):
    """``sweeps`` as given, or the picked method's (``smoother.choice``), or 10."""
    if sweeps is not None:
        return sweeps
    choice = getattr(smoother, "choice", None)
    return choice["sweeps"] if choice else 10


def smooth_scene(scene, method=None, *, sweeps=None, tol=None, progress=False, **options):
    """
    Smooth every mesh of a ``trimesh.Scene`` on its own, in its own coordinates.

    Nodes, names, transforms and visuals are kept; a mesh instanced by several
    nodes is smoothed once. Each mesh keeps its own volume, so the scene's total
    does too.

    Returns
    -------
    scene : trimesh.Scene
      A new scene.
    smoothers : dict
      ``{geometry name: smoother}``, with their histories.
    """
    if not any(isinstance(g, trimesh.Trimesh) for g in scene.geometry.values()):
        raise ValueError("the scene holds no meshes: there is nothing to smooth")
    out = scene.copy()
    smoothers = {}
    for name, geom in scene.geometry.items():
        if not isinstance(geom, trimesh.Trimesh):
            raise ValueError(f"the scene's geometry {name!r} is a {type(geom).__name__}, "
                             "not a mesh: only meshes can be smoothed in a scene")
        s = make_smoother(geom, method, **options)
        s.run(sweeps=default_sweeps(s, sweeps), tol=tol, progress=progress)
        smoothers[name] = s
        out.geometry[name] = s.result()
    return out, smoothers


def _trimesh_smooth_conserving(self, method=None, **options):
    """
    Smooth this mesh without changing its volume (trimesh_conserve).

    Returns a new Trimesh; this mesh is not modified. The same as
    ``trimesh_conserve.smooth(mesh, method, **options)``, with the same keyword-only
    options (``sweeps``, ``tol``, ``relax``, ``fixed``, ``feature_angle``, ...).
    """
    return smooth(self, method, **options)


def _path_smooth_conserving(self, method="area-edge", **options):
    """
    Smooth this path without changing the area of any loop (trimesh_conserve).

    Returns a new Path2D; this path is not modified. The same as
    ``trimesh_conserve.smooth(path, method, **options)``, with the same keyword-only
    options (``sweeps``, ``tol``, ``relax``, ``fixed``, ``guard``, ``backend``).
    """
    return smooth(self, method, **options)


def _delegate_signature(func, default_method):
    """Show ``smooth``'s explicit options in ``help(mesh.smooth_conserving)``."""
    params = list(inspect.signature(smooth).parameters.values())
    self_param = inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)
    params = [self_param, params[1].replace(default=default_method)] + params[2:]
    func.__signature__ = inspect.Signature(params)


_delegate_signature(_trimesh_smooth_conserving, None)
_delegate_signature(_path_smooth_conserving, "area-edge")


def register():
    """
    Add ``smooth_conserving`` to ``trimesh.Trimesh`` and ``trimesh.path.Path2D``.

    Called on import. Nothing of trimesh's own is replaced: if trimesh ever defines an
    attribute of that name, it is left alone.
    """
    done = []
    targets = [(trimesh.Trimesh, _trimesh_smooth_conserving),
               (Path2D, _path_smooth_conserving)]
    for cls, func in targets:
        current = getattr(cls, "smooth_conserving", None)
        if current is None or getattr(current, "__module__", None) == __name__:
            cls.smooth_conserving = func
            done.append(cls)
    return done
