"""
Compiled kernels (numba) and their numpy twins, one pair of modules per layer.

=========  ======================  ======================  ==============================
layer      compiled                numpy twin              used by
=========  ======================  ======================  ==============================
tables     ``tables_numba``        ``tables_numpy``        the tables, region geometry
colour     ``colour_numba``        ``colour_numpy``        :mod:`trimesh_conserve.schedule`
guard      ``guard_numba``         ``guard_numpy``         the surface sweeps
apart      ``apart_numba``         ``apart_numpy``         the region guard's crossing check
surface    ``surface_numba``       ``surface_numpy``       volume-conserving smoothers
curve      ``curve_numba``         ``curve_numpy``         area-conserving smoothers
potts      ``potts_numba``         ``potts_numpy``         :mod:`trimesh_conserve.potts`
bilateral  ``bilateral_numba``     ``bilateral_numpy``     the bilateral denoiser
regions    ``regions_numba``       ``regions_numpy``       the multi-region smoothers
plane      ``plane_numba``         ``plane_numpy``         the junctions of region maps
=========  ======================  ======================  ==============================

``tolerances`` holds the tolerances both twins share, ``_batch`` the batching of
the numpy twins.

Nothing here imports the tables, the schedules, the geometries or the smoothers:
only the ground floor (``options``, ``arrays``).

``get_backend(name)`` returns the sweep functions of one backend (surface sweeps,
curve sweeps, guard references, bilateral targets and measures, region sweeps) as one
:class:`Backend`:
``"numba"`` (compiled, each independent batch in parallel), ``"numpy"`` (vectorised
per batch) or ``"auto"`` (numba when it imports, else numpy). Both have the same
functions with the same signatures and give the same results up to round-off.
"""

import contextlib
import hashlib
import importlib
import os

from ..options import check_backend

__all__ = ["get_backend", "have_numba", "layer", "Backend", "SERIAL_BELOW"]

#: below this many points a compiled sweep runs on the calling thread only: waking
#: a team of (OpenMP) threads for a few microseconds of work per batch costs more
#: than the work, and on a busy machine their spinning costs 100x (a 642-vertex
#: sweep: 0.5 ms on one thread, 190 ms on two with the cores taken)
SERIAL_BELOW = 16384

_LAYERS = ("tables", "colour", "guard", "apart", "surface", "curve", "potts", "bilateral", "rows",
           "regions", "plane")
#: the layers whose functions a Backend carries
_SWEEP_LAYERS = ("guard", "apart", "surface", "curve", "bilateral", "regions", "plane")

_numba_error = None
_checked = False


def have_numba():
    """True when the compiled kernels can be used."""
    global _numba_error, _checked
    if not _checked:
        _checked = True
        try:
            import numba  # noqa: F401  (optional: the numpy twins run without it)
        except Exception as exc:  # numba missing or broken on this platform
            _numba_error = exc
    return _numba_error is None


def _resolve(backend):
    backend = check_backend(backend)
    if backend == "auto":
        return "numba" if have_numba() else "numpy"
    if backend == "numba" and not have_numba():
        raise ValueError(
            f"backend='numba' was asked for but numba cannot be imported ({_numba_error}); "
            "install numba or use backend='numpy'")
    return backend


_cache_checked = False


def _refresh_compiled_cache(here=None):
    """
    Drop the compiled kernels cached next to these modules when any compiled module
    changed. numba checks only the file of the function it caches, but the kernels
    inline helpers from other modules (the guard into the surface sweeps): after an
    upgrade or an edit of a helper alone, the cached kernel would still run the old
    helper. A digest of all ``*_numba.py`` files and of the shared ``tolerances.py``
    (compile-time constants of the kernels), kept beside the cache, tells.
    Nothing happens where the folder cannot be written (numba then caches elsewhere
    or not at all).
    """
    if here is None:
        here = os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.sha256()
    for fname in sorted(os.listdir(here)):
        if fname.endswith("_numba.py") or fname == "tolerances.py":
            with open(os.path.join(here, fname), "rb") as fh:
                digest.update(fname.encode() + b"\0" + fh.read())
    mark = digest.hexdigest()
    cache = os.path.join(here, "__pycache__")
    stamp = os.path.join(cache, "kernels.digest")
    try:
        with open(stamp) as fh:
            if fh.read().strip() == mark:
                return
    except OSError:
        pass
    try:
        os.makedirs(cache, exist_ok=True)
        for fname in os.listdir(cache):
            if fname.endswith((".nbi", ".nbc")):
                os.remove(os.path.join(cache, fname))
        tmp = f"{stamp}.{os.getpid()}"
        with open(tmp, "w") as fh:
            fh.write(mark)
        os.replace(tmp, stamp)
    except OSError:  # no cache folder yet, or not ours to write
        pass


def layer(name, backend="auto"):
    """
    The kernel module of one layer for a backend.

    Parameters
    ----------
    name : {"tables", "colour", "guard", "surface", "curve", "potts", "bilateral", "rows",
            "regions", "plane"}
    backend : {"auto", "numba", "numpy"}
    """
    if name not in _LAYERS:
        raise ValueError(f"unknown kernel layer {name!r}: one of {', '.join(_LAYERS)}")
    resolved = _resolve(backend)
    global _cache_checked
    if resolved == "numba" and not _cache_checked:
        _cache_checked = True
        _refresh_compiled_cache()
    return importlib.import_module(f"{__name__}.{name}_{resolved}")


class Backend:
    """
    The sweep functions of one backend: every name in the ``__all__`` of its guard,
    surface, curve, bilateral and regions modules, as attributes.

    Attributes
    ----------
    name : {"numba", "numpy"}
    """

    def __init__(self, name):
        self.name = name
        for part in _SWEEP_LAYERS:
            module = layer(part, name)
            for func in module.__all__:
                setattr(self, func, getattr(module, func))

    def __repr__(self):
        return f"Backend({self.name!r})"

    @contextlib.contextmanager
    def threads_for(self, n_points):
        """Run the compiled sweeps on one thread for a small problem (``SERIAL_BELOW``)."""
        if self.name != "numba" or n_points >= SERIAL_BELOW:
            yield
            return
        import numba  # only the compiled backend gets here

        before = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            yield
        finally:
            numba.set_num_threads(before)


_backends = {}


def get_backend(name="auto"):
    """
    The sweep functions for a backend name.

    Parameters
    ----------
    name : {"auto", "numba", "numpy"}

    Returns
    -------
    backend : Backend

    Raises
    ------
    ValueError
      For another name, or ``"numba"`` when numba cannot be imported.
    """
    resolved = _resolve(name)
    if resolved not in _backends:
        _backends[resolved] = Backend(resolved)
    return _backends[resolved]
