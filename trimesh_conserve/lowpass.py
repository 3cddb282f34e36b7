"""
Windowed-sinc low-pass filtering of a mesh's vertex positions (Taubin, Zhang and
Golub 1996 [1]_), with its degree and pass band chosen by generalized cross-validation
(Craven and Wahba 1979 [2]_). These are the targets of ``method="lowpass"``, which
follows them exactly.

**The filter.** With ``W`` the ring average (umbrella) operator over the edges and
``S = I - (I - W) / 2`` (eigenvalues in [0, 1] for the frequencies ``k`` in [0, 2]
of ``I - W``), the filtered positions are ``sum_i c_i T_i(S) x``, ``T_i`` the
Chebyshev polynomials (three-term recursion: one sparse product per degree). The
coefficients are a windowed sinc in the angle ``theta = arccos(1 - k / 2)``:
``c_0 = w_0 (theta_pb + s) / pi``, ``c_i = 2 w_i sin(i (theta_pb + s)) / (i pi)``,
a Nuttall window ``w``, and the offset ``s`` found by Newton's method so that
the gain at the pass band ``k_pb`` is 1 to ``NEWTON_TOL`` (with VTK's step). This is the filter
that VTK's ``vtkWindowedSincPolyDataFilter`` applies with its default window, to
round-off (checked in the tests when vtk is installed).

**The choice.** The filter is linear, ``y = H x``, so generalized cross-validation
applies: ``GCV = m |r|^2 / (m - tr H)^2``, with ``r`` the part of ``x - H x`` along
the input normals at the ``m`` movable vertices (the tangential part of the move is
not noise removed). Among the candidate degrees and pass bands the one of least
score is taken. On coarse, low-poly meshes the scores of many candidates lie within
a few per cent of each other, and the least one often leaves noise in; there the
choice of method (:mod:`trimesh_conserve.choice`) asks for the smoothest candidate
(least ``tr H``) whose score is within ``spread`` standard errors of the least,
``sqrt(2 / m)`` of it (a mean of ``m`` squared Gaussian residuals): Breiman's
one-standard-error rule [4]_, at a fraction of one, and only when its trace is lower
by ``TRACE_GAP`` (candidates of nearly the same trace differ much in quality on a
fine mesh; the rule is not used there).
``tr H = sum_i c_i tr T_i(S)`` comes from one Chebyshev recursion
on a few random sign vectors (Hutchinson's estimator [3]_), for every candidate at once;
so does ``r``, since ``n . T_i(S) x`` is one vector per degree. The whole choice
costs about two filters of the largest degree.

References
----------
.. [1] G. Taubin, T. Zhang, G. Golub, "Optimal surface smoothing as filter design",
   ECCV 1996 (IBM research report RC-20404).
.. [2] P. Craven, G. Wahba, "Smoothing noisy data with spline functions",
   Numer. Math. 31 (1979) 377-403.
.. [3] M. F. Hutchinson, "A stochastic estimator of the trace of the influence
   matrix for Laplacian smoothing splines", Commun. Stat. Simul. Comput. 18 (1989)
   1059-1076.
.. [4] L. Breiman, J. Friedman, R. Olshen, C. Stone, "Classification and regression
   trees", Wadsworth (1984), section 3.4.3.
"""

import numpy as np
import scipy.sparse as sp

__all__ = ["sinc_coefficients", "smoothing_operator", "sinc_filter", "choose_filter",
           "pick_filter", "DEGREES", "PASS_BANDS", "NEWTON_TOL", "SPREAD", "TRACE_GAP"]

#: candidate degrees (sparse products per filter) and pass bands of the choice
DEGREES = (5, 8, 13, 20, 30, 50, 100, 200)
PASS_BANDS = (0.01, 0.03, 0.05, 0.1)
#: the ``spread`` of the choice on coarse meshes. Measured over 30 coarse noisy
#: cases (114-vertex rabbit, 8x8 capsule, icosphere(2), tori 16x8 and 32x16; two
#: noise models, three seeds), the filter followed against the best of Taubin and
#: VTK at their best N: at 0 (the least score) worst 1.43, 5 cases above 1.10; at
#: 0.4 worst 1.24, one above 1.10 (it was 1.33); at 0.6 a rabbit goes from 1.03 to
#: 1.23. Where the shape has creases it costs: a 68-vertex extruded comb under noise
#: goes from 0.93-1.13 to 1.27-1.36 times Taubin's best N
SPREAD = 0.4
#: ... and only where that candidate's trace is lower than the least score's by this
#: share: a 48x24 torus at low noise reads as coarse, and its candidates of traces
#: 0.0232 and 0.0236 filter 1.2x apart
TRACE_GAP = 0.1
#: the pass bands accepted: below, the filter needs more degrees than ``MAX_DEGREE``
#: to keep the shape; above, it hardly smooths
MIN_PASS_BAND, MAX_PASS_BAND = 1e-4, 1.0
#: the gain at the pass band is 1 to this (as in VTK; a tighter offset is not a
#: better filter: at 1e-12 the distances to the truth in the benchmark grow by 10 %)
NEWTON_TOL = 1e-3
#: random sign vectors of the trace estimate: about ``PROBE_VERTICES`` vertex values
#: in all, between 2 and 16 vectors (the estimate's relative error falls with both)
PROBE_VERTICES, PROBES = 20_000, (2, 16)
#: on meshes of up to about this many vertices the trace is taken exactly (one unit
#: vector per movable vertex; while vertices x movable <= its square)
EXACT_TRACE = 1000
#: degrees whose residual terms are added in one matrix product
BLOCK = 32


