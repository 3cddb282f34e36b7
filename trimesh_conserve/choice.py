"""
Which method a mesh gets when the caller names none (``tc.smooth(mesh)``,
``mesh.smooth_conserving()``, ``trimesh-conserve smooth`` without ``--method``).

* **Voxel and label staircases** (the boundary of a segmentation, a voxelised
  part): most of the area faces one of three orthogonal directions and many edges
  are right-angle steps. They get ``volume-edge``, which removes the steps; the
  denoiser would keep them, since its range weights take every step for a crease.
* **Smooth surfaces** (organic scans, simulation output, spheres and tori) get
  ``lowpass`` with ``sweeps="auto"``: the windowed-sinc filter whose degree and
  pass band generalized cross-validation picks, followed exactly until it settles.
* **Surfaces with creases** (CAD parts, scans of machined parts) get ``bilateral``
  with ``sweeps="auto"``, which keeps them. Creases show in the low-pass choice
  itself: the filter cross-validation picks removes about the noise level the mesh
  shows (:func:`trimesh_conserve.noise_level`) on a smooth surface, less than
  ``HELD_BACK`` times it where rounding many creases would cost more than the noise
  removed, and more than ``TOO_MUCH`` times it where a few creases are rounded
  with the noise. A mesh rougher than ``ROUGH`` edge lengths at the vertex scale
  (voxel steps under noise) and a clean one (below ``CLEAN``) get ``bilateral`` too;
  it stops at once on a clean mesh, so that is left nearly as it is. On a coarse,
  low-poly mesh (``COARSE``) the noise level counts the shape's own turns, so the
  share tells nothing: it gets ``lowpass``, with the smoothest filter whose score is
  near the least one (``lowpass.SPREAD``), since on few vertices the least score
  often leaves noise in.

Where the share says ``lowpass`` on a fine mesh, a surface of flat patches and
creases can read like a smooth one (the noisy fandisk reads 0.75-0.90 with normal
noise). There both denoisers run and the one whose result cross-validates better
is taken: the generalized cross-validation score of the filter (:func:`filter_gcv`)
against that of bilateral's result, whose divergence is estimated by Monte Carlo
(:func:`denoiser_gcv`; Ramani, Blu and Unser 2008 [1]_). The same two scores are
compared where the share says creases on a fine mesh: a part with many small
creases (the featuretype CAD part) reads 0.09, bilateral's noise-level stop then
wears its creases down for 30 sweeps or more, and the gentle filter that
cross-validation picks there is closer to the truth. Each side keeps its method
unless the other scores better by more than ``MARGIN``. That costs two runs of
bilateral on fine meshes that are no staircase, clean or rough, on a patch of
``PATCH`` vertices of a larger one.

An explicit ``method=`` always wins. The frame of the steps is found from the face
normals, so a rotated staircase is one too.

References
----------
.. [1] S. Ramani, T. Blu, M. Unser, "Monte-Carlo SURE: a black-box optimization of
   regularization parameters for general denoising algorithms", IEEE Trans. Image
   Process. 17 (2008) 1540-1554.
"""

import numpy as np
import trimesh
from scipy.sparse.csgraph import breadth_first_order, connected_components

from . import lowpass, noise
from .adapters import weld_digits
from .smoothers.bilateral import BilateralSmoother
from .smoothers.lowpass import LowpassSmoother

__all__ = ["choose_method", "choose_with_filter", "staircase_fraction", "lowpass_share",
           "denoiser_gcv", "filter_gcv", "PROBE", "PATCH", "MARGIN", "GCV_SWEEPS",
           "STAIR_AREA",
           "STAIR_EDGES", "HELD_BACK", "TOO_MUCH", "CLEAN", "ROUGH", "COARSE", "COARSE_SHARE",
           "MIN_VERTICES"]

