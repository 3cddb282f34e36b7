"""
Write the gallery pictures with the project's own command line (``--plot``).

    python docs/make_gallery.py

Uses the real meshes in ``../shared/meshes`` when they are there and the bundled
samples otherwise, and writes ``docs/gallery/*.png`` plus ``sources.rst`` saying which.
"""

import os
import shutil
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from trimesh_conserve import cli  # noqa: E402

SHARED = os.path.join(ROOT, "..", "shared", "meshes")
SAMPLES = os.path.join(ROOT, "sample_meshes")

# picture: (preferred source in ../shared, fallback sample, output ext, extra options)
CASES = {
    "scan": ("bunny.ply", "noisy_icosphere.ply", ".ply",
             ["--method", "bilateral", "--sweeps", "auto", "--non-manifold", "pin"]),
    "voxel_ball": (None, "voxel_ball.ply", ".ply", ["--sweeps", "20"]),
    "torus": ("torus.STL", "voxel_torus.ply", ".ply",
              ["--method", "volume-edge", "--sweeps", "20"]),
    "creases": ("fandisk.obj", "noisy_box.ply", ".ply",
                ["--method", "volume-edge", "--sweeps", "10", "--feature-angle", "30"]),
    "drawing": ("2D/wrench.dxf", "pixel_disk.dxf", ".dxf", ["--sweeps", "10"]),
}


# the text of a picture that only some builds can draw (its .rst is written with it)
TEXTS = {
    "facies": "A geological facies model (250 x 250 x 100 voxels, five facies: long thin "
              "channel bodies in a background; from the ``channels.vti`` example of pyvista, "
              "MIT), 5 sweeps: the background facies is hidden, so the channels show with "
              "their contacts.\n",
}


def _write(out_dir, name, text):
    with open(os.path.join(out_dir, name + ".rst"), "w") as fh:
        fh.write(text)


def main():
    out_dir = os.path.join(HERE, "gallery")
    os.makedirs(out_dir, exist_ok=True)
    used = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, (shared, sample, ext, extra) in CASES.items():
            src = os.path.join(SHARED, shared) if shared else None
            if src is None or not os.path.exists(src):
                src = os.path.join(SAMPLES, sample)
            out = os.path.join(tmp, name + ext)
            png = os.path.join(tmp, name + ".png")
            code = cli.main(["smooth", src, out, "--plot", png, "--quiet", *extra])
            if code:
                raise SystemExit(f"smoothing {src} failed with exit code {code}")
            shutil.copyfile(png, os.path.join(out_dir, name + ".png"))
            used.append(f"* {name}: ``{os.path.basename(src)}``, options "
                        f"``{' '.join(extra)}``")
        # label volumes: every region's interfaces, smoothed with regions; the real
        # facies volume where ../shared is there
        labels = {"grains": (os.path.join(SAMPLES, "potts_grains.npy"), ["--sweeps", "10"]),
                  "facies": (os.path.join(SHARED, "..", "labels", "channels_facies.npz"),
                             ["--sweeps", "5"])}
        for name, (src, extra) in labels.items():
            png = os.path.join(tmp, name + ".png")
            if not os.path.exists(src):
                used.append(f"* {name}: not drawn (``{os.path.basename(src)}`` is absent)")
                if name in TEXTS:
                    _write(out_dir, name, f"Not drawn in this build: "
                                          f"``{os.path.basename(src)}`` is absent.\n")
                continue
            code = cli.main(["labels", src, os.path.join(tmp, name + ".ply"), "--plot", png,
                             "--quiet", *extra])
            if code:
                raise SystemExit(f"the labels of {src} failed with exit code {code}")
            shutil.copyfile(png, os.path.join(out_dir, name + ".png"))
            if name in TEXTS:
                _write(out_dir, name, TEXTS[name] + f"\n.. image:: gallery/{name}.png\n")
            used.append(f"* {name}: ``{os.path.basename(src)}``, ``trimesh-conserve labels`` "
                        f"options ``{' '.join(extra)}``")
    with open(os.path.join(out_dir, "sources.rst"), "w") as fh:
        fh.write("Sources of this build:\n\n" + "\n".join(used) + "\n")
    print("\n".join(used))


if __name__ == "__main__":
    main()
