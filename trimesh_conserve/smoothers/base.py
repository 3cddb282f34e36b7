"""
What every smoother shares: the sweep loop, the history and the output.

A smoother precomputes once in its constructor (its geometry from
:mod:`trimesh_conserve.geometry`, then its schedules), ``sweep()`` does one sweep,
``run(sweeps, tol)`` loops and records one history entry per sweep, and
``to_trimesh()`` / ``to_path2d()`` write a new object. The input is never modified.

A smoother class declares, as class attributes, the ``method`` name it is
registered under, the input ``kinds`` it works on, what it ``conserves`` (``"volume"``,
``"area"`` or ``None``) and the keyword ``options`` its constructor takes.
"""

import time

import numpy as np

from ..geometry import make_geometry
from ..kernels import get_backend
from ..noise import AUTO_MAX_SWEEPS
from ..options import check_sweeps, check_tol

__all__ = ["Smoother"]

#: a sweep "raises" the roughness when it grows by more than this, relatively
_RAISED = 1e-9


class Smoother:
    """
    Base class: the sweep loop and the history.

    Subclasses set the class attributes below, build in ``__init__`` (calling
    ``_setup`` first and ``_start`` last) and implement ``_sweep()``, which moves
    ``self.geometry.positions`` in place and returns ``(max_move, rejected)``.

    Attributes
    ----------
    history : list of dict
      One entry per sweep: ``sweep``, ``volume`` or ``area`` (for curves the sum of the
      curves' signed areas), ``drift`` (relative change of the conserved quantity
      since the start; for curves the largest over the curves), ``max_move``,
      ``rejected`` (moves the guard refused) and ``seconds``.
    """

    #: name in the registry (:data:`trimesh_conserve.METHODS`)
    method = None
    #: input kinds this class works on: "surface", "curve"
    kinds = ()
    #: what the class keeps exactly: "volume", "area" or None
    conserves = None
    #: keyword options of the constructor (what ``tc.smooth`` accepts for it)
    options = ()
    #: undo a sweep that raises the roughness, and stop (set by the constructor)
    monotone = False
    #: True once a sweep was undone by ``monotone``: later sweeps move nothing
    converged = False

    def _setup(self, geometry, *, fixed, feature_angle, backend, weld=True,
               non_manifold="raise"):
        """Build the geometry and pick the kernels; called first by every constructor."""
        self.geometry = make_geometry(
            geometry, type(self), fixed=fixed, feature_angle=feature_angle, weld=weld,
            non_manifold=non_manifold)
        self.kernels = get_backend(backend)  # checks the name
        self.backend = self.kernels.name
        self.history = []
        self._rough = None

    def _start(self):
        """Record the conserved quantity at the start; called last by every constructor."""
        with self.kernels.threads_for(self.geometry.n_points):
            self._q0 = self._quantity()

    # -- the conserved quantity
    def _quantity(self):
        return self.geometry.quantity(self.kernels)

    def roughness(self):
        """Roughness of the current positions (mean dihedral or turning angle, degrees)."""
        return self.geometry.roughness()

    def _drift(self, q):
        q0 = self._q0
        if np.ndim(q0) == 0:
            return float(abs(q - q0) / abs(q0)) if q0 != 0 else float(abs(q - q0))
        q0 = np.asarray(q0)
        scale = np.where(q0 != 0, np.abs(q0), 1.0)
        return float(np.max(np.abs(np.asarray(q) - q0) / scale)) if len(q0) else 0.0

    @property
    def positions(self):
        """Current positions (welded vertices or curve points) in world coordinates."""
        return self.geometry.absolute()

    def _stuck(self, entry):
        """Whether a run ends after the sweep of ``entry``: it was undone and put
        nothing on hold, so the next sweep would be the same."""
        return bool(entry.get("undone")) and not entry.get("held")

    def sweep(self):
        """
        One sweep: every operation once.

        Returns
        -------
        entry : dict
          The history entry of this sweep.
        """
        undone = False
        with self.kernels.threads_for(self.geometry.n_points):
            t0 = time.perf_counter()
            if self.converged:
                max_move, rejected = 0.0, 0
            elif self.monotone:
                if self._rough is None:
                    self._rough = self.roughness()
                saved = self.geometry.positions.copy()
                max_move, rejected = self._sweep()
                rough = self.roughness()
                if rough > self._rough * (1.0 + _RAISED):  # rougher: undo it, exactly
                    self.geometry.positions[...] = saved
                    max_move, undone, self.converged = 0.0, True, True
                else:
                    self._rough = rough
            else:
                max_move, rejected = self._sweep()
            seconds = time.perf_counter() - t0
            q = self._quantity()
        entry = {
            "sweep": len(self.history) + 1,
            self.geometry.quantity_name: float(np.sum(q)),
            "drift": self._drift(q),
            "max_move": float(max_move),
            "rejected": int(rejected),
            "seconds": seconds,
        }
        if self.monotone:
            entry["roughness"] = self._rough
            entry["undone"] = undone
        self.history.append(entry)
        return entry

    def run(self, sweeps=10, tol=None, progress=False, callback=None):
        """
        Sweep ``sweeps`` times, or until the smoothing has converged to ``tol``,
        whichever comes first.

        Converged means: a sweep lowered the roughness (mean dihedral angle of a
        mesh, mean turning angle of curves) by less than ``tol`` times itself, or
        raised it, or its largest move fell below ``tol`` times the initial mean
        edge length. The edge relaxations never settle in the largest move on a
        curved surface (each operation trades a Laplacian move for a volume-restoring
        shift, so points keep drifting by about 1e-3 edge lengths), but the
        roughness does settle; with ``tol`` every entry of ``history`` also holds
        ``roughness``, which costs one pass over the edges per sweep.

        With ``sweeps="auto"`` (mesh smoothers that conserve volume), the run
        stops by the discrepancy principle: once the root-mean-square displacement
        of the movable vertices along their input normals has reached the noise
        level estimated from the input (:func:`trimesh_conserve.noise_level`), or
        after ``AUTO_MAX_SWEEPS`` sweeps. A clean mesh has a low noise level and
        stops at once. Each history entry then holds ``displacement``.

        Parameters
        ----------
        sweeps : int or "auto"
        tol : float, optional
        progress : bool
          Show a progress bar (tqdm).
        callback : callable, optional
          Called as ``callback(entry, smoother)`` after every sweep; it may add keys to
          the history entry, and it stops the run by returning True (a bool or a numpy
          bool; anything else, None included, goes on).

        Returns
        -------
        self
        """
        sweeps = check_sweeps(sweeps, auto=True)
        tol = check_tol(tol)
        target = None
        if sweeps == "auto":
            if not hasattr(self, "noise_level"):
                raise ValueError(
                    f"sweeps='auto' stops by the noise level of a mesh; method "
                    f"{self.method!r} on this input has no such rule: give a number of sweeps")
            target = self.noise_level()
            sweeps = AUTO_MAX_SWEEPS
        limit = None if tol is None else tol * self.geometry.mean_edge_length
        bar = None
        if progress and sweeps > 1:
            from tqdm.auto import tqdm  # imported only when a bar is shown: start-up time

            bar = tqdm(total=sweeps, desc=self.method, unit="sweep", leave=False)
        rough = self.roughness() if tol is not None else None
        try:
            for _ in range(sweeps):
                if self.converged:
                    break
                entry = self.sweep()
                if self._stuck(entry):
                    break
                if target is not None:
                    entry["displacement"] = self.normal_displacement()
                if tol is not None:
                    last = rough
                    rough = entry["roughness"] if self.monotone else self.roughness()
                    entry["roughness"] = rough
                said = None if callback is None else callback(entry, self)
                stop = said is True or (isinstance(said, np.bool_) and bool(said))
                if bar is not None:
                    bar.update(1)
                if tol is not None and (entry["max_move"] < limit
                                        or last - rough < tol * last):
                    break
                if target is not None and self._auto_done(entry, target):
                    break
                if stop:
                    break
        finally:
            if bar is not None:
                bar.close()
        return self

    def _sweep(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def _auto_done(self, entry, target):
        """``sweeps="auto"``: the displacement has reached the noise level ``target``."""
        return entry["displacement"] >= target

    # -- outputs
    def to_trimesh(self):
        """A new Trimesh with the smoothed positions."""
        if self.geometry.kind != "surface":
            raise ValueError("this smoother works on curves: use `to_path2d()`")
        return self.geometry.output()

    def to_path2d(self):
        """A new Path2D with the smoothed curves."""
        if self.geometry.kind != "curve":
            raise ValueError("this smoother works on a mesh: use `to_trimesh()`")
        if self.geometry.adapter is None:
            raise ValueError("this smoother was built from a CurveTable: use `.positions`")
        return self.geometry.output()

    def result(self):
        """The smoothed object: Trimesh, Path2D, or positions for a CurveTable."""
        return self.geometry.output()

    def __repr__(self):
        g = self.geometry
        return (f"{type(self).__name__}({g.kind}, {g.n_points} points, "
                f"backend={self.backend!r}, sweeps done={len(self.history)})")