#: the low-pass filter cross-validation picks removes less than this share of the
#: noise level: something in the shape (creases) holds it back, and the mesh gets
#: the feature-keeping denoiser (measured: 0.63-0.75 on the noisy fandisk, 0.88-0.99
#: on noisy spheres, tori and the Stanford bunny)
HELD_BACK = 0.8
#: ... and the filter takes away shape as well as noise when it removes more than
#: this share: a few creases that cost cross-validation less than the noise they let
#: it remove (1.15 on the noisy box; 0.88-0.99 on the smooth meshes above)
TOO_MUCH = 1.1
#: a noise level above this share of the mean edge length is structure at the vertex
#: scale (voxel steps under noise read 0.43-0.44; noise of a quarter edge length
#: reads 0.12-0.24): it gets ``bilateral``, which keeps steps as creases
ROUGH = 0.35
#: a mesh this coarse (:func:`trimesh_conserve.noise.coarseness`: 0.48-0.77 on noisy
#: low-poly capsules, icospheres, tori and the rabbit; 0.15-0.43 on the fine and the
#: CAD meshes) turns at the vertex scale because of its shape, which the noise level
#: counts as noise: the share is no sign of creases there, and it gets ``lowpass``
COARSE = 0.45
#: ... when its filter removes between ``HELD_BACK`` / 2 and this share of the noise
#: level (0.50-1.12 on those meshes; a clean cylinder, whose rims are all there is to
#: remove, reads 1.34; a noisy one 0.05-0.08)
COARSE_SHARE = 1.2
#: the Monte-Carlo probe of :func:`denoiser_gcv`: random moves of this share of the
#: mean edge length along the normals
PROBE = 0.01
#: bilateral's result wins the cross-validation only with a score lower than the
#: filter's by more than this share: the filter's score runs about 2 % above that of
#: its exact following (noisy icospheres), and on smooth spheres with little noise
#: bilateral's reads up to 5 % below it while lowpass is closer to the truth; the
#: wins on flat patches and creases measured 16 % to 60 %
MARGIN = 0.1
#: the sweeps of bilateral's run in the cross-validation at most (its own stop may
#: come later; the choice is the same on the benchmark's 60 cases at 20 as at 50)
GCV_SWEEPS = 20
#: meshes with more vertices are cross-validated on a connected patch of about this
#: many (both denoisers act locally; the whole mesh would cost several runs)
PATCH = 10_000
#: the fewest movable vertices that ``lowpass`` is picked for: on fewer the shape
#: itself lies above any pass band (a box, a tetrahedron)
MIN_VERTICES = 50
#: a noise level below this share of the mean edge length is a clean mesh (the
#: estimate reads 0.001-0.02 on clean spheres, tori and capsules, 0.13-0.25 under the
#: benchmark's noise of 0.25 edge lengths): it gets ``bilateral``, which stops at once
CLEAN = 0.03

#: a staircase has at least this share of its area facing one of three orthogonal axes
STAIR_AREA = 0.8
#: ... and at least this share of its edges as concave right-angle steps, and as many
#: convex ones (a box has only convex ones, and stays as it is)
STAIR_EDGES = 0.01
#: normals within this angle of an axis count as facing it (degrees)
_ALIGN_DEG = 5.0
#: candidate axes tried, and faces scored, at most (a strided sample of large meshes)
_CANDIDATES, _SCORED = 48, 200_000


def _best_axis(normals, area, candidates, cos_tol):
    """The candidate direction that the largest area faces (either way)."""
    score = (np.abs(normals @ candidates.T) > cos_tol).T @ area
    return candidates[int(np.argmax(score))]


