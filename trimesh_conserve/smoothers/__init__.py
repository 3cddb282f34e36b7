"""
One module per family of smoothers; see :mod:`trimesh_conserve.api` for ``smooth``.

Every module of this package is imported here, the known families first (their
order is the order of ``tc.METHODS``), then any other module found beside them,
alphabetically. A smoother class registers itself with ``@serves(method, kind)``
(:mod:`trimesh_conserve.registry`) beside its definition, so a new smoother is one
new module here (or one class in a family module): it is then in ``tc.METHODS``,
the command line's ``--method`` choices, the documentation's method table and, by
its class name, in ``tc``.
"""

import importlib
import pkgutil

from ..registry import classes

#: the family modules, in the order of the method table
FAMILIES = ("laplacian", "area", "volume", "bilateral", "lowpass", "regions")

_found = sorted(m.name for m in pkgutil.iter_modules(__path__)
                if not m.name.startswith("_") and m.name != "base")
for _name in FAMILIES + tuple(n for n in _found if n not in FAMILIES):
    importlib.import_module(f"{__name__}.{_name}")

from .area import smooth_polygon_3d  # noqa: E402  (after the families, for their order)
from .base import Smoother  # noqa: E402

#: every registered smoother class by name
CLASSES = classes()
globals().update(CLASSES)

__all__ = ["Smoother", "smooth_polygon_3d", "FAMILIES", "CLASSES", *CLASSES]
