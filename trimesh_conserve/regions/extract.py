"""
Label volumes (a label per voxel: Potts grain growth, CT/MRI segmentations) and the
interface meshes between their labels: checking, extraction, junction counts.
"""

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..options import check_origin, check_outside, check_spacing
from .plane import image_interfaces
from .triangles import _triangles, _zigzag_quads, edge_voxels

__all__ = ["check_labels", "interfaces_from_labels", "label_counts", "junctions"]


#: how to make a label image of a colour image (one label per distinct colour)
COLOUR_HINT = ("map its colours to labels first, e.g. `lab = np.unique(img.reshape(-1, "
               "img.shape[-1]), axis=0, return_inverse=True)[1].reshape(img.shape[:2])`")


def check_labels(labels, outside=-1, ndim=(3,)):
    """
    A label volume (or image) as an int64 array, checked.

    Float labels are taken when every value is a whole number (images saved as
    float); ``ndim`` are the dimensions accepted.

    Raises
    ------
    ValueError
      For labels of another dimension, float labels with fractions, other dtypes,
      empty labels, or labels that use the ``outside`` label.
    """
    a = np.asarray(labels)
    if a.ndim not in ndim:
        raise ValueError(
            f"labels must be a {' or '.join(f'{d}-D' for d in ndim)} array (one label per "
            f"{'pixel' if ndim == (2,) else 'voxel or pixel'}), got shape {a.shape}"
            + (f"; an RGB(A) colour image is not a label image: {COLOUR_HINT}"
               if a.ndim == 3 and a.shape[-1] in (3, 4) and 2 in ndim and 3 not in ndim
               else ""))
    if a.dtype == bool:
        a = a.astype(np.int64)
    elif np.issubdtype(a.dtype, np.floating) and a.size and np.isfinite(a).all() and (
            np.abs(a).max() < 2.0 ** 53) and np.array_equal(a, np.round(a)):
        a = a.astype(np.int64)  # a label image stored as float: whole numbers only
    elif not np.issubdtype(a.dtype, np.integer):
        raise ValueError(
            f"labels must be integer or bool, got dtype {a.dtype}"
            + (" with fractions or NaN" if np.issubdtype(a.dtype, np.floating) else "")
            + ": round or cast a label image first (`labels.astype(int)`); a float image "
            "of intensities is not a labelling")
    if a.size == 0:
        raise ValueError("labels are empty: there is nothing to mesh")
    outside = check_outside(outside)
    if np.issubdtype(a.dtype, np.unsignedinteger) and a.max(initial=0) > np.iinfo(np.int64).max:
        raise ValueError("labels do not fit in int64")
    a = a.astype(np.int64, copy=False)
    if (a == outside).any():
        raise ValueError(
            f"the label {outside} (`outside`, what lies beyond the grid) is used inside the "
            f"volume ({int((a == outside).sum())} voxels): pass another `outside` (e.g. "
            f"{int(min(a.min(), 0)) - 1}) or relabel those voxels")
    return a