def staircase_fraction(mesh):
    """
    How much of a mesh looks like a voxel staircase.

    Returns
    -------
    area : float
      Share of the area whose normal is within 5 degrees of one of three orthogonal
      axes (found from the normals: the direction most area faces, then the
      orthogonal one most of the rest faces).
    steps : float
      Share of the edges between two faces that are right-angle steps (dihedral
      angle within 10 degrees of 90) of the rarer kind, convex or concave: a
      staircase steps both ways, a box only one way.
    """
    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    if len(normals) == 0 or area.sum() <= 0.0:
        return 0.0, 0.0
    stride = max(1, len(normals) // _SCORED)
    n_s, a_s = normals[::stride], area[::stride]
    cos_tol = np.cos(np.radians(_ALIGN_DEG))
    unit = np.abs(np.einsum("ij,ij->i", n_s, n_s) - 1.0) < 1e-6  # not degenerate faces
    if not unit.any():
        return 0.0, 0.0
    pool = n_s[unit]
    cand = pool[np.linspace(0, len(pool) - 1, min(_CANDIDATES, len(pool))).astype(np.int64)]
    c1 = _best_axis(n_s, a_s, cand, cos_tol)
    ortho = np.abs(cand @ c1) < np.sin(np.radians(_ALIGN_DEG))
    if ortho.any():
        c2 = _best_axis(n_s, a_s, cand[ortho], cos_tol)
    else:  # no face is normal to c1's orthogonal plane: any axis of that plane
        c2 = np.cross(c1, [1.0, 0.0, 0.0] if abs(c1[0]) < 0.9 else [0.0, 1.0, 0.0])
    c2 = c2 - (c2 @ c1) * c1
    c2 /= np.linalg.norm(c2)  # c2 is a unit vector at least 85 degrees from c1
    axes = np.stack([c1, c2, np.cross(c1, c2)])
    aligned = np.abs(normals @ axes.T).max(axis=1) > cos_tol
    share = float(area[aligned].sum() / area.sum())
    angles = np.asarray(mesh.face_adjacency_angles)
    if not len(angles):
        return share, 0.0
    step = np.abs(angles - np.pi / 2) < np.radians(10.0)
    convex = np.asarray(mesh.face_adjacency_convex, dtype=bool)
    return share, float(min(np.mean(step & convex), np.mean(step & ~convex)))


def _welded(mesh):
    """A copy welded at its UV seams, as the smoothers weld, and its movable vertices
    (not on boundary or non-manifold edges)."""
    mesh = mesh.copy()
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if len(v):  # at 1e-8 of the size, about the centroid (far off, int64 would overflow)
        centre = v.mean(axis=0)
        mesh.apply_translation(-centre)
        mesh.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=weld_digits(v))
        mesh.apply_translation(centre)
    movable = np.ones(len(mesh.vertices), dtype=bool)
    single = np.asarray(mesh.edges_sorted)
    _, index, count = np.unique(single, axis=0, return_index=True, return_counts=True)
    movable[single[index[count != 2]].ravel()] = False
    return mesh, movable


