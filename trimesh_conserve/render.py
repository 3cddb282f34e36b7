"""
Real renderings of meshes and of interface meshes with regions: every face, lit,
off-screen (VTK, the ``plot`` extra; EGL or OSMesa on a machine without a display).

* :func:`render`: a mesh, or a mesh before and after smoothing side by side from
  the same camera, with a close-up of the patch that moved most;
* :func:`render_regions`: an interface mesh with regions, coloured per region with
  a legend, the background hidden (by default the region that covers most of the
  grid's outer box, when it covers at least a quarter of it, or the labels named in
  ``hide``), an octant cut away so that the inside shows, and the triple lines drawn
  as lines; before and after side by side.

Both return the picture as an (h, w, 3) uint8 array and write it as a PNG when given
a path (atomically; an existing file only with ``overwrite``).
"""

import os

import numpy as np

from .arrays import triangle_edges, unique_rows
from .atomic import check_output, write_bytes_atomic
from .options import check_outside

__all__ = ["render", "render_regions", "PALETTE", "isolated_fraction"]

#: region colours: 20 well-separated hues (tab20 order, the darker first)
PALETTE = np.array([
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
    (174, 199, 232), (255, 187, 120), (152, 223, 138), (255, 152, 150), (197, 176, 213),
    (196, 156, 148), (247, 182, 210), (199, 199, 199), (219, 219, 141), (158, 218, 229),
]) / 255.0
_SURFACE = (0.62, 0.70, 0.86)
_BACKGROUND = (1.0, 1.0, 1.0)


def _vtk():
    try:  # VTK is an extra (plot): loaded on the first picture only
        from vtkmodules.util import numpy_support
        import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (the rendering backend)
        import vtkmodules.vtkRenderingFreeType  # noqa: F401  (text)
        import vtkmodules.vtkInteractionStyle  # noqa: F401  (needed by the window)
        import vtk  # (the same extra)
    except ImportError as exc:
        raise ValueError("rendering needs VTK: pip install 'trimesh-conserve[plot]'") from exc
    return vtk, numpy_support


def _cells(vertices, cells, k):
    """vtkPolyData of the points and the cells of ``k`` points each (3: faces, 2: lines)."""
    vtk, ns = _vtk()
    points = vtk.vtkPoints()
    points.SetData(ns.numpy_to_vtk(np.ascontiguousarray(vertices, dtype=np.float64),
                                   deep=True))
    c = np.ascontiguousarray(cells, dtype=np.int64)
    array = vtk.vtkCellArray()
    array.SetData(ns.numpy_to_vtkIdTypeArray(np.arange(0, k * len(c) + 1, k, dtype=np.int64),
                                             deep=True),
                  ns.numpy_to_vtkIdTypeArray(c.reshape(-1), deep=True))
    pd = vtk.vtkPolyData()
    pd.SetPoints(points)
    if k == 3:
        pd.SetPolys(array)
    else:
        pd.SetLines(array)
    return pd


def _polydata(vertices, faces, colours=None):
    pd = _cells(vertices, faces, 3)
    if colours is not None:
        _, ns = _vtk()
        c = ns.numpy_to_vtk(np.ascontiguousarray(np.round(colours * 255), dtype=np.uint8),
                            deep=True)
        c.SetName("colours")
        pd.GetCellData().SetScalars(c)
    return pd


def _lines(vertices, edges):
    return _cells(vertices, edges, 2)


def _actor(pd, colour=_SURFACE, lines=False):
    vtk, _ = _vtk()
    mapper = vtk.vtkPolyDataMapper()
    mapper.SetInputData(pd)
    if pd.GetCellData().GetScalars() is not None:
        mapper.SetScalarModeToUseCellData()
        mapper.SetColorModeToDirectScalars()
    else:
        mapper.ScalarVisibilityOff()
    actor = vtk.vtkActor()
    actor.SetMapper(mapper)
    prop = actor.GetProperty()
    prop.SetColor(*colour)
    if lines:
        prop.SetLineWidth(2.0)
        prop.LightingOff()
    else:
        prop.SetInterpolationToFlat()  # faces as they are: noise and steps show
        prop.SetAmbient(0.25)
        prop.SetDiffuse(0.75)
        prop.SetSpecular(0.0)
        prop.BackfaceCullingOff()
    return actor


