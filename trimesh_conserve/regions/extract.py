"""
Label volumes (a label per voxel: Potts grain growth, CT/MRI segmentations) and the
interface meshes between their labels: checking, extraction, junction counts.
"""

import numpy as np
import trimesh

from ..options import check_origin, check_outside, check_spacing

__all__ = ["check_labels", "interfaces_from_labels", "label_counts", "junctions"]


def check_labels(labels, outside=-1):
    """
    A label volume as a 3-D int64 array, checked.

    Raises
    ------
    ValueError
      For labels that are not 3-D, not integer or bool, empty, or that use the
      ``outside`` label.
    """
    a = np.asarray(labels)
    if a.dtype == bool:
        a = a.astype(np.int64)
    elif not np.issubdtype(a.dtype, np.integer):
        raise ValueError(
            f"labels must be integer or bool, got dtype {a.dtype}: round or cast a label "
            "image first (`labels.astype(int)`); a float image is not a labelling")
    if a.ndim != 3:
        raise ValueError(f"labels must be a 3-D array (one label per voxel), got shape "
                         f"{a.shape}; a 2-D image: `labels[:, :, None]`")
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


def interfaces_from_labels(labels, spacing=(1, 1, 1), origin=(0, 0, 0), outside=-1,
                           affine=None):
    """
    The interfaces between the labels of a voxel volume, as one mesh with regions.

    Every voxel face between two different labels becomes two triangles, and so does
    every face on the grid's outer box (between ``outside`` and a label). Vertices are
    the used corners of the grid, in world coordinates: voxel ``(i, j, k)`` spans
    ``origin + [i, i+1] x [j, j+1] x [k, k+1] * spacing``.

    Parameters
    ----------
    labels : (nx, ny, nz) int or bool
    spacing : (3,) float
      Voxel size along each axis.
    origin : (3,) float
      The corner of voxel (0, 0, 0).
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
      ``process=False``; non-manifold where three or more regions meet, and where a
      region touches itself across a voxel edge or corner.
    regions : (F, 2) int64
      ``(front, back)`` of every face: its normal points into ``front``.

    Notes
    -----
    Every region's staircase volume (:func:`region_volumes`) equals its voxel count
    times the voxel volume to round-off (``|det|`` of the affine's 3 x 3 part).
    """
    if affine is not None:
        A = _check_affine(affine)
        if not (np.array_equal(np.asarray(spacing, dtype=float), np.ones(3))
                and np.array_equal(np.asarray(origin, dtype=float), np.zeros(3))):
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
    lab = check_labels(labels, outside)
    spacing = check_spacing(spacing)
    origin = check_origin(origin)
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
    key = np.concatenate(keys)                           # (q, 4) corner keys
    del keys
    front = np.concatenate(fronts).astype(np.int64)
    back = np.concatenate(backs).astype(np.int64)
    used = np.zeros(int(np.prod(corner_shape)), dtype=bool)
    used[key.reshape(-1)] = True
    cells = np.flatnonzero(used)
    compact = np.zeros(len(used), dtype=np.int32 if len(cells) < 2 ** 31 else np.int64)
    compact[cells] = np.arange(len(cells), dtype=compact.dtype)
    del used
    ids = compact[key]
    del key, compact
    faces = np.zeros((2 * len(ids), 3), np.int64)
    faces[0::2] = ids[:, [0, 1, 2]]
    faces[1::2] = ids[:, [0, 2, 3]]
    del ids
    grid = np.column_stack(np.unravel_index(cells, corner_shape)).astype(np.float64)
    vertices = origin + grid * spacing
    regions = np.repeat(np.column_stack((front, back)), 2, axis=0)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return mesh, regions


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
