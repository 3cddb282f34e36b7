"""Every input check has its own test: bad input gives a ValueError that says what to do."""

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve.samples import pixel_disk


@pytest.fixture
def mesh():
    return trimesh.creation.icosphere(2)


@pytest.fixture
def path():
    return pixel_disk()


def test_nan_vertices(mesh):
    v = mesh.vertices.copy()
    v[3, 1] = np.nan
    bad = trimesh.Trimesh(v, mesh.faces, process=False)
    with pytest.raises(ValueError, match="NaN or inf"):
        tc.smooth(bad)


def test_inf_vertices(mesh):
    v = mesh.vertices.copy()
    v[0, 0] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        tc.smooth(trimesh.Trimesh(v, mesh.faces, process=False))


def test_nan_path_vertices(path):
    p = path.copy()
    v = p.vertices.copy()
    v[2] = np.nan
    p.vertices = v
    with pytest.raises(ValueError, match="NaN or inf"):
        tc.smooth(p)


def test_no_faces():
    empty = trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False)
    with pytest.raises(ValueError, match="no faces"):
        tc.smooth(empty)


def test_out_of_range_faces(mesh):
    faces = mesh.faces.copy()
    faces[0, 0] = len(mesh.vertices) + 5
    bad = trimesh.Trimesh(mesh.vertices, faces, process=False, validate=False)
    with pytest.raises(ValueError, match="must lie in"):
        tc.smooth(bad)


def test_inconsistent_winding(mesh):
    faces = mesh.faces.copy()
    faces[0] = faces[0, ::-1]
    with pytest.raises(ValueError, match="fix_normals"):
        tc.smooth(trimesh.Trimesh(mesh.vertices, faces, process=False))


def test_negative_volume(mesh):
    inside_out = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    with pytest.raises(ValueError, match="negative volume"):
        tc.smooth(inside_out, "volume-node")


def test_non_manifold_edges():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(ValueError, match="non-manifold"):
        tc.smooth(trimesh.Trimesh(v, f, process=False))


def test_duplicate_faces_are_named(mesh):
    f = np.vstack((mesh.faces, mesh.faces[:2]))
    with pytest.raises(ValueError, match="unique_faces"):
        tc.smooth(trimesh.Trimesh(mesh.vertices, f, process=False))


def test_non_manifold_option_value(mesh):
    with pytest.raises(ValueError, match="non_manifold"):
        tc.smooth(mesh, non_manifold="ignore")


def test_faces_collapsed_by_welding():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]], float)
    f = np.array([[0, 1, 2], [3, 1, 0]])
    with pytest.raises(ValueError, match="after welding"):
        tc.smooth(trimesh.Trimesh(v, f, process=False))


@pytest.mark.parametrize("relax", [0.0, -0.5, 1.5, np.nan])
def test_relax_range(mesh, relax):
    with pytest.raises(ValueError, match="relax"):
        tc.smooth(mesh, "volume-edge", relax=relax)


@pytest.mark.parametrize("sweeps", [-1, 2.5, True, "3"])
def test_sweeps(mesh, sweeps):
    with pytest.raises(ValueError, match="sweeps"):
        tc.smooth(mesh, "volume-node", sweeps=sweeps)


@pytest.mark.parametrize("tol", [0.0, -1e-3, np.inf])
def test_tol(mesh, tol):
    with pytest.raises(ValueError, match="tol"):
        tc.smooth(mesh, "volume-node", tol=tol)


def test_taubin_mu(mesh):
    with pytest.raises(ValueError, match="mu < -lamb"):
        tc.smooth(mesh, "taubin", lamb=0.6, mu=-0.5)


def test_lamb_positive(mesh):
    with pytest.raises(ValueError, match="lamb"):
        tc.smooth(mesh, "laplacian", lamb=0.0)


@pytest.mark.parametrize("fixed", [[-1], [10 ** 6]])
def test_fixed_out_of_range(mesh, fixed):
    with pytest.raises(ValueError, match="fixed"):
        tc.smooth(mesh, "volume-edge", fixed=fixed)