def _text(renderer, text, size=16):
    vtk, _ = _vtk()
    t = vtk.vtkTextActor()
    t.SetInput(text)
    p = t.GetTextProperty()
    p.SetFontSize(size)
    p.SetColor(0.1, 0.1, 0.1)
    t.SetPosition(10, 10)
    renderer.AddViewProp(t)


def _renderer(window, viewport, camera=None):
    vtk, _ = _vtk()
    r = vtk.vtkRenderer()
    r.SetViewport(*viewport)
    r.SetBackground(*_BACKGROUND)
    if camera is not None:
        r.SetActiveCamera(camera)
    # a key light and a fill light from the camera's side
    r.LightFollowCameraOn()
    window.AddRenderer(r)
    return r


def _window(size):
    vtk, _ = _vtk()
    # without a display, go to the off-screen (EGL) window at once rather than try X
    egl = getattr(vtk, "vtkEGLRenderWindow", None)
    w = egl() if egl is not None and not os.environ.get("DISPLAY") else vtk.vtkRenderWindow()
    w.SetOffScreenRendering(1)
    w.SetSize(int(size[0]), int(size[1]))
    w.SetMultiSamples(0)
    return w


def _capture(window, path, overwrite):
    vtk, ns = _vtk()
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.ReadFrontBufferOff()
    grab.Update()
    image = grab.GetOutput()
    w, h, _ = image.GetDimensions()
    pixels = ns.vtk_to_numpy(image.GetPointData().GetScalars()).reshape(h, w, -1)[::-1, :, :3]
    if path is not None:
        writer = vtk.vtkPNGWriter()
        writer.WriteToMemoryOn()
        writer.SetInputData(image)
        writer.Write()
        data = ns.vtk_to_numpy(writer.GetResult()).tobytes()
        check_output(path, overwrite=overwrite)
        write_bytes_atomic(data, path)
    window.Finalize()
    return np.ascontiguousarray(pixels)


def _view(renderer, centre, radius, direction=(1.0, 0.7, 0.9)):
    cam = renderer.GetActiveCamera()
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    cam.SetFocalPoint(*centre)
    cam.SetPosition(*(np.asarray(centre) + d * radius * 3.2))
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    cam.SetViewUp(*up)
    cam.SetViewAngle(30.0)
    renderer.ResetCameraClippingRange()
    return cam


def _bounds(vertices):
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return (lo + hi) / 2.0, max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-300)


def _closeup(before, after, faces):
    """Centre, radius and viewing direction of the patch that moved most."""
    move = np.linalg.norm(after - before, axis=1)
    i = int(np.argmax(move))
    edge = np.linalg.norm(after[faces[:, 0]] - after[faces[:, 1]], axis=1).mean()
    near = np.linalg.norm(after - after[i], axis=1) < 12 * edge
    f = faces[near[faces].any(axis=1)]
    n = np.cross(after[f[:, 1]] - after[f[:, 0]], after[f[:, 2]] - after[f[:, 0]]).sum(axis=0)
    norm = np.linalg.norm(n)
    direction = n / norm if norm > 0 else np.array([1.0, 0.7, 0.9])
    size = np.linalg.norm(after.max(axis=0) - after.min(axis=0)) / 2.0
    return after[i], min(14 * edge, 0.3 * size), direction + 0.3 * np.array([0.3, 0.2, 0.4])