def interfaces_from_labels(labels, spacing=None, origin=None, outside=-1, affine=None):
    """
    The interfaces between the labels of a voxel volume, as one mesh with regions.

    Every voxel face between two different labels becomes two triangles, and so does
    every face on the grid's outer box (between ``outside`` and a label). Vertices are
    the used corners of the grid, in world coordinates: voxel ``(i, j, k)`` spans
    ``origin + [i, i+1] x [j, j+1] x [k, k+1] * spacing``.

    A 2-D label image (``(rows, columns)``) gives the plane's version instead: a
    ``trimesh.path.Path2D`` of boundary chains and their ``(left, right)`` regions
    (:func:`trimesh_conserve.regions.plane.image_interfaces`): pixel ``(i, j)``
    covers ``[j, j+1] x [i, i+1]`` times ``spacing`` plus ``origin``, both in
    ``(x, y)`` order, and every region's area (:func:`region_areas`) is its pixel
    count times the pixel area.

    Parameters
    ----------
    labels : (nx, ny, nz) or (rows, columns) int or bool
      Float arrays are taken when every value is a whole number.
    spacing : (3,) or (2,) float
      Voxel size along each axis (default 1); for an image the pixel's width and
      height, ``(dx, dy)``.
    origin : (3,) or (2,) float
      The corner of voxel (0, 0, 0) (default 0); for an image, of pixel (0, 0), as
      ``(x, y)``.
    outside : int
      The label of everything beyond the grid; must not occur in ``labels``.
    affine : (4, 4) float, optional
      In place of ``spacing`` and ``origin``: the map from the index ``(i, j, k)`` of
      a voxel's *centre* to world coordinates, as medical images state it (NIfTI's
      affine, NRRD's space directions and origin; ``tc.load_labels(path,
      affine=True)`` returns it). Voxel ``(i, j, k)`` is then the image under it of
      ``[i - 1/2, i + 1/2] x [j - 1/2, j + 1/2] x [k - 1/2, k + 1/2]``: rotations and
      flipped axes included. A map that mirrors (negative determinant, the
      everyday RAS / LPS case) turns the faces over too, so that every normal still
      points into its ``front``.

    Returns
    -------
    mesh : trimesh.Trimesh
      ``process=False``; non-manifold where three or more regions meet. Where a
      region touches itself across a voxel edge or at a corner, the corner is
      split into one vertex per side (coincident copies), so that every region's
      own boundary is a closed 2-manifold (:func:`region_meshes` are watertight).
    regions : (F, 2) int64
      ``(front, back)`` of every face: its normal points into ``front``.

    Notes
    -----
    Every region's staircase volume (:func:`region_volumes`) equals its voxel count
    times the voxel volume to round-off (``|det|`` of the affine's 3 x 3 part).

    Around a voxel edge where a label holds two diagonal voxels and the other two
    hold other labels, that label passes through the edge (its two voxels are
    joined) and the edge is split in two, one copy for each of the other voxels;
    where both diagonals hold one label each (a checkerboard), the smaller label
    passes through. A corner then gets one vertex for each group of its faces that
    share edges: also where a label's voxels meet only at that corner.
    """
    if np.ndim(labels) == 2:
        if affine is not None:
            raise ValueError("`affine` is for volumes: give an image's pixel size as "
                             "`spacing` (dx, dy) and its corner as `origin` (x, y)")
        lab = check_labels(labels, outside, ndim=(2,))
        return image_interfaces(
            lab, check_spacing((1, 1) if spacing is None else spacing, n=2),
            check_origin((0, 0) if origin is None else origin, n=2), check_outside(outside))
    a = np.asarray(labels)
    if a.ndim == 3 and a.shape[-1] in (3, 4) and a.dtype == np.uint8:
        raise ValueError(
            f"labels of shape {a.shape} and dtype uint8 look like an RGB(A) colour image, "
            f"not a label image: {COLOUR_HINT}; a volume {a.shape[-1]} voxels thick: pass "
            "`labels.astype(np.int32)`")
    if affine is not None:
        A = _check_affine(affine)
        if spacing is not None or origin is not None:
            raise ValueError("give `affine` or `spacing` and `origin`, not both")
        M = A[:3, :3]
        if np.count_nonzero(M - np.diag(np.diag(M))) == 0 and (np.diag(M) > 0).all():
            # axis-aligned and not mirrored: the exact spacing and corner
            spacing = np.diag(M).copy()
            origin = A[:3, 3] - 0.5 * spacing
        else:
            mesh, regions = interfaces_from_labels(labels, outside=outside)
            corner = np.asarray(mesh.vertices) - 0.5  # index space: centres at integers
            vertices = corner @ M.T + A[:3, 3]
            faces = np.asarray(mesh.faces)
            if np.linalg.det(M) < 0:  # a mirror turns every face over
                faces = faces[:, ::-1].copy()
            return trimesh.Trimesh(vertices, faces, process=False), regions
    lab = check_labels(labels, outside, ndim=(2, 3))  # 2-D went to the plane above
    spacing = check_spacing((1, 1, 1) if spacing is None else spacing)
    origin = check_origin((0, 0, 0) if origin is None else origin)
    small = (np.iinfo(np.int32).min < min(lab.min(), outside)
             and max(lab.max(), outside) < np.iinfo(np.int32).max)
    p = np.pad(lab.astype(np.int32 if small else np.int64), 1, constant_values=outside)
    flat_p = p.reshape(-1)
    corner_shape = tuple(int(x) + 1 for x in lab.shape)
    cstride = np.array([corner_shape[1] * corner_shape[2], corner_shape[2], 1])
    pstride = np.array([p.shape[1] * p.shape[2], p.shape[2], 1])
    keys, fronts, backs = [], [], []
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis] = slice(0, -1)
        hi[axis] = slice(1, None)
        diff = p[tuple(lo)] != p[tuple(hi)]
        i, j, k = np.unravel_index(np.flatnonzero(diff), diff.shape)  # lower voxel
        del diff
        lower = i * pstride[0] + j * pstride[1] + k * pstride[2]
        backs.append(flat_p[lower])                     # the normal leaves the lower voxel
        fronts.append(flat_p[lower + pstride[axis]])    # and enters the upper one
        del lower
        # the face lies in the plane between padded voxels i and i + 1 along `axis`:
        # corner index i there, and j - 1, k - 1 (padded to grid) along the others
        c = [i - 1, j - 1, k - 1]
        c[axis] = c[axis] + 1
        base = c[0] * cstride[0] + c[1] * cstride[1] + c[2] * cstride[2]
        del i, j, k, c
        du, dv = cstride[(axis + 1) % 3], cstride[(axis + 2) % 3]
        # (base, base+u, base+u+v, base+v) turns about +axis
        keys.append(np.stack((base, base + du, base + du + dv, base + dv), axis=1))
        del base
    normal_axis = np.repeat(np.arange(3, dtype=np.int8), [len(k) for k in keys])
    key = np.concatenate(keys)                           # (q, 4) corner keys
    del keys
    front = np.concatenate(fronts).astype(np.int64)
    back = np.concatenate(backs).astype(np.int64)
    turn = _zigzag_quads(p, key, normal_axis, corner_shape, outside)
    ids, cells, mids, mid_ends = _corner_copies(p, key, normal_axis, cstride)
    del key, normal_axis
    faces, per_quad = _triangles(ids, mids, turn)
    del ids, mids, turn
    grid = np.column_stack(np.unravel_index(cells, corner_shape)).astype(np.float64)
    grid = np.concatenate((grid, 0.5 * (grid[mid_ends[:, 0]] + grid[mid_ends[:, 1]])))
    vertices = origin + grid * spacing
    regions = np.repeat(np.column_stack((front, back)), per_quad, axis=0)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return mesh, regions