def sinc_coefficients(degree, pass_band):
    """
    Chebyshev coefficients ``c_0..c_degree`` of the windowed sinc low-pass filter.

    Parameters
    ----------
    degree : int
      At least 2.
    pass_band : float in [1e-4, 1]
      Frequency ``k`` of ``I - W`` up to which the gain is about 1.

    Returns
    -------
    c : (degree + 1,) float

    Raises
    ------
    ValueError
      When the Newton search finds no offset (the filter would not keep the shape).
    """
    degree = int(degree)
    if degree < 2:
        raise ValueError(f"the filter degree must be at least 2, got {degree} (of degree 1 "
                         "the filter's gain at frequency 0 is 0.14: it shrinks the mesh)")
    if not MIN_PASS_BAND <= float(pass_band) <= MAX_PASS_BAND:
        raise ValueError(f"the pass band must be in [{MIN_PASS_BAND:g}, {MAX_PASS_BAND:g}], "
                         f"got {pass_band!r} (0.01 to 0.1 are usual; VTK's default is 0.1)")
    i = np.arange(degree + 1, dtype=np.float64)
    a = i * np.pi / (degree + 1)
    w = 0.355768 + 0.487396 * np.cos(a) + 0.144232 * np.cos(2 * a) + 0.012604 * np.cos(3 * a)
    theta = np.arccos(1.0 - 0.5 * pass_band)
    at_band = np.cos(i * theta)  # T_i at the pass band
    offset = 0.0
    for _ in range(500):
        t = theta + offset
        c = np.zeros(degree + 1)
        c[0] = w[0] * t / np.pi
        c[1:] = 2.0 * w[1:] * np.sin(i[1:] * t) / (i[1:] * np.pi)
        gain = c @ at_band - 1.0
        if abs(gain) < NEWTON_TOL:
            break
        # the step divides by the slope of the filter in x = 1 - k/2 (the Chebyshev
        # series of its derivative), not by its derivative in the offset: this is
        # VTK's step, and where the search stops (within NEWTON_TOL) decides the
        # filter, so taking the same step gives the same filter
        slope = np.zeros(degree + 1)
        if degree > 1:
            slope[degree - 2] = 2.0 * (degree - 1) * c[degree - 1]
        for k in range(degree - 3, -1, -1):
            slope[k] = slope[k + 2] + 2.0 * (k + 1) * c[k + 1]
        offset -= gain / (slope @ at_band)
    if not (np.isfinite(c).all() and abs(gain) < NEWTON_TOL and abs(c.sum() - 1.0) < 0.01):
        raise ValueError(
            f"no windowed-sinc filter of degree {degree} keeps the shape at pass band "
            f"{pass_band:g} (gain {gain + 1.0:.3g} at the pass band, {c.sum():.3g} at 0): "
            "take another degree, or a pass band of 0.01 to 0.1")
    return c


def smoothing_operator(edges, movable, n):
    """``S = I - (I - W) / 2`` over the edges, identity on the vertices that stay."""
    e = np.asarray(edges, dtype=np.int64)
    i, j = e[:, 0], e[:, 1]
    A = sp.csr_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    deg = np.asarray(A.sum(axis=1)).ravel()
    m = np.asarray(movable, dtype=np.float64)
    W = sp.diags(0.5 * m / np.maximum(deg, 1.0)) @ A
    return (sp.diags(1.0 - 0.5 * m) + W).tocsr()


def sinc_filter(positions, S, coefficients, movable):
    """
    The filtered positions ``sum_i c_i T_i(S) x`` (the vertices that stay, as they
    are), about the centre of the bounding box as VTK's normalised coordinates are:
    the gain at frequency 0 is 1 only to about 1e-5, so the centre makes the result
    independent of where the mesh sits.
    """
    P0 = np.asarray(positions, dtype=np.float64)
    centre = 0.5 * (P0.min(axis=0) + P0.max(axis=0)) if len(P0) else np.zeros(P0.shape[1:])
    P = P0 - centre
    c = coefficients
    x0, x1 = P, S @ P
    out = c[0] * x0 + c[1] * x1
    for k in range(2, len(c)):
        x0, x1 = x1, 2.0 * (S @ x1) - x0
        out += c[k] * x1
    out += centre
    stay = ~np.asarray(movable, dtype=bool)
    out[stay] = P0[stay]
    return out


