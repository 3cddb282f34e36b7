"""
Tolerances shared by the compiled kernels and their numpy twins, defined once.

The compiled kernels read them as compile-time constants (a change here drops the
cached kernels: :func:`trimesh_conserve.kernels._refresh_compiled_cache` digests
this file too).
"""

__all__ = ["TINY", "RANK_RTOL", "KMAX", "RESIDUAL_RTOL", "EXACT_RTOL", "ROUNDOFF",
           "SHIFT_TRUST", "CROSS_EPS", "REF_SCALE"]

#: relative size below which a length, an area vector or a denominator is taken as
#: zero (an operation is skipped, a face counts as collapsed)
TINY = 1e-13
#: relative tolerance on singular values for the numerical rank of a vertex's (or an
#: edge's) region constraints
RANK_RTOL = 1e-6
#: a region edge move is taken only if its (unit) constraint rows solve to this
#: residual, relative to the size of their terms
RESIDUAL_RTOL = 1e-12
#: a region node move is taken only if it keeps every (unit) constraint row to this,
#: relative to its length: what the rank cut drops must still hold
EXACT_RTOL = 1e-12
#: the round-off a projection leaves in a move, relative to the step it projected
#: (a few units in the last place): allowed on top of ``EXACT_RTOL``
ROUNDOFF = 1e-15
#: labels around one vertex or edge that the compiled region kernels hold (a voxel
#: corner has at most 8)
KMAX = 24
#: a pair move toward given targets is skipped when its volume-keeping shift is longer
#: than this many times the longer of its two moves: the pair's area vectors (nearly)
#: cancel, as on a mesh that the targets collapse (a tetrahedron under a low-pass
#: filter), and the exact shift would run away. Where the area vectors agree the
#: shift is at most the mean move along them, and at a right-angle crease sqrt(2)
#: times the longer move
SHIFT_TRUST = 2.0
#: margin on the barycentric and segment parameters of the crossing test of faces
#: that share a vertex (touching is not crossing); ``checks.crossing_faces``' default
CROSS_EPS = 1e-9
#: the fixed point of the region guard's references (``RegionGeometry.slot_ref``: a
#: unit vector per vertex-face slot as int16 components times this; the kernels read
#: ``q * (1 / REF_SCALE)``, within 2.7e-5 of unit length, and budgets and exact
#: checks read the same values)
REF_SCALE = 32767.0
