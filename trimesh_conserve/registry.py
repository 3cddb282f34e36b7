"""
The method registry: the one place that knows which smoother class serves which
method on which kind of input.

Keys are ``(method, kind)`` with ``kind`` one of the input kinds of
:mod:`trimesh_conserve.geometry` (``"surface"``, ``"curve"``). Everything else is
derived from it: :data:`METHODS`, :data:`SURFACE_METHODS`, :data:`CURVE_METHODS`,
:data:`CONSERVING_METHODS`, the command line's ``--method`` choices, and the "use
one of ..." advice in error messages. What a method conserves is asked of its
class (``Smoother.conserves``).

To add a smoother: write its class (``method``, ``kinds``, ``conserves``,
``options``), then add one row per input kind it serves to ``REGISTRY``.
"""

from .geometry import KINDS, input_kind
from .regions import (
    RegionEdgeSmoother, RegionLaplacianSmoother, RegionNodeSmoother, RegionTaubinSmoother,
    RegionTsurSmoother,
)
from .smoothers import (
    AreaEdgeSmoother, AreaNodeSmoother, BilateralSmoother, GlobalLaplacianSmoother,
    LaplacianSmoother,
    TaubinSmoother, TsurSmoother, VolumeEdgeSmoother, VolumeNodeSmoother,
)

__all__ = ["REGISTRY", "METHODS", "SURFACE_METHODS", "CURVE_METHODS", "CONSERVING_METHODS",
           "smoother_class", "methods_for", "conserved_quantity", "wrong_kind",
           "default_method"]

#: (method, input kind) -> smoother class
REGISTRY = {
    ("laplacian", "surface"): LaplacianSmoother,
    ("laplacian", "curve"): LaplacianSmoother,
    ("taubin", "surface"): TaubinSmoother,
    ("taubin", "curve"): TaubinSmoother,
    ("global-laplacian", "surface"): GlobalLaplacianSmoother,
    ("global-laplacian", "curve"): GlobalLaplacianSmoother,
    ("area-node", "curve"): AreaNodeSmoother,
    ("area-edge", "curve"): AreaEdgeSmoother,
    ("volume-node", "surface"): VolumeNodeSmoother,
    ("volume-edge", "surface"): VolumeEdgeSmoother,
    ("tsur", "surface"): TsurSmoother,
    ("bilateral", "surface"): BilateralSmoother,
    # TSUR 2-D is the curve edge relaxation (thesis Alg 6 = Alg 3): one class
    ("tsur", "curve"): AreaEdgeSmoother,
    # multi-region interface meshes (a Trimesh with `regions=`)
    ("laplacian", "regions"): RegionLaplacianSmoother,
    ("taubin", "regions"): RegionTaubinSmoother,
    ("volume-node", "regions"): RegionNodeSmoother,
    ("volume-edge", "regions"): RegionEdgeSmoother,
    ("tsur", "regions"): RegionTsurSmoother,
}

#: the default method for each input kind
_DEFAULTS = {"surface": "volume-edge", "curve": "area-edge", "regions": "volume-edge"}


def methods_for(kind):
    """Methods that serve an input kind, in registry order."""
    return tuple(m for (m, k) in REGISTRY if k == kind)


def _unique(items):
    return tuple(dict.fromkeys(items))


#: every method name
METHODS = _unique(m for m, _ in REGISTRY)
#: methods that apply to meshes
SURFACE_METHODS = methods_for("surface")
#: methods that apply to curves
CURVE_METHODS = methods_for("curve")
#: methods that conserve the enclosed volume or area exactly on every kind they serve
CONSERVING_METHODS = tuple(
    m for m in METHODS if all(cls.conserves for (n, _), cls in REGISTRY.items() if n == m))


def default_method(kind):
    """The method ``tc.smooth`` uses for an input kind when none is given."""
    return _DEFAULTS[kind]


def conserved_quantity(method, kind):
    """``"volume"``, ``"area"`` or ``None``: what ``method`` keeps on ``kind``."""
    return REGISTRY[(method, kind)].conserves


def wrong_kind(smoother, kind):
    """
    The ValueError for a method or class that does not serve this input kind.

    Parameters
    ----------
    smoother : str or Smoother subclass
      A method name, or the class a user constructed directly.
    kind : str
      The input kind that was given.
    """
    method = smoother if isinstance(smoother, str) else smoother.method
    serving = REGISTRY.get((method, kind))
    given = KINDS.get(kind, kind)
    if serving is not None and not isinstance(smoother, str):
        return ValueError(
            f"{smoother.__name__} works on {_kinds_text(smoother.kinds)}, not {given}; "
            f"for {given} method {method!r} is {serving.__name__}: call "
            f"`tc.smooth(obj, method={method!r})` or `tc.{serving.__name__}(obj)`")
    if isinstance(smoother, str):
        served = [k for (m, k) in REGISTRY if m == method]
        subject = f"method {method!r} smooths {_kinds_text(served)}"
    else:
        subject = f"{smoother.__name__} works on {_kinds_text(smoother.kinds)}"
    return ValueError(f"{subject}, not {given}: for {given} use one of the methods "
                      f"{', '.join(methods_for(kind))}")


def _kinds_text(kinds):
    return " or ".join(f"{KINDS[k]}" for k in kinds)


def smoother_class(method, obj, kind=None):
    """
    The smoother class that runs ``method`` on ``obj``.

    Raises
    ------
    ValueError
      For an unknown method, or one that does not serve this kind of input.
    """
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    kind = kind or input_kind(obj)
    cls = REGISTRY.get((method, kind))
    if cls is None:
        raise wrong_kind(method, kind)
    return cls