#: the edge copy of a quad side (0-3 in order) when the side's edge is split: the
#: place (2 d1 + d2) of the one of the quad's two voxels that is on the separated
#: diagonal, for sep = 1 (separated: (0, 0), (1, 1)) and sep = 2 ((0, 1), (1, 0))
_COPY = np.array([[4, 3, 2], [4, 0, 2], [4, 0, 1], [4, 3, 1]], dtype=np.int64)


def _split_edges(p, cstride):
    """
    The grid edges where a label touches itself across the edge: sorted keys
    ``3 * corner + axis`` (the edge from ``corner`` along ``axis``) and which
    diagonal of the four voxels around each is separated (1: the voxels (0, 0) and
    (1, 1) in the offsets along the axes ``axis + 1`` and ``axis + 2``; 2: the others).
    """
    keys, seps = [], []
    for b in range(3):
        a, c, d, e = edge_voxels(p, b)
        shape = a.shape
        one = (a == c) & (a != d) & (a != e)     # (0, 0) and (1, 1) one label
        two = (d == e) & (d != a) & (d != c)     # (0, 1) and (1, 0) one label
        hit = np.flatnonzero(one | two)
        if not len(hit):
            continue
        a, d = a.reshape(-1)[hit], d.reshape(-1)[hit]
        one, two = one.reshape(-1)[hit], two.reshape(-1)[hit]
        # the label that passes through the edge keeps its diagonal joined; in a
        # checkerboard the smaller one does
        sep = np.where(one & two, np.where(a < d, 2, 1), np.where(one, 2, 1))
        idx = np.unravel_index(hit, shape)  # = the edge's start corner
        corner = idx[0] * cstride[0] + idx[1] * cstride[1] + idx[2] * cstride[2]
        keys.append(3 * corner.astype(np.int64) + b)
        seps.append(sep)
    if not keys:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    key = np.concatenate(keys)
    order = np.argsort(key)
    return key[order], np.concatenate(seps)[order]