def render(mesh, path=None, *, before=None, captions=None, size=None, closeup=True,
           overwrite=False):
    """
    A lit rendering of every face of a mesh; with ``before``, the mesh before and after
    side by side from one camera, and (``closeup``) a second row that looks close at
    the patch that moved most.

    Parameters
    ----------
    mesh : trimesh.Trimesh
      The mesh (after smoothing, when ``before`` is given).
    path : str, optional
      Write the picture as a PNG.
    before : trimesh.Trimesh, optional
      The mesh before smoothing: the same faces, other positions.
    captions : (str, str), optional
      The captions of the two panels (``before``, ``after``).
    size : (int, int), optional
      Width and height in pixels.

    Returns
    -------
    image : (h, w, 3) uint8
    """
    after_v = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    pair = before is not None
    if pair and np.shape(before.vertices) != after_v.shape:
        raise ValueError("`before` must have the vertices of `mesh` (the same mesh before "
                         "smoothing)")
    before_v = np.asarray(before.vertices, dtype=np.float64) if pair else None
    rows = 2 if pair and closeup else 1
    cols = 2 if pair else 1
    size = size or (cols * 800, rows * 640)
    window = _window(size)
    centre, radius = _bounds(after_v)
    panels = [(before_v, (captions or ("before", "after"))[0]), (after_v, (captions or (
        "", "after"))[1])] if pair else [(after_v, (captions or ("", ""))[-1])]
    top = 0.0 if rows == 1 else 0.5
    camera = None
    data = [_polydata(v, faces) for v, _ in panels]  # one copy each, for both rows
    for k, (_, caption) in enumerate(panels):
        r = _renderer(window, (k / cols, top, (k + 1) / cols, 1.0), camera)
        r.AddActor(_actor(data[k]))
        if camera is None:
            camera = _view(r, centre, radius)
        if caption:
            _text(r, caption)
    if rows == 2:
        c, rad, direction = _closeup(before_v, after_v, faces)
        # only the faces near the patch: the close-ups cost next to nothing
        near = np.linalg.norm(after_v - c, axis=1) < 4 * rad
        patch = faces[near[faces].any(axis=1)]
        cam = None
        for k, (v, _) in enumerate(panels):
            r = _renderer(window, (k / cols, 0.0, (k + 1) / cols, 0.5), cam)
            r.AddActor(_actor(_polydata(v, patch)))
            if cam is None:
                cam = _view(r, c, rad, direction)
            _text(r, f"close-up, {('before', 'after')[k]}: the patch that moved most")
    for r in _renderers(window):
        r.ResetCameraClippingRange()
    return _capture(window, path, overwrite)


def _renderers(window):
    rs = window.GetRenderers()
    rs.InitTraversal()
    return [rs.GetNextItem() for _ in range(rs.GetNumberOfItems())]


def background_label(mesh, regions, outside=-1):
    """
    The label that covers most of the grid's outer box, if it covers at least a
    quarter of it (the background of a segmentation), else None.
    """
    r = np.asarray(regions)
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    box = (r == outside).any(axis=1)
    if not box.any():
        return None
    area = np.linalg.norm(np.cross(v[f[box, 1]] - v[f[box, 0]], v[f[box, 2]] - v[f[box, 0]]),
                          axis=1)
    inner = np.where(r[box, 0] == outside, r[box, 1], r[box, 0])
    labels, idx = np.unique(inner, return_inverse=True)
    share = np.bincount(idx, weights=area) / area.sum()
    best = int(np.argmax(share))
    return int(labels[best]) if share[best] >= 0.25 else None


def _triple_edges(faces, regions, n):
    """Edges around which three or more labels meet."""
    edges, halfedge_edge, _, _ = triangle_edges(np.asarray(faces, dtype=np.int64), n)
    face = np.repeat(np.arange(len(faces)), 3)
    pairs = unique_rows(np.column_stack((
        np.concatenate((halfedge_edge, halfedge_edge)),
        np.concatenate((regions[face, 0], regions[face, 1])))))
    count = np.bincount(pairs[:, 0], minlength=len(edges))
    return edges[count >= 3]


