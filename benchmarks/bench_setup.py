"""
Set-up cost: building the neighbourhood tables and the independent batches, next to
trimesh's own ``smoothing.laplacian_calculation`` on the same mesh, in the same run.

    python benchmarks/bench_setup.py [--subdivisions 8]
"""

import argparse

import trimesh

from _common import best_of, noisy_icosphere, print_table

import trimesh_conserve as tc
from trimesh_conserve import schedule


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[6, 7, 8])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for sub in args.subdivisions:
        mesh = noisy_icosphere(sub)

        def fresh():
            return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)

        t_lap, _ = best_of(lambda: trimesh.smoothing.laplacian_calculation(fresh()), args.repeat)
        t_tab, adapter = best_of(lambda: tc.MeshAdapter(mesh), args.repeat)
        table = adapter.table
        movable = ~table.boundary_vertices
        t_node, ns = best_of(lambda: schedule.node_schedule(table, movable), args.repeat)
        active = ~table.boundary_edges
        t_edge, es = best_of(lambda: schedule.edge_schedule(table, active), args.repeat)
        total = t_tab + t_node + t_edge
        rows.append({
            "vertices": f"{len(mesh.vertices):,}",
            "laplacian_calculation s": f"{t_lap:.3f}",
            "tables s": f"{t_tab:.3f}",
            "node batches s": f"{t_node:.3f} ({ns.n_batches})",
            "edge batches s": f"{t_edge:.3f} ({es.n_batches})",
            "tables+batches / laplacian_calculation": f"{total / t_lap:.2f}",
        })
    print_table(rows, list(rows[0]))


if __name__ == "__main__":
    main()