#: the voxels around a grid corner, ``k = 4 d0 + 2 d1 + d2`` for the offsets ``d``: the
#: neighbour of voxel k across axis c is ``k ^ _BIT[c]``, its opposite ``k ^ 7``
_BIT = (4, 2, 1)
#: the corners of a block of ``_pinch_corners`` (8 label gathers each)
_PINCH_BLOCK = 1 << 18


def _pinch_corners(p, cells):
    """
    The grid corners among ``cells`` (flat, ascending) where a region may touch
    itself at a point: two opposite voxels of the eight around are each alone among
    them (no face neighbour of their label), or have one label that no path of face
    neighbours of that label joins there. Returns them as a mask of every corner.
    Only the corners given are read (the eight labels gathered, in blocks).
    """
    n = [s - 1 for s in p.shape]
    stride = (p.shape[1] * p.shape[2], p.shape[2], 1)
    flat = p.reshape(-1)
    offsets = [sum(stride[c] for c in range(3) if k & _BIT[c]) for k in range(8)]
    out = np.zeros(int(np.prod(n)), dtype=bool)
    for lo in range(0, len(cells), _PINCH_BLOCK):
        c = cells[lo:lo + _PINCH_BLOCK]
        i = np.unravel_index(c, n)
        base = i[0] * stride[0] + i[1] * stride[1] + i[2] * stride[2]
        v = [flat[base + o] for o in offsets]
        alone = [(v[k] != v[k ^ 4]) & (v[k] != v[k ^ 2]) & (v[k] != v[k ^ 1])
                 for k in range(8)]
        pinch = np.zeros(len(c), dtype=bool)
        for a in (0, 4, 2, 1):
            b = a ^ 7
            # two opposite voxels that are each alone (their faces are two cones)
            pinch |= alone[a] & alone[b]
            # or of one label, not joined by a path of face neighbours of that label
            joined = np.zeros(len(c), dtype=bool)
            for first in range(3):
                for second in range(3):
                    if second != first:
                        m1 = a ^ _BIT[first]
                        joined |= (v[m1] == v[a]) & (v[m1 ^ _BIT[second]] == v[a])
            pinch |= (v[a] == v[b]) & ~joined
        out[c[pinch]] = True
    return out