def test_fixed_mask_shape(mesh):
    with pytest.raises(ValueError, match="fixed"):
        tc.smooth(mesh, "volume-edge", fixed=np.zeros(3, dtype=bool))


def test_fixed_out_of_range_on_path(path):
    with pytest.raises(ValueError, match="fixed"):
        tc.smooth(path, "area-edge", fixed=[len(path.vertices)])


def test_fixed_out_of_range_on_polygon():
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="fixed"):
        tc.smooth_polygon_3d(sq, fixed=[7])


def test_curve_method_on_mesh(mesh):
    with pytest.raises(ValueError, match="'area-edge' smooths a trimesh.path.Path2D, not a "
                       "trimesh.Trimesh: .*use one of the methods .*volume-edge"):
        tc.smooth(mesh, "area-edge")
    with pytest.raises(ValueError, match="AreaNodeSmoother works on a trimesh.path.Path2D, "
                       "not a trimesh.Trimesh"):
        tc.AreaNodeSmoother(mesh)


def test_surface_method_on_path(path):
    with pytest.raises(ValueError, match="'volume-edge' smooths a trimesh.Trimesh.*, not a "
                       "trimesh.path.Path2D: .*use one of the methods .*area-edge"):
        tc.smooth(path, "volume-edge")
    with pytest.raises(ValueError, match="VolumeNodeSmoother works on a trimesh.Trimesh"):
        tc.VolumeNodeSmoother(path)


def test_unknown_method(mesh):
    with pytest.raises(ValueError, match="unknown method"):
        tc.smooth(mesh, "volume-magic")


def test_unknown_backend(mesh):
    with pytest.raises(ValueError, match="backend"):
        tc.smooth(mesh, "volume-node", backend="cuda")


def test_unknown_weights(mesh):
    with pytest.raises(ValueError, match="weights"):
        tc.smooth(mesh, "laplacian", weights="harmonic")


@pytest.mark.parametrize("angle", [0.0, 180.0, -10.0])
def test_feature_angle_range(mesh, angle):
    with pytest.raises(ValueError, match="feature_angle"):
        tc.smooth(mesh, "volume-edge", feature_angle=angle)


def test_feature_angle_on_path(path):
    # the baselines take feature_angle on meshes: on a curve the geometry refuses it
    with pytest.raises(ValueError, match="`feature_angle` applies to meshes only"):
        tc.smooth(path, "laplacian", feature_angle=30)
    with pytest.raises(ValueError, match="`feature_angle` applies to meshes only"):
        tc.TaubinSmoother(path, feature_angle=30)
    # the curve methods do not take it at all
    with pytest.raises(ValueError, match="'area-edge' takes no option 'feature_angle'"):
        tc.smooth(path, "area-edge", feature_angle=30)


def test_option_the_method_does_not_take(mesh):
    with pytest.raises(ValueError, match="takes no option"):
        tc.smooth(mesh, "laplacian", relax=0.5)


def test_not_a_geometry():
    with pytest.raises(ValueError, match="cannot smooth"):
        tc.smooth(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="no meshes"):
        tc.smooth(trimesh.Scene())
    with pytest.raises(ValueError, match=r"tc.smooth\(scene\)"):
        tc.VolumeEdgeSmoother(trimesh.Scene())


def test_polygon_points_must_be_3d():
    with pytest.raises(ValueError, match="2-D"):
        tc.smooth_polygon_3d(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="at least 3"):
        tc.smooth_polygon_3d(np.zeros((2, 3)))


def test_polygon_method():
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="method"):
        tc.smooth_polygon_3d(sq, method="volume-edge")


def test_to_path2d_on_mesh_smoother(mesh):
    s = tc.VolumeNodeSmoother(mesh)
    with pytest.raises(ValueError, match="to_trimesh"):
        s.to_path2d()
