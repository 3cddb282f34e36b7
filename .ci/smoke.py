"""
Smoke test of an installed wheel without extras, run from outside the checkout:
the documented calls work, and the optional paths name their extra.
"""

import os
import sys

import numpy as np
import trimesh

import trimesh_conserve as tc

here = os.path.dirname(os.path.abspath(tc.__file__))
assert "site-packages" in here, f"not the installed wheel: {here}"

# a mesh
mesh = trimesh.creation.icosphere(3)
mesh.vertices += np.random.default_rng(0).normal(0, 0.02, mesh.vertices.shape)
out = mesh.smooth_conserving(method="volume-edge", sweeps=10)
assert abs(out.volume / mesh.volume - 1) < 1e-12, out.volume / mesh.volume - 1

# a mesh with texture coordinates, split at its UV seam (needs pillow)
from trimesh_conserve.samples import seam_sphere  # noqa: E402

seam = seam_sphere()
seam_out = tc.smooth(seam, method="volume-edge", sweeps=5)
assert abs(seam_out.volume / seam.volume - 1) < 1e-12

# a Path2D (needs shapely and rtree from the base install)
t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
r = 1 + 0.1 * np.sin(7 * t)
ring = np.column_stack((r * np.cos(t), r * np.sin(t)))
path = trimesh.load_path(np.vstack((ring, ring[:1])))
smoothed = tc.smooth(path, method="area-edge", sweeps=10)
assert abs(smoothed.area / path.area - 1) < 1e-12, smoothed.area / path.area - 1

# a label volume: every region's volume kept
lab = np.zeros((6, 6, 6), dtype=int)
lab[2:, :, :] = 1
lab[:, 3:, 2:] = 2
grains, regions = tc.interfaces_from_labels(lab)
grains_out = tc.smooth(grains, regions=regions, sweeps=5)
before, after = tc.region_volumes(grains, regions), tc.region_volumes(grains_out, regions)
assert max(abs(after[k] / before[k] - 1) for k in before) < 1e-12, (before, after)
assert isinstance(tc.RegionEdgeSmoother, type) and "volume-edge" in tc.REGION_METHODS

# optional extras that are not installed say which extra to install
for module, call, extra in [
    ("matplotlib", lambda: __import__("trimesh_conserve.plots").plots._pyplot(), "[plot]"),
]:
    try:
        __import__(module)
    except ImportError:
        try:
            call()
        except ValueError as exc:
            assert extra in str(exc), exc
        else:
            raise AssertionError(f"no error without {module}")
print(f"smoke test of trimesh-conserve {tc.__version__} from {here}: ok")
sys.exit(0)