def choose_filter(positions, normals, S, movable, degrees=DEGREES, pass_bands=PASS_BANDS,
                  seed=0, spread=0.0):
    """
    The degree and pass band of least generalized cross-validation score, or with
    ``spread``, the smoothest candidate (least ``tr H``) whose score is within
    ``spread`` standard errors (``sqrt(2 / m)`` of the score) of the least.

    Parameters
    ----------
    positions, normals : (n, 3) float
      The input and its unit vertex normals.
    S : sparse (n, n)
      From :func:`smoothing_operator`.
    movable : (n,) bool
    degrees, pass_bands : sequences
      The candidates (every pair is scored).
    seed : int
      Of the random sign vectors.
    spread : float
      0 for the least score; ``SPREAD`` on coarse meshes (see the module notes).

    Returns
    -------
    degree : int
    pass_band : float
    scores : dict
      ``{(degree, pass_band): (gcv, tr H / m, |r|^2 / m)}`` for every candidate.
    """
    P = np.asarray(positions, dtype=np.float64)
    mov = np.asarray(movable, dtype=bool)
    m = int(mov.sum())
    kmax = int(max(degrees))
    cands = [(int(d), float(b)) for d in degrees for b in pass_bands]
    coef = np.zeros((len(cands), kmax + 1))
    for row, (d, b) in enumerate(cands):
        coef[row, :d + 1] = sinc_coefficients(d, b)
    exact = m * len(P) <= EXACT_TRACE ** 2
    if exact:  # the unit vectors of the movable vertices: the trace exactly
        Z = np.zeros((len(P), m))
        Z[np.flatnonzero(mov), np.arange(m)] = 1.0
    else:
        Z = np.random.default_rng(seed).choice(
            [-1.0, 1.0], size=(len(P), int(np.clip(np.ceil(PROBE_VERTICES / m), *PROBES))))
        Z[~mov] = 0.0
    scale = 1.0 if exact else 1.0 / Z.shape[1]  # a sum, or a mean of estimates
    N = np.asarray(normals, dtype=np.float64)[mov]
    # about the bounding-box centre, as the filter itself runs (the gain at frequency
    # 0 is 1 only to about 1e-5: far from the origin that would read as residual)
    P = P - 0.5 * (P.min(axis=0) + P.max(axis=0))
    rows = np.flatnonzero(mov)
    # one recursion carries the positions and the probes together
    X0 = np.hstack([P, Z])
    X1 = S @ X0
    trace = np.zeros(kmax + 1)
    resid = np.einsum("ij,ij->i", P[rows], N)[None, :].repeat(len(cands), axis=0)
    block = np.zeros((min(BLOCK, kmax + 1), m))  # n . T_k(S) x for a run of degrees k
    start = 0

    def take(k, X):
        nonlocal start
        trace[k] = np.einsum("ij,ij->", Z, X[:, 3:]) * scale
        block[k - start] = np.einsum("ij,ij->i", X[rows, :3], N)
        if k - start + 1 == len(block) or k == kmax:  # r -= sum_k c_k (n . T_k x)
            resid[:] -= coef[:, start:k + 1] @ block[:k + 1 - start]
            start = k + 1

    take(0, X0)
    take(1, X1)
    for k in range(2, kmax + 1):
        X0, X1 = X1, 2.0 * (S @ X1) - X0
        take(k, X1)
    tr = coef @ trace
    scores = {}
    for row, key in enumerate(cands):
        dof = max(m - tr[row], 1e-12 * max(m, 1))
        rss = float(resid[row] @ resid[row])
        scores[key] = (m * rss / dof ** 2, float(tr[row] / max(m, 1)), rss / max(m, 1))
    best = pick_filter(scores, m, spread)
    return best[0], best[1], scores


def pick_filter(scores, m, spread=0.0):
    """
    The candidate ``(degree, pass_band)`` of ``scores`` (as :func:`choose_filter`
    returns them, for ``m`` movable vertices) of least score, or with ``spread``
    the smoothest (least ``tr H``) within ``spread`` standard errors of the least,
    if its trace is lower by ``TRACE_GAP`` at least (else the least).
    """
    least = min(scores, key=lambda key: scores[key][0])
    near = [key for key in scores if scores[key][0] <= scores[least][0] * (
        1.0 + spread * np.sqrt(2.0 / max(m, 1)))]
    smoothest = min(near, key=lambda key: (scores[key][1], scores[key][0]))
    # a trace about the same is no smoother filter, only another one
    return smoothest if scores[smoothest][1] <= (1.0 - TRACE_GAP) * scores[least][1] else least