def _corner_copies(p, key, normal_axis, cstride):
    """
    The vertex of every quad corner, and the grid corner of every vertex: one vertex
    per used grid corner, and where a region touches itself (at the ends of split
    edges, :func:`_split_edges`, and at corners where a label holds two opposite
    voxels) one per group of the corner's quads that share edges.

    Returns
    -------
    ids : (q, 4) int
    cells : (m,) int64, the grid corner (flat) of every vertex: the used corners
      ascending, then the further copies.
    """
    q = len(key)
    n_corners = int(np.prod([s - 1 for s in p.shape]))
    used = np.zeros(n_corners, dtype=bool)
    used[key.reshape(-1)] = True
    cells = np.flatnonzero(used)
    compact = np.zeros(n_corners, dtype=np.int32 if len(cells) < 2 ** 31 else np.int64)
    compact[cells] = np.arange(len(cells), dtype=compact.dtype)
    ids = compact[key].astype(np.int64)
    del compact
    split, sep = _split_edges(p, cstride)
    cand = _pinch_corners(p, cells)
    del used
    ends = split // 3
    cand[ends] = True
    cand[ends + cstride[split % 3]] = True
    del ends
    slot_corner = key.reshape(-1).astype(np.int64)
    cslot = np.flatnonzero(cand[slot_corner])
    if not len(cslot):
        return ids, cells, np.full((q, 4), -1, np.int64), np.zeros((0, 2), np.int64)
    local = np.full(4 * q, -1, dtype=np.int64)
    local[cslot] = np.arange(len(cslot))
    # the four sides of the quads at those corners: corners s -> s + 1, along
    # u = a + 1 (sides 0, 2) or v = a + 2 (sides 1, 3), each an edge
    # `3 * lower corner + axis`
    quads = cslot // 4  # ascending
    quads = quads[np.concatenate(([True], quads[1:] != quads[:-1]))]
    k = key[quads].astype(np.int64)
    a = normal_axis[quads].astype(np.int64)
    side_axis = np.stack(((a + 1) % 3, (a + 2) % 3, (a + 1) % 3, (a + 2) % 3), axis=1)
    lo = np.stack((k[:, 0], k[:, 1], k[:, 3], k[:, 0]), axis=1)
    edge = 3 * lo + side_axis
    del side_axis, lo, a
    if len(split):
        pos = np.minimum(np.searchsorted(split, edge), len(split) - 1)
        hit = split[pos] == edge
        copy = np.where(hit, _COPY[np.arange(4)[None, :], np.where(hit, sep[pos], 0)], 4)
        del pos, hit
    else:
        copy = np.full(edge.shape, 4, dtype=np.int64)
    side_key = (5 * edge + copy).reshape(-1)
    # a side joins its corners' slots with those of the next side of the same edge
    # copy, endpoint by endpoint (the lower grid corner first), at candidate corners
    slot = 4 * quads[:, None] + np.arange(4)[None, :]
    s0, s1 = slot, np.roll(slot, -1, axis=1)
    c0, c1 = k, np.roll(k, -1, axis=1)
    first = local[np.where(c0 <= c1, s0, s1).reshape(-1)]
    second = local[np.where(c0 <= c1, s1, s0).reshape(-1)]
    del s0, s1, c0, c1, slot, k
    order = np.argsort(side_key, kind="stable")
    same = side_key[order[1:]] == side_key[order[:-1]]
    i, j = order[:-1][same], order[1:][same]
    del order, same, side_key
    rows = np.concatenate((first[i], second[i]))
    cols = np.concatenate((first[j], second[j]))
    keep = (rows >= 0) & (cols >= 0)
    rows, cols = rows[keep], cols[keep]
    del i, j, first, second, keep
    m = len(cslot)
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(m, m))
    del rows, cols
    n_comp, comp = connected_components(graph, directed=False)
    del graph
    # components never span corners: the first of a corner's components (by its
    # first slot) keeps the corner's vertex, every further one is a new vertex
    corner_of = np.zeros(n_comp, dtype=np.int64)
    corner_of[comp] = slot_corner[cslot]
    _, minslot = np.unique(comp, return_index=True)
    order = np.lexsort((minslot, corner_of))
    extra = np.zeros(n_comp, dtype=bool)
    extra[order[1:]] = corner_of[order[1:]] == corner_of[order[:-1]]
    new_id = np.full(n_comp, -1, dtype=np.int64)
    new_id[np.flatnonzero(extra)] = len(cells) + np.arange(int(extra.sum()))
    flat = ids.reshape(-1)
    moved = new_id[comp] >= 0
    flat[cslot[moved]] = new_id[comp][moved]
    cells = np.concatenate((cells, corner_of[extra]))
    ids = flat.reshape(q, 4)
    mids, mid_ends = _open_necks(ids, quads, edge, copy, len(cells))
    return ids, cells, mids, mid_ends


