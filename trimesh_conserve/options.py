"""
The one place that validates every user option.

Each ``check_*`` takes what the user gave and returns the normalised value, or
raises a ``ValueError`` that names the option, what was received and what is
allowed. The smoothers, tables, schedules, kernels and the command line all call
these; none of them repeats a check.
"""

import importlib
import numbers

import numpy as np

__all__ = [
    "BACKENDS", "NON_MANIFOLD", "check_backend", "check_feature_angle", "check_indices",
    "check_non_manifold", "check_positive", "check_relax", "check_sweeps", "check_tol",
    "check_weights", "check_bool", "check_spacing", "check_origin", "check_outside",
    "check_taubin", "check_finite",
]

#: kernel backends
BACKENDS = ("auto", "numba", "numpy")
#: what to do with edges shared by more than two faces
NON_MANIFOLD = ("raise", "pin")


def check_backend(backend):
    """``backend`` is one of :data:`BACKENDS`."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"`backend` must be 'auto', 'numba' or 'numpy', got {backend!r}")
    return backend


def check_non_manifold(mode):
    """``non_manifold`` is ``"raise"`` or ``"pin"``."""
    if not isinstance(mode, str) or mode not in NON_MANIFOLD:
        raise ValueError(f"`non_manifold` must be 'raise' or 'pin', got {mode!r}")
    return mode


def check_relax(relax):
    """Under-relaxation factor omega in (0, 1] (thesis eq. 4.5)."""
    r = _number(relax, "relax")
    if not (0.0 < r <= 1.0):
        raise ValueError(f"`relax` must lie in (0, 1], got {relax!r}")
    return r


def check_sweeps(sweeps, auto=False):
    """A whole number of sweeps, >= 0 (or ``"auto"`` where ``auto`` allows it)."""
    if auto and isinstance(sweeps, str) and sweeps == "auto":
        return "auto"
    if isinstance(sweeps, bool) or not isinstance(sweeps, numbers.Integral) or sweeps < 0:
        also = ' or "auto"' if auto else ""
        raise ValueError(f"`sweeps` must be a whole number >= 0{also}, got {sweeps!r}")
    return int(sweeps)


def check_tol(tol):
    """A positive stopping tolerance, or None."""
    if tol is None:
        return None
    t = _number(tol, "tol")
    if not (t > 0.0):
        raise ValueError(f"`tol` must be a positive number or None, got {tol!r}")
    return t


def check_positive(value, name):
    """A finite number > 0."""
    v = _number(value, name)
    if not (v > 0.0):
        raise ValueError(f"`{name}` must be a positive number, got {value!r}")
    return v


def check_bool(value, name):
    """A plain boolean (True/False, or numpy's)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"`{name}` must be True or False, got {value!r}")
    return bool(value)


def check_feature_angle(angle):
    """A crease angle in (0, 180) degrees, or None."""
    if angle is None:
        return None
    a = _number(angle, "feature_angle")
    if not (0.0 < a < 180.0):
        raise ValueError(
            f"`feature_angle` must lie in (0, 180) degrees or be None, got {angle!r}")
    return a


def check_weights(weights, allowed, hint=""):
    """``weights`` is one of ``allowed``; ``hint`` is added to the message."""
    if not isinstance(weights, str) or weights not in allowed:
        choices = ", ".join(repr(w) for w in allowed)
        raise ValueError(f"`weights` must be one of {choices}, got {weights!r}{hint}")
    return weights


def check_indices(indices, n, what="fixed"):
    """
    Indices (or a boolean mask of length ``n``) as unique int64 indices in [0, n).

    Raises
    ------
    ValueError
      For a mask of the wrong length, a non-integer array or an index out of range.
    """
    idx = np.asarray(indices)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"`{what}` as a mask must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    if idx.size and not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"`{what}` must hold integer indices or be a boolean mask")
    if idx.shape == (n,) and n > 2 and idx.size and np.isin(idx, (0, 1)).all():
        raise ValueError(
            f"`{what}` is an integer array of length {n} holding only 0 and 1: that reads "
            f"as the indices {{0, 1}}, not as a mask; pass a mask as bool "
            f"(`{what}.astype(bool)`) or the indices themselves (`np.flatnonzero({what})`)")
    idx = idx.astype(np.int64, copy=False).ravel()
    if len(idx) and (idx.min() < 0 or idx.max() >= n):
        raise ValueError(
            f"`{what}` vertex indices must lie in [0, {n}), got [{idx.min()}, {idx.max()}]")
    return np.unique(idx)


def check_taubin(lamb, mu=None, pass_band=None, default_pass_band=0.1):
    """
    Taubin's two steps: ``mu`` from ``pass_band`` (``mu = 1 / (pass_band - 1 / lamb)``,
    thesis Note 2.2) unless given; ``mu < -lamb < 0`` is required.

    Returns
    -------
    lamb, mu : float
    """
    lamb = check_positive(lamb, "lamb")
    if mu is not None and pass_band is not None:
        raise ValueError("give `mu` or `pass_band`, not both")
    if mu is None:
        kpb = default_pass_band if pass_band is None else _number(pass_band, "pass_band")
        if not (kpb > 0.0):
            raise ValueError(f"`pass_band` must be > 0, got {pass_band!r}")
        if kpb * lamb >= 1.0:
            raise ValueError(
                f"Taubin smoothing needs mu < -lamb < 0: `pass_band` must be below "
                f"1/lamb = {1.0 / lamb:.6g}, got {pass_band!r} (the pass band is a small "
                "number such as 0.1)")
        mu = 1.0 / (kpb - 1.0 / lamb)
    mu = _number(mu, "mu")
    if not (mu < -lamb):
        raise ValueError(
            f"Taubin smoothing needs mu < -lamb < 0, got lamb={lamb}, mu={mu:.6g}; "
            "choose a smaller `pass_band` (k_PB < 1/lamb - ... ) or a more negative `mu`")
    return lamb, mu


def check_finite(array, what):
    """Coordinates without NaN or inf."""
    if not np.isfinite(array).all():
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise ValueError(
            f"{what} contain NaN or inf in {bad} rows: remove or repair them first "
            "(e.g. `mesh.remove_infinite_values()`)"
        )
    return array


_COUNT = {2: "two", 3: "three"}


def check_spacing(spacing, name="spacing", n=3):
    """``n`` positive finite numbers: the voxel (pixel) size along each axis."""
    what = _COUNT.get(n, str(n))
    try:
        s = np.asarray(spacing, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be {what} positive numbers, got {spacing!r}") from None
    if s.shape != (n,) or not np.all(np.isfinite(s)) or not np.all(s > 0):
        cell = "voxel" if n == 3 else "pixel"
        raise ValueError(f"`{name}` must be {what} positive finite numbers (the {cell} size "
                         f"along each axis), got {spacing!r}")
    return s


def check_origin(origin, n=3):
    """``n`` finite numbers: the corner of voxel (pixel) 0."""
    what = _COUNT.get(n, str(n))
    try:
        o = np.asarray(origin, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`origin` must be {what} numbers, got {origin!r}") from None
    if o.shape != (n,) or not np.all(np.isfinite(o)):
        raise ValueError(f"`origin` must be {what} finite numbers, got {origin!r}")
    return o


def check_outside(outside):
    """The label of what lies beyond a label grid: a whole number that fits in int64."""
    if (isinstance(outside, (bool, np.bool_))
            or not isinstance(outside, (numbers.Integral, np.integer))):
        raise ValueError(f"`outside` must be an integer label, got {outside!r}")
    value = int(outside)
    info = np.iinfo(np.int64)
    if not (info.min <= value <= info.max):
        raise ValueError(f"`outside` must fit in a 64-bit integer, got {outside!r}")
    return value


def _number(value, name):
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return v


def need(module, extra, what):
    """An optional dependency, imported; a missing one is a ValueError that names the
    extra bringing it (``pip install 'trimesh-conserve[extra]'``)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"{what} needs {module.split('.')[0]}: "
                         f"pip install 'trimesh-conserve[{extra}]'") from exc
