"""
Label images (2-D) to polygon maps: the boundary chains between the labels of a
pixel image as one ``Path2D``, with the two regions of every chain, and the measures
of such maps (region areas, shapely polygons).

Pixel ``(i, j)`` covers ``[j, j+1] x [i, i+1]`` times ``spacing`` plus ``origin``
(x along the columns, y along the rows; ``spacing`` and ``origin`` are given in
``(x, y)`` order). Every pixel edge between two labels, and every edge on the image
border (between ``outside`` and a label), is a segment oriented with the smaller
label on its left. Segments join into chains at grid corners where exactly two
segments meet; chains end at junctions (three or more segments: three or more
regions, or a region touching itself at a corner) and at the image corners, or close
on themselves.

Where a region touches itself only at a pixel corner (a checkerboard of two labels
around a corner), the corner is one vertex, shared by four chains, and counts as a
junction: smoothing holds it fixed. Each region's polygon stays valid: the pieces
meeting there are the components of a MultiPolygon, or a hole touching its shell at
that point, both valid in shapely.

The area of region R is ``A_R = 1/2 sum_s sigma_R(s) (a_s x b_s)`` over its segments
``a_s -> b_s``, ``sigma_R = +1`` where R is on the left, ``-1`` on the right (see
REGIONS.md, the plane), computed about each region's own centre.
"""

import numpy as np
import shapely
from trimesh.path import Path2D
from trimesh.path.entities import Line

from ..adapters import PathAdapter
from ..options import check_finite
from ..tables import CurveTable

__all__ = ["image_interfaces", "region_areas", "region_polygons", "path_segments",
           "areas_about_centres", "vertex_roles", "junction_angles", "RegionPathAdapter"]


def _ranks(prev):
    """
    For every segment of chains given by ``prev`` (-1 at a head): the head of its
    chain and its distance from it, by pointer doubling (log n passes).
    """
    n = len(prev)
    head = np.where(prev < 0, np.arange(n), prev)
    rank = (prev >= 0).astype(np.int64)
    up = prev.copy()
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2)))) + 1)):
        ok = up >= 0
        if not ok.any():
            break
        idx = np.nonzero(ok)[0]
        anc = up[idx]
        rank_new = rank.copy()
        rank_new[idx] = rank[idx] + rank[anc]
        up_new = up.copy()
        up_new[idx] = up[anc]
        head_new = head.copy()
        head_new[idx] = head[anc]
        rank, up, head = rank_new, up_new, head_new
    return head, rank


def _cut_cycles(prev):
    """Make the smallest segment of every closed loop (no head) its head."""
    n = len(prev)
    low = np.arange(n)
    up = prev.copy()
    for _ in range(int(np.ceil(np.log2(max(n, 2)))) + 2):
        ok = up >= 0
        idx = np.nonzero(ok)[0]
        if not len(idx):
            break
        anc = up[idx]
        low_new = low.copy()
        low_new[idx] = np.minimum(low[idx], low[anc])
        up_new = up.copy()
        up_new[idx] = up[anc]
        low, up = low_new, up_new
    # on a path every pointer has run off its head by now; on a loop none has
    loop = up >= 0
    cut = loop & (low == np.arange(n))
    prev = prev.copy()
    prev[cut] = -1
    return prev


