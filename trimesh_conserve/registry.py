"""
The method registry: which smoother class serves which method on which kind of
input. Ground floor: it imports nothing of the package, and the smoother classes
register themselves with it, beside their definition::

    @serves("volume-edge", "surface")
    class VolumeEdgeSmoother(_VolumeSmoother):
        ...

Keys are ``(method, kind)`` with ``kind`` one of :data:`KINDS`. Everything else is
derived from it: ``tc.METHODS`` (:func:`methods`), :func:`methods_for`, the
conserving methods (asked of each class's ``conserves``), the command line's
``--method`` choices, the method table of the documentation
(:func:`method_table`) and the "use one of ..." advice in error messages.
"""

__all__ = ["REGISTRY", "KINDS", "serves", "methods", "methods_for", "conserving_methods",
           "smoother_class", "check_method", "conserved_quantity", "wrong_kind", "default_method",
           "classes", "method_table"]

#: input kinds, with what the user passes for each
KINDS = {"surface": "a trimesh.Trimesh", "curve": "a trimesh.path.Path2D",
         "regions": "a trimesh.Trimesh with `regions`"}

#: (method, input kind) -> smoother class, in the order the classes registered
REGISTRY = {}

#: the default method for each input kind
_DEFAULTS = {"surface": "volume-edge", "curve": "area-edge", "regions": "volume-edge"}


def serves(method, *kinds):
    """
    Class decorator: register the class for ``method`` on every input kind of
    ``kinds`` (default: the class's own ``kinds``).

    Raises
    ------
    ValueError
      For an unknown kind, or a ``(method, kind)`` that another class serves.
    """
    def register(cls):
        for kind in kinds or cls.kinds:
            if kind not in KINDS:
                raise ValueError(f"unknown input kind {kind!r}: one of {', '.join(KINDS)}")
            other = REGISTRY.get((method, kind))
            if other is not None and other.__qualname__ != cls.__qualname__:
                raise ValueError(f"method {method!r} on {kind} is served by "
                                 f"{other.__name__} already, not {cls.__name__}")
            REGISTRY[(method, kind)] = cls
        return cls

    return register


def _unique(items):
    return tuple(dict.fromkeys(items))


def methods():
    """Every method name, in registry order."""
    return _unique(m for m, _ in REGISTRY)


def methods_for(kind):
    """Methods that serve an input kind, in registry order."""
    return tuple(m for (m, k) in REGISTRY if k == kind)


def conserving_methods():
    """Methods that conserve the enclosed volume or area exactly on every kind they serve."""
    return tuple(m for m in methods()
                 if all(cls.conserves for (n, _), cls in REGISTRY.items() if n == m))


def classes():
    """``{class name: class}`` of every registered smoother, in registry order."""
    return {cls.__name__: cls for cls in REGISTRY.values()}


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


def check_method(method):
    """``method`` is a registered method name.

    Raises
    ------
    ValueError
    """
    if not isinstance(method, str) or method not in methods():
        raise ValueError(f"unknown method {method!r}: choose one of {', '.join(methods())}")
    return method


def smoother_class(method, kind):
    """
    The smoother class that runs ``method`` on an input of ``kind``.

    Raises
    ------
    ValueError
      For an unknown method, or one that does not serve this kind of input.
    """
    check_method(method)
    cls = REGISTRY.get((method, kind))
    if cls is None:
        raise wrong_kind(method, kind)
    return cls


def method_table():
    """
    The method table of the documentation, as reStructuredText lines: one row per
    method and input kind, with its class, what it conserves and the first line of
    the class's docstring.
    """
    rows = [("method", "input", "class", "conserves", "what it does")]
    for (method, kind), cls in REGISTRY.items():
        doc = (cls.__doc__ or "").strip().split("\n\n")[0]
        summary = " ".join(doc.split())
        rows.append((f"``{method}``", kind, f":class:`{cls.__name__}`",
                     cls.conserves or "nothing", summary))
    out = [".. list-table::", "   :header-rows: 1", "   :widths: 12 8 20 8 52", ""]
    for row in rows:
        out.append(f"   * - {row[0]}")
        out.extend(f"     - {cell}" for cell in row[1:])
    return out
