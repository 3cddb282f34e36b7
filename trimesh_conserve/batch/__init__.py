"""
Smoothing many files (``trimesh-conserve batch``), one module per job:
:mod:`.inputs` (discovery, output paths, the report file), :mod:`.tasks` (one file,
never raising), :mod:`.pool` (local worker processes), :mod:`.cluster` (an
existing Dask cluster) and :mod:`.run` (the batch as a whole); the 2-D map task
(:mod:`.maps`), ``info`` on label inputs (:mod:`.describe`), and label volumes in
chunks on Dask (:mod:`.chunked`, its output folder in :mod:`.chunkfolder`).
"""

from ..io import MESH_EXTENSIONS
from .inputs import check_report_path, collect_inputs, load_previous_report, plan_outputs
from .run import run_batch
from .tasks import labels_file, smooth_file

__all__ = ["MESH_EXTENSIONS", "collect_inputs", "plan_outputs", "smooth_file", "labels_file",
           "run_batch", "check_report_path", "load_previous_report"]