def image_interfaces(lab, spacing, origin, outside):
    """
    The boundary chains of a checked 2-D int64 label image (see
    :func:`trimesh_conserve.interfaces_from_labels`): ``(path, regions)``.
    """
    H, W = lab.shape
    p = np.pad(lab, 1, constant_values=outside)  # p[i + 1, j + 1] = lab[i, j]
    stride = W + 1  # grid corner (row a, column b) has id a * (W + 1) + b
    # vertical edges x = b, rows a: from (b, a) up to (b, a + 1); left is pixel (a, b - 1)
    left_v, right_v = p[1:-1, :-1], p[1:-1, 1:]
    a, b = np.nonzero(left_v != right_v)
    start = [a * stride + b]
    end = [(a + 1) * stride + b]
    left = [left_v[a, b]]
    right = [right_v[a, b]]
    # horizontal edges y = a, columns b: from (b, a) to (b + 1, a); left is pixel (a, b)
    left_h, right_h = p[1:, 1:-1], p[:-1, 1:-1]
    a, b = np.nonzero(left_h != right_h)
    start.append(a * stride + b)
    end.append(a * stride + b + 1)
    left.append(left_h[a, b])
    right.append(right_h[a, b])
    start, end = np.concatenate(start), np.concatenate(end)
    left, right = np.concatenate(left), np.concatenate(right)
    # the smaller label on the left: along a chain the pair is constant, so every
    # inner vertex has one segment in and one out
    flip = left > right
    start, end = np.where(flip, end, start), np.where(flip, start, end)
    left, right = np.where(flip, right, left), np.where(flip, left, right)
    n_corners = (H + 1) * stride
    degree = np.bincount(start, minlength=n_corners) + np.bincount(end, minlength=n_corners)
    ends = degree != 2
    ends[[0, W, H * stride, H * stride + W]] = True  # image corners stay: chains end there
    out_of = np.full(n_corners, -1, dtype=np.int64)
    inner = ~ends[start]
    out_of[start[inner]] = np.nonzero(inner)[0]
    nxt = np.where(ends[end], -1, out_of[end])
    prev = np.full(len(start), -1, dtype=np.int64)
    has = nxt >= 0
    prev[nxt[has]] = np.nonzero(has)[0]
    head, rank = _ranks(_cut_cycles(prev))
    order = np.lexsort((rank, head))
    h = head[order]
    first = np.r_[True, h[1:] != h[:-1]]
    chain_start = np.nonzero(first)[0]
    last = np.r_[chain_start[1:], len(order)] - 1
    # points: the start of every segment in order, then the end of each chain's last
    pts = np.insert(start[order], last + 1, end[order[last]])
    used, pts = np.unique(pts, return_inverse=True)
    row, col = np.divmod(used, stride)
    vertices = np.column_stack([origin[0] + col * spacing[0], origin[1] + row * spacing[1]])
    bounds = chain_start + np.arange(len(chain_start))  # shifted by the inserted ends
    pieces = np.split(pts.astype(np.int64), bounds[1:])
    entities = [Line(points=q) for q in pieces]
    regions = np.column_stack([left[order[chain_start]], right[order[chain_start]]])
    path = Path2D(entities=entities, vertices=vertices, process=False)
    return path, regions.astype(np.int64)


def path_segments(path, regions):
    """
    Every segment of a region path: ``(a, b, left, right)``, with ``a``, ``b``
    (S,) vertex indices and the two regions of the segment's entity.
    """
    regions = np.asarray(regions)
    if regions.ndim != 2 or regions.shape[1] != 2 or len(regions) != len(path.entities):
        raise ValueError(f"`regions` must be ({len(path.entities)}, 2): the (left, right) "
                         f"labels of every entity of the path, got shape {regions.shape}")
    pts = [np.asarray(e.points, dtype=np.int64) for e in path.entities]
    counts = np.array([len(q) - 1 for q in pts], dtype=np.int64)
    if (counts < 1).any():
        raise ValueError("every entity of a region path needs at least two points")
    allp = np.concatenate(pts)
    firsts = np.cumsum(np.r_[0, counts + 1])[:-1]
    keep = np.ones(len(allp), dtype=bool)
    keep[firsts + counts] = False  # the last point of an entity starts no segment
    a = allp[keep]
    b = allp[np.nonzero(keep)[0] + 1]
    ent = np.repeat(np.arange(len(pts)), counts)
    return a, b, regions[ent, 0], regions[ent, 1]


def areas_about_centres(V, a, b, left, right):
    """
    ``(labels, areas)`` of the regions on either side of segments ``a -> b``
    (``left`` on the left): the shoelace sum about each region's own centre, so that
    its terms stay of the region's size and a small region far from the others keeps
    its area to its own round-off.
    """
    V = np.asarray(V, dtype=np.float64)
    labels, inv = np.unique(np.r_[left, right], return_inverse=True)
    ends = np.r_[a, a]
    count = np.bincount(inv, minlength=len(labels))
    centre = np.column_stack([np.bincount(inv, weights=V[ends, c], minlength=len(labels))
                              for c in range(2)]) / np.maximum(count, 1)[:, None]
    pa = V[ends] - centre[inv]
    pb = V[np.r_[b, b]] - centre[inv]
    sign = np.r_[np.ones(len(a)), -np.ones(len(a))]
    cross = 0.5 * sign * (pa[:, 0] * pb[:, 1] - pa[:, 1] * pb[:, 0])
    return labels, np.bincount(inv, weights=cross, minlength=len(labels))