def _open_necks(ids, quads, edge, copy, n_vertices):
    """
    Where the two copies of a split edge still share both end vertices (a neck of
    one voxel edge, closed at both ends), a new vertex in the middle of each copy
    keeps them apart. Returns the middle vertex on every quad side (-1: none) and
    the end vertices of every middle vertex (ids from ``n_vertices`` on).
    """
    q = len(ids)
    mids = np.full((q, 4), -1, dtype=np.int64)
    rows, cols = np.nonzero(copy < 4)
    if not len(rows):
        return mids, np.zeros((0, 2), np.int64)
    qi = quads[rows]
    u, w = ids[qi, cols], ids[qi, (cols + 1) % 4]
    lo, hi = np.minimum(u, w), np.maximum(u, w)
    e = edge[rows, cols]
    pair = lo * n_vertices + hi
    order = np.argsort(e, kind="stable")
    e, pair = e[order], pair[order]
    qi, cols, cp = qi[order], cols[order], copy[rows, cols][order]
    lo, hi = lo[order], hi[order]
    start = np.flatnonzero(np.concatenate(([True], e[1:] != e[:-1])))
    neck = np.minimum.reduceat(pair, start) == np.maximum.reduceat(pair, start)
    group = np.cumsum(np.concatenate(([False], e[1:] != e[:-1])))
    sel = neck[group]  # a quad may hold several (its triangles fan from the first)
    if not sel.any():
        return mids, np.zeros((0, 2), np.int64)
    copy_key = 5 * e[sel] + cp[sel]
    uniq, first, inverse = np.unique(copy_key, return_index=True, return_inverse=True)
    mids[qi[sel], cols[sel]] = n_vertices + inverse.reshape(-1)
    ends = np.column_stack((lo[sel][first], hi[sel][first]))
    return mids, ends


def _check_affine(affine):
    try:
        A = np.asarray(affine, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"`affine` must be a 4 x 4 (or 3 x 4) matrix, got {affine!r}") from None
    if A.shape == (3, 4):
        A = np.vstack((A, [0.0, 0.0, 0.0, 1.0]))
    if A.shape != (4, 4) or not np.isfinite(A).all():
        raise ValueError(f"`affine` must be a finite 4 x 4 (or 3 x 4) matrix, got shape "
                         f"{A.shape}")
    if not abs(np.linalg.det(A[:3, :3])) > 0:
        raise ValueError("`affine` is singular: its 3 x 3 part maps the voxels to nothing")
    return A


def label_counts(labels):
    """``{label: voxel count}`` of a label volume."""
    values, counts = np.unique(np.asarray(labels), return_counts=True)
    return {int(k): int(c) for k, c in zip(values, counts)}


def junctions(labels, outside=-1):
    """
    Where three or more labels meet in a label volume (``outside`` counted as one).

    Returns
    -------
    counts : dict
      ``triple_line_edges``: grid edges around which three or more labels meet;
      ``quadruple_points``: grid corners around which four or more labels meet.
    """
    lab = check_labels(labels, outside)
    p = np.pad(lab, 1, constant_values=outside)
    edges = 0
    for axis in range(3):
        # the 4 voxels around a grid edge along `axis`
        o = [ax for ax in range(3) if ax != axis]
        sl = []
        for d0 in (0, 1):
            for d1 in (0, 1):
                s = [slice(None)] * 3
                s[o[0]] = slice(d0, p.shape[o[0]] - 1 + d0)
                s[o[1]] = slice(d1, p.shape[o[1]] - 1 + d1)
                sl.append(p[tuple(s)])
        edges += int(np.count_nonzero(_distinct(sl) >= 3))
    corners = 0
    for x in range(p.shape[0] - 1):  # slabs bound the memory of the 8-voxel stacks
        sl = [p[x + dx, dy:p.shape[1] - 1 + dy, dz:p.shape[2] - 1 + dz]
              for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
        corners += int(np.count_nonzero(_distinct(sl) >= 4))
    return {"triple_line_edges": edges, "quadruple_points": corners}


def _distinct(arrays):
    """Number of distinct values across a list of equal-shape arrays, elementwise."""
    s = np.sort(np.stack(arrays, axis=-1), axis=-1)
    return 1 + np.count_nonzero(np.diff(s, axis=-1), axis=-1)