def denoiser_gcv(mesh, method, options=None, seed=0, max_sweeps=None):
    """
    Generalized cross-validation score of a denoiser's result, for methods that are
    no linear filter.

    ``GCV = m |r|^2 / (m - div)^2``, with ``r`` the result's move along the input
    normals at the ``m`` movable vertices and ``div`` the divergence of the method,
    estimated by Monte Carlo (Ramani, Blu and Unser 2008; see the module notes):
    the same run on the input moved by ``e b`` along the normals (``b`` random
    signs, ``e = PROBE`` mean edge lengths), ``div = sum b n (y' - y) / e``. The
    first run stops by its ``sweeps="auto"`` rule; the second takes as many sweeps.
    A run that moves nothing, or whose divergence reaches ``m`` (no degrees of
    freedom left), has no score: ``inf``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
      Welded (as :func:`lowpass_share` welds).
    method : {"bilateral", "lowpass"}
    options : dict, optional
      Of the method (``lowpass``: its ``degree`` and ``pass_band``).
    seed : int
      Of the signs.
    max_sweeps : int, optional
      Where the first run stops if its own rule has not stopped it before.

    Returns
    -------
    gcv : float
    share : float
      ``div / m``, the degrees of freedom the result keeps per vertex.
    sweeps : int
    """
    cls = {"bilateral": BilateralSmoother, "lowpass": LowpassSmoother}[method]
    options = dict(options or {})
    P0 = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    normals = noise.vertex_normals(P0, faces)
    _, movable = _welded(mesh)
    first = cls(mesh, non_manifold="pin", **options).run(
        "auto", callback=lambda entry, sm: max_sweeps is not None
        and len(sm.history) >= max_sweeps)
    sweeps = max(len(first.history), 1)
    if not first.history:
        first.run(1)
    y = np.asarray(first.to_trimesh().vertices)
    if np.array_equal(y, P0):  # nothing moved (its first sweep undone): no score
        return float("inf"), 0.0, sweeps
    e = PROBE * float(np.mean(mesh.edges_unique_length))
    b = np.random.default_rng(seed).choice([-1.0, 1.0], len(P0))
    moved = trimesh.Trimesh(P0 + e * b[:, None] * normals, faces, process=False)
    y2 = np.asarray(cls(moved, non_manifold="pin", **options).run(sweeps).to_trimesh().vertices)
    n = int(movable.sum())
    r = np.einsum("ij,ij->i", P0 - y, normals)[movable]
    div = float(np.sum((b * np.einsum("ij,ij->i", y2 - y, normals))[movable]) / e)
    if n - div <= 1e-9 * n:  # no degrees of freedom left: the score is not defined
        return float("inf"), div / max(n, 1), sweeps
    return float(n * (r @ r) / (n - div) ** 2), div / max(n, 1), sweeps


def filter_gcv(mesh, degree, pass_band):
    """The generalized cross-validation score of one low-pass filter on a mesh (its
    trace exact or estimated as :func:`trimesh_conserve.lowpass.choose_filter` takes
    it): what :func:`denoiser_gcv` estimates for its exact following."""
    mesh, movable = _welded(mesh)
    P = np.asarray(mesh.vertices, dtype=np.float64)
    S = lowpass.smoothing_operator(mesh.edges_unique, movable, len(P))
    normals = noise.vertex_normals(P, np.asarray(mesh.faces))
    _, _, scores = lowpass.choose_filter(P, normals, S, movable, (degree,), (pass_band,))
    return scores[(int(degree), float(pass_band))][0]


def _patch(mesh, size=PATCH):
    """A connected patch of about ``size`` vertices (breadth first from the vertex of
    the largest body nearest its centroid), as a mesh of its own; the mesh itself
    when smaller."""
    n = len(mesh.vertices)
    if n <= size:
        return mesh
    P = np.asarray(mesh.vertices)
    # in the largest body (a small one near the centroid would be all the patch)
    _, body = connected_components(mesh.edges_sparse, directed=False)
    largest = np.flatnonzero(body == np.argmax(np.bincount(body)))
    start = int(largest[np.argmin(np.linalg.norm(P[largest] - P[largest].mean(axis=0),
                                                 axis=1))])
    order = breadth_first_order(mesh.edges_sparse, start, directed=False,
                                return_predecessors=False)[:size]
    inside = np.zeros(n, dtype=bool)
    inside[order] = True
    faces = np.asarray(mesh.faces)
    keep = inside[faces].all(axis=1)
    return mesh.submesh([np.flatnonzero(keep)], append=True, repair=False)


def lowpass_share(mesh):
    """
    How much of its noise level the low-pass filter of ``lowpass`` removes.

    Returns
    -------
    share : float
      Root mean square of the filter's move along the normals at the inner vertices,
      over :func:`trimesh_conserve.noise_level` (inf for a clean mesh, whose noise
      level is 0).
    filter : dict
      ``degree`` and ``pass_band`` picked by cross-validation (least score), the
      number of ``movable`` vertices, and ``smoothest``: the (degree, pass band)
      that :func:`trimesh_conserve.lowpass.pick_filter` picks with
      ``lowpass.SPREAD``, which coarse meshes get (empty when nothing can move).
    sigma : float
      The noise level.
    """
    return _lowpass_share(*_welded(mesh))  # UV seams: as the smoothers weld