def vertex_roles(path, regions):
    """
    ``(degree, border)`` of every vertex of a region map: how many segments meet
    there (2 inside a chain, 3 or more at a junction), and whether it lies on the
    map's bounding box (the image border).
    """
    a, b, _, _ = path_segments(path, regions)
    V = np.asarray(path.vertices)
    degree = np.bincount(np.r_[a, b], minlength=len(V))
    border = ((V == V.min(axis=0)) | (V == V.max(axis=0))).any(axis=1)
    return degree, border


def region_areas(path, regions, outside=-1):
    """
    Every region's area: ``{label: area}``, ``outside`` left out.

    The shoelace sum over each region's boundary segments, about the region's own
    centre (exact to round-off also far from the origin, and for a small region in
    a large map).

    Examples
    --------
    >>> import numpy as np, trimesh_conserve as tc
    >>> img = np.array([[1, 1, 2], [1, 3, 2]])
    >>> path, regions = tc.interfaces_from_labels(img, spacing=(0.5, 2.0))
    >>> {k: float(v) for k, v in tc.region_areas(path, regions).items()}
    {1: 3.0, 2: 2.0, 3: 1.0}
    """
    a, b, left, right = path_segments(path, regions)
    labels, area = areas_about_centres(path.vertices, a, b, left, right)
    return {int(k): float(v) for k, v in zip(labels, area) if k != outside}