def render_regions(mesh, regions, path=None, *, before=None, outside=-1, hide=None,
                   cutaway=True, triple_lines=True, captions=None, size=None,
                   overwrite=False):
    """
    A rendering of an interface mesh with regions: every region in its own colour
    (a legend for up to 20), the background hidden, an octant cut away, the triple
    lines drawn; with ``before``, before and after side by side from one camera.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    regions : (F, 2) int
      ``(front, back)`` of every face.
    before : trimesh.Trimesh, optional
      The same mesh before smoothing.
    outside : int
      The label beyond the grid: never drawn.
    hide : sequence of int, optional
      Labels not to draw. Default: the background (:func:`background_label`).
    cutaway : bool
      Leave out the faces in the octant of the bounding box nearest to the camera,
      so that the inside shows.
    triple_lines : bool
      Draw the edges where three or more labels meet as dark lines.

    Returns
    -------
    image : (h, w, 3) uint8
    """
    outside = check_outside(outside)
    r = np.asarray(regions, dtype=np.int64)
    v_after = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if hide is None:
        bg = background_label(mesh, r, outside)
        hidden = set() if bg is None else {bg}
    else:
        hidden = {int(x) for x in np.atleast_1d(hide)}
    hidden.add(outside)
    # each face in the colour of a region it bounds that is drawn: its back, else
    # its front; faces between hidden labels only are left out
    back_ok = ~np.isin(r[:, 1], list(hidden))
    front_ok = ~np.isin(r[:, 0], list(hidden))
    owner = np.where(back_ok, r[:, 1], r[:, 0])
    keep = back_ok | front_ok
    labels = np.unique(np.concatenate((r[back_ok, 1], r[front_ok, 0])))
    # a colour per label of the mesh, hidden or not: hiding one recolours nothing
    every = np.unique(r[r != outside])
    colour_of = {int(k): PALETTE[i % len(PALETTE)] for i, k in enumerate(every)}
    shown = np.unique(faces[keep]) if keep.any() else np.arange(len(v_after))
    centre, radius = _bounds(v_after[shown])
    direction = np.array([1.0, 0.7, 0.9])
    if cutaway:
        c = v_after[faces[keep]].mean(axis=1)
        lo, hi = v_after.min(axis=0), v_after.max(axis=0)
        mid = (lo + hi) / 2
        corner = np.sign(direction)
        inside = ((c - mid) * corner > 0).all(axis=1)
        kept = np.flatnonzero(keep)
        keep[kept[inside]] = False
    idx = np.flatnonzero(keep)
    colours = np.array([colour_of[int(k)] for k in owner[idx]]) if len(idx) else np.zeros((0, 3))
    pair = before is not None
    cols = 2 if pair else 1
    size = size or (cols * 800, 720)
    window = _window(size)
    tri = _triple_edges(faces[idx], r[idx], len(v_after)) if triple_lines and len(idx) else None
    panels = ([(np.asarray(before.vertices, dtype=np.float64), "before"), (v_after, "after")]
              if pair else [(v_after, "")])
    camera = None
    for k, (v, default) in enumerate(panels):
        ren = _renderer(window, (k / cols, 0.0, (k + 1) / cols, 1.0), camera)
        ren.AddActor(_actor(_polydata(v, faces[idx], colours)))
        if tri is not None and len(tri):
            ren.AddActor(_actor(_lines(v, tri), colour=(0.08, 0.08, 0.08), lines=True))
        if camera is None:
            camera = _view(ren, centre, radius, direction)
        caption = (captions[k] if captions else default)
        if caption:
            _text(ren, caption)
        if k == cols - 1 and len(labels) <= 20:
            _legend(ren, labels, colour_of)
    return _capture(window, path, overwrite)


def _legend(renderer, labels, colour_of):
    vtk, _ = _vtk()
    legend = vtk.vtkLegendBoxActor()
    legend.SetNumberOfEntries(len(labels))
    marker = vtk.vtkSphereSource()
    marker.Update()
    for i, k in enumerate(labels):
        legend.SetEntry(i, marker.GetOutput(), f"region {int(k)}", tuple(colour_of[int(k)]))
    legend.GetPositionCoordinate().SetCoordinateSystemToNormalizedViewport()
    height = min(0.9, 0.045 * len(labels))
    legend.GetPositionCoordinate().SetValue(0.86, 0.95 - height)
    legend.GetPosition2Coordinate().SetCoordinateSystemToNormalizedViewport()
    legend.GetPosition2Coordinate().SetValue(0.13, height)
    legend.UseBackgroundOff()
    legend.BorderOff()
    renderer.AddViewProp(legend)


def isolated_fraction(image, background=_BACKGROUND, tolerance=24):
    """
    The share of the drawn (not background) pixels of a picture that differ by more
    than ``tolerance`` grey levels from at least 3 of their 4 neighbours: speckle.
    """
    img = np.asarray(image, dtype=np.int32)
    bg = np.round(np.asarray(background) * 255).astype(np.int32)
    drawn = (np.abs(img - bg).max(axis=2) > 8)
    core = img[1:-1, 1:-1]
    differ = np.zeros(core.shape[:2], dtype=np.int32)
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        other = img[1 + dy:img.shape[0] - 1 + dy, 1 + dx:img.shape[1] - 1 + dx]
        differ += (np.abs(core - other).max(axis=2) > tolerance)
    d = drawn[1:-1, 1:-1]
    return float(np.count_nonzero((differ >= 3) & d) / max(np.count_nonzero(d), 1))