def _lowpass_share(mesh, movable):
    """:func:`lowpass_share` of a welded mesh (the share is that of the least score's
    filter; ``smoothest`` is what coarse meshes get)."""
    P = np.asarray(mesh.vertices, dtype=np.float64)
    faces, edges = np.asarray(mesh.faces), np.asarray(mesh.edges_unique)
    if not movable.any():
        return 0.0, {}, 0.0
    S = lowpass.smoothing_operator(edges, movable, len(P))
    normals = noise.vertex_normals(P, faces)
    degree, band, scores = lowpass.choose_filter(P, normals, S, movable)
    moved = P - lowpass.sinc_filter(P, S, lowpass.sinc_coefficients(degree, band), movable)
    r = np.einsum("ij,ij->i", moved[movable], normals[movable])
    sigma = noise.noise_level(P, faces, edges, movable)
    share = float(np.sqrt(np.mean(r * r)) / sigma) if sigma > 0.0 else float("inf")
    return share, {"degree": degree, "pass_band": band, "movable": int(movable.sum()),
                   "smoothest": lowpass.pick_filter(scores, int(movable.sum()),
                                                    lowpass.SPREAD)}, sigma


def choose_method(mesh):
    """
    The method, sweeps and reason for a mesh given without a method.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    method : str
    sweeps : int or "auto"
    reason : str
      One line for the history and the report.

    Examples
    --------
    >>> import trimesh_conserve as tc
    >>> from trimesh_conserve import samples
    >>> tc.choose_method(samples.voxel_ball())[0]
    'volume-edge'
    >>> tc.choose_method(samples.noisy_icosphere())[:2]
    ('lowpass', 'auto')
    >>> tc.choose_method(samples.noisy_box())[:2]
    ('bilateral', 'auto')
    """
    return choose_with_filter(mesh)[:3]


