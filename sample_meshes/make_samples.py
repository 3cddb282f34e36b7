"""
Write the bundled samples and their README table.

    python sample_meshes/make_samples.py

The samples are made by ``trimesh_conserve.samples`` (seeded, float32-exact so the PLY
files hold them bit for bit); ``trimesh-conserve demo`` builds the same objects in
memory.
"""

import os
import sys

import trimesh

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from trimesh_conserve.samples import write_samples  # noqa: E402

DESCRIPTIONS = {
    "noisy_icosphere": "unit icosphere (3 subdivisions) with Gaussian noise, sigma 0.02",
    "voxel_ball": "stair-stepped boundary of a digital ball of radius 6.3 voxels",
    "voxel_torus": "stair-stepped boundary of a digital torus (R = 7, r = 3.2 voxels)",
    "noisy_box": "unit cube subdivided 3 times, noise on the faces, creases straight",
    "pixel_disk": "stair-stepped pixel outline of a digital disk of radius 9.5 (Path2D)",
    "noisy_polyline": "open noisy half sine, 200 points, ends fixed (Path2D)",
    "seam_sphere": "noisy icosphere with UVs, vertices duplicated along its UV seam",
    "two_bodies": "two closed bodies in one mesh: a noisy icosphere and a noisy box",
    "potts_grains": "32^3 Potts grain-growth structure (24 grains, seeded Monte Carlo)",
    "label_ball": "two-label ball of radius 6.5 voxels in a 16^3 background",
    "t_junction": "three slabs of a 12^3 volume meeting along a T (one triple line)",
    "checkerboard": "2 x 2 x 2 checkerboard of two labels",
}


def main():
    paths = write_samples(HERE)
    rows = []
    label_rows = []
    for name, path in paths.items():
        if path.endswith(".npy"):
            import numpy as np

            from trimesh_conserve.regions import interfaces_from_labels, junctions

            lab = np.load(path)
            mesh, _ = interfaces_from_labels(lab)
            j = junctions(lab)
            label_rows.append(
                f"| `{os.path.basename(path)}` | {DESCRIPTIONS[name]} | "
                f"{'x'.join(map(str, lab.shape))}, {len(np.unique(lab))} labels | "
                f"{len(mesh.faces)} faces, {j['triple_line_edges']} triple-line edges, "
                f"{j['quadruple_points']} quadruple points |")
            continue
        g = trimesh.load(path) if path.endswith(".dxf") else trimesh.load(path, force="mesh")
        if path.endswith(".obj"):  # trimesh keeps the seam's duplicates (their UVs differ)
            g = g.copy()
            g.merge_vertices(merge_tex=True, merge_norm=True)
        fname = os.path.basename(path)
        if isinstance(g, trimesh.Trimesh):
            rows.append(f"| `{fname}` | {DESCRIPTIONS[name]} | {len(g.vertices)} vertices, "
                        f"{len(g.faces)} faces | volume {g.volume:.10g} |")
        else:
            from trimesh_conserve.adapters import PathAdapter

            c = PathAdapter(g).curves
            if c.closed.any():
                q = f"area {g.area:.10g}"
            else:
                q = f"area to chord {abs(c.signed_areas()).sum():.10g}"
            rows.append(f"| `{fname}` | {DESCRIPTIONS[name]} | {c.n_points} points | {q} |")
    text = [
        "# Sample meshes",
        "",
        "Small samples for the demo (`trimesh-conserve demo`), the tests and a first try of",
        "the command line. They are written by `python sample_meshes/make_samples.py` from",
        "`trimesh_conserve/samples.py` (seeded, so the files are the same every time).",
        "",
        "| file | what | size | conserved quantity (trimesh's `volume` / `Path2D.area`) |",
        "|---|---|---|---|",
        *rows,
        "",
        "Label volumes (`trimesh-conserve labels FILE.npy OUT.ply`):",
        "",
        "| file | what | size | interfaces |",
        "|---|---|---|---|",
        *label_rows,
        "",
        "Coordinates are float32 values so that the PLY files (trimesh writes float32)",
        "hold the samples exactly; the OBJ file is written with 17 digits and no material",
        "file, and the seam sphere's numbers are those of its welded mesh. The volume of a",
        "stair-stepped voxel surface is its voxel count. For the open polyline the",
        "conserved quantity is the area between the curve and its chord.",
        "",
    ]
    with open(os.path.join(HERE, "README.md"), "w") as fh:
        fh.write("\n".join(text))
    print("\n".join(rows + label_rows))


if __name__ == "__main__":
    main()