def region_polygons(path, regions, outside=-1):
    """
    Every region as a shapely ``Polygon`` or ``MultiPolygon``: ``{label: polygon}``.

    The faces of the map (shapely's ``polygonize`` of all chains) are given to the
    region on their inside: the region on the left of a face's counter-clockwise
    exterior. A region's faces share no edge (every edge separates two labels), so
    a region of several pieces is the ``MultiPolygon`` of its faces. Every polygon
    is valid, holes included; neighbours share their boundary vertex for vertex, so
    their intersections have zero area and their union is the whole map.
    """
    a, b, left, right = path_segments(path, regions)
    V = np.asarray(path.vertices, dtype=np.float64)
    lines = shapely.linestrings(np.stack([V[a], V[b]], axis=1))
    faces = np.asarray(shapely.get_parts(shapely.polygonize(lines)))
    if not len(faces):
        return {}
    faces = shapely.orient_polygons(faces)  # exteriors counter-clockwise
    ring = shapely.get_exterior_ring(faces)
    p0 = shapely.get_coordinates(shapely.get_point(ring, 0))
    p1 = shapely.get_coordinates(shapely.get_point(ring, 1))
    # which segment is the first edge of each exterior, and which way it runs: the
    # ring's points are the path's own coordinates, found back by exact equality
    nv, nf = len(V), len(faces)
    _, inv = np.unique(np.vstack([V, p0, p1]), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    vertex_of = np.full(inv.max() + 1, -1, dtype=np.int64)
    vertex_of[inv[:nv]] = np.arange(nv)
    q0, q1 = vertex_of[inv[nv:nv + nf]], vertex_of[inv[nv + nf:]]
    keys = a * nv + b
    sort = np.argsort(keys)

    def find(i, j):
        k = i * nv + j
        pos = np.minimum(np.searchsorted(keys[sort], k), len(keys) - 1)
        hit = (keys[sort][pos] == k) & (i >= 0) & (j >= 0)
        return np.where(hit, sort[pos], -1)

    fwd, bwd = find(q0, q1), find(q1, q0)
    label = np.where(fwd >= 0, left[np.maximum(fwd, 0)], right[np.maximum(bwd, 0)])
    if ((fwd < 0) & (bwd < 0)).any():  # pragma: no cover - polygonize keeps coordinates
        raise ValueError("a face of the map has an edge that is no segment of the path")
    out = {}
    order = np.argsort(label, kind="stable")
    labs, first = np.unique(label[order], return_index=True)
    for lab, group in zip(labs, np.split(order, first[1:])):
        if lab == outside:
            continue
        parts = faces[group]
        out[int(lab)] = parts[0] if len(parts) == 1 else shapely.MultiPolygon(list(parts))
    return out


class RegionPathAdapter:
    """
    A region map (``Path2D`` and ``regions``) as curves for the curve smoothers:
    one curve per entity (closed where the entity returns to its first vertex), so
    that no operation reaches across a junction. The vertices that more than one
    curve point use (junctions, and the ends of chains) stay fixed; every other
    point belongs to one chain, whose two regions are all that its moves touch. An
    exact curve operation keeps the signed area under its chain, and with it both
    regions' areas. Points of a chain along the image border slide along it (their
    chords lie on the border), and the image corners end chains, so they stay.

    The interface is :class:`trimesh_conserve.adapters.PathAdapter`'s.
    """

    kind = "curve"

    def __init__(self, path, regions, outside=-1):
        if not isinstance(path, Path2D):
            raise ValueError(f"a region map is a trimesh.path.Path2D, got {type(path).__name__}")
        a, _, _, _ = path_segments(path, regions)  # checks the shapes
        vertices = np.asarray(path.vertices, dtype=np.float64)
        if vertices.shape[1] != 2 or not len(a):
            raise ValueError("a region map needs 2-D vertices and at least one segment")
        check_finite(vertices, "path vertices")
        pts = [np.asarray(e.points, dtype=np.int64) for e in path.entities]
        closed = np.array([len(q) > 2 and q[0] == q[-1] for q in pts], dtype=bool)
        chunks = [q[:-1] if c else q for q, c in zip(pts, closed)]
        sizes = np.array([len(q) for q in chunks], dtype=np.int64)
        offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        vertex_index = np.concatenate(chunks)
        use = np.bincount(vertex_index, minlength=len(vertices))
        self.path = path
        self.regions = np.asarray(regions, dtype=np.int64)
        self.outside = outside
        self.vertices = vertices
        self.vertex_index = vertex_index
        self.shared = use[vertex_index] > 1
        self.curves = CurveTable(vertices[vertex_index], offsets, closed)
        self.discretised = False

    # the curve points of given vertices: the same lookup as the drawing adapter's
    map_vertex_indices = PathAdapter.map_vertex_indices

    def to_path2d(self, points):
        """A new Path2D with the same entities and the curve ``points`` written back."""
        out = self.path.copy()
        vertices = self.vertices.copy()
        vertices[self.vertex_index] = np.asarray(points, dtype=np.float64)
        out.vertices = vertices
        return out


def junction_angles(path, regions, outside=-1, segments=3):
    """
    The angles between the chains at every inner triple junction of a region map:
    each chain's direction taken from the junction to its point ``segments``
    segments along (or its far end), the three directions sorted around the
    junction and the angles between neighbours (they add to 360).

    Equal-energy boundaries meet at 120 degrees; pixel maps start at 90/90/180.

    Returns
    -------
    vertices : (J,) int
      The triple junctions (``path.vertices`` indices) off the border.
    angles : (J, 3) float
      Degrees.
    """
    regions = np.asarray(regions)
    path_segments(path, regions)  # checks the shapes
    V = np.asarray(path.vertices, dtype=np.float64)
    pts = [np.asarray(e.points, dtype=np.int64) for e in path.entities]
    n = np.array([len(q) for q in pts], dtype=np.int64)
    flat = np.concatenate(pts)
    lo = np.cumsum(np.r_[0, n])[:-1]
    hi = lo + n - 1
    k = np.minimum(segments, n - 1)
    # both ends of every entity: (junction, the point k segments in)
    ends = np.r_[flat[lo], flat[hi]]
    inner = np.r_[flat[lo + k], flat[hi - k]]
    count = np.bincount(ends, minlength=len(V))
    closed = np.r_[flat[lo] == flat[hi], flat[lo] == flat[hi]]
    touches_out = np.zeros(len(V), dtype=bool)
    ent_out = (regions == outside).any(axis=1)
    touches_out[np.r_[flat[lo], flat[hi]][np.r_[ent_out, ent_out]]] = True
    keep = ~closed & (count[ends] == 3) & ~touches_out[ends]
    order = np.argsort(ends[keep], kind="stable")
    J = ends[keep][order].reshape(-1, 3)[:, 0]
    d = (V[inner[keep][order]] - V[ends[keep][order]]).reshape(-1, 3, 2)
    theta = np.sort(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    gaps = np.diff(np.concatenate([theta, theta[:, :1] + 2 * np.pi], axis=1), axis=1)
    return J, np.degrees(gaps)