def choose_with_filter(mesh):
    """
    :func:`choose_method`, and the options found on the way: ``(method, sweeps,
    reason, options)``, with ``options`` the low-pass filter (``degree``,
    ``pass_band``) when ``lowpass`` is picked, so that the smoother need not choose it
    again.
    """
    faces, n = np.asarray(mesh.faces), len(mesh.vertices)
    if not faces.size or faces.min() < 0 or faces.max() >= n or not np.isfinite(
            np.asarray(mesh.vertices, dtype=np.float64)).all():
        # not a mesh yet: the smoother's own checks say what is wrong with it
        return "volume-edge", 10, ("not a valid mesh (no faces, faces index missing "
                                   "vertices, or NaN)"), {}
    share, steps = staircase_fraction(mesh)
    if share >= STAIR_AREA and steps >= STAIR_EDGES:
        return "volume-edge", 10, (
            f"voxel staircase ({share:.0%} of the area faces 3 orthogonal axes, "
            f"{steps:.1%} of the edges are steps either way): volume-edge, 10 sweeps"), {}
    stair = (f"no voxel staircase ({share:.0%} of the area axis-aligned, {steps:.1%} of the "
             "edges steps either way)")
    welded, movable = _welded(mesh)
    removed, filt, sigma = _lowpass_share(welded, movable)
    el = float(np.mean(mesh.edges_unique_length)) if len(mesh.edges_unique) else 0.0
    if sigma < CLEAN * el:
        return "bilateral", "auto", (
            f"{stair}, clean (noise level {sigma / el if el else 0.0:.3f} edge lengths): "
            "the denoiser, bilateral, which stops at the noise level"), {}
    if sigma > ROUGH * el:
        return "bilateral", "auto", (
            f"{stair}, rough beyond noise (noise level {sigma / el:.2f} edge lengths: "
            "steps or creases at the scale of the faces): the feature-keeping denoiser, "
            "bilateral, until the noise level"), {}
    coarse = noise.coarseness(mesh.vertices, mesh.faces, mesh.edges_unique)[0] >= COARSE
    if filt and filt["movable"] >= MIN_VERTICES and (
            (coarse and 0.5 * HELD_BACK <= removed <= COARSE_SHARE)
            or HELD_BACK <= removed <= TOO_MUCH):
        if coarse:  # on few vertices the least score often leaves noise in
            filt["degree"], filt["pass_band"] = filt["smoothest"]
        filt = {k: filt[k] for k in ("degree", "pass_band")}
        versus = ""
        if not coarse:  # flat patches and creases can read as smooth: both are tried
            low, bil, versus = _versus(welded, filt)
            versus = versus or (f", and bilateral's result does not cross-validate "
                                f"{MARGIN:.0%} better (GCV: filter {low:.3g}, bilateral "
                                f"{bil:.3g})")
            if bil < (1.0 - MARGIN) * low:
                return "bilateral", "auto", (
                    f"{stair}, smooth by the low-pass filter's share ({removed:.2f} of the "
                    f"noise level), but its result cross-validates worse than bilateral's "
                    f"(GCV {low:.3g} against {bil:.3g}): flat patches and creases, the "
                    "feature-keeping denoiser, bilateral, until the noise level"), {}
        which = ("coarse (the cross-validated low-pass filter removes "
                 f"{min(removed, 99.0):.2f} of the noise level; the smoothest filter "
                 f"near its score: degree {filt['degree']}, pass band {filt['pass_band']:g}"
                 if coarse else
                 f"smooth (the cross-validated low-pass filter, degree {filt['degree']}, "
                 f"pass band {filt['pass_band']:g}, removes {min(removed, 99.0):.2f} of "
                 "the noise level")
        return "lowpass", "auto", (
            f"{stair}, {which}{versus}): lowpass until it settles"), filt
    what = ("with creases (the cross-validated low-pass filter removes only "
            f"{removed:.2f} of the noise level)" if removed < HELD_BACK else
            "with creases (the cross-validated low-pass filter removes "
            f"{min(removed, 99.0):.2f} of the noise level: shape as well as noise)")
    if filt and filt["movable"] >= MIN_VERTICES and not coarse:
        # many small creases read like noise, and the denoiser then wears them down:
        # the filter takes over where it cross-validates clearly better
        low, bil, versus = _versus(welded, filt)
        versus = versus or (f", and the filter's result does not cross-validate "
                            f"{MARGIN:.0%} better (GCV: filter {low:.3g}, bilateral {bil:.3g})"
                            if np.isfinite(bil) else ", and bilateral's result has no "
                            "cross-validation score")
        if np.isfinite(bil) and low < (1.0 - MARGIN) * bil:  # inf: no score
            return "lowpass", "auto", (
                f"{stair}, {what}, but the filter's result cross-validates better than "
                f"bilateral's (GCV {low:.3g} against {bil:.3g}): lowpass until it "
                "settles"), {k: filt[k] for k in ("degree", "pass_band")}
    else:
        versus = ""
    return "bilateral", "auto", (
        f"{stair}, {what}{versus}: the feature-keeping denoiser, bilateral, until the "
        "noise level"), {}


def _versus(welded, filt):
    """The cross-validation scores of the filter and of bilateral on a patch of a
    welded mesh, and words for the reason where there are none (NaN scores: the
    smoother refuses the patch, and its own check then speaks on the user's mesh)."""
    patch = _patch(welded)
    try:
        low = filter_gcv(patch, filt["degree"], filt["pass_band"])
        bil = denoiser_gcv(patch, "bilateral", max_sweeps=GCV_SWEEPS)[0]
    except ValueError as err:
        return float("nan"), float("nan"), (
            f"; not cross-validated against bilateral ({str(err)[:60]})")
    return low, bil, ""
