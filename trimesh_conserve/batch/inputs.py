"""
Batch inputs and outputs: discovery of the input files, the output path of each,
and the ``--report`` file (checked before any work, read back for ``--resume``).
"""

import glob
import json
import os

from ..atomic import check_writable, file_extension as _extension
from ..io import MESH_EXTENSIONS, PATH_EXTENSIONS
from ..regions.files import LABEL_EXTENSIONS

__all__ = ["collect_inputs", "plan_outputs", "check_report_path", "load_previous_report",
           "is_labels", "same_file"]


def _loadable(name):
    return _extension(name) in MESH_EXTENSIONS + PATH_EXTENSIONS + LABEL_EXTENSIONS


def is_labels(path):
    """True for a label image (by its file type)."""
    return _extension(path) in LABEL_EXTENSIONS


def collect_inputs(items):
    """
    Files from file names, folders (their loadable files, not recursive) and glob
    patterns, in a stable order, each file once (by its real path, so links to a
    file or to a folder above do not repeat it).
    """
    found = []
    for item in items:
        item = os.fspath(item)
        if os.path.isdir(item):
            names = sorted(os.listdir(item))
            found += [os.path.join(item, n) for n in names
                      if _loadable(n) and not n.startswith(".")
                      and os.path.isfile(os.path.join(item, n))]
        elif any(ch in item for ch in "*?["):
            found += sorted(p for p in glob.glob(item, recursive=True) if os.path.isfile(p))
        else:
            found.append(item)  # a missing file is reported as a failed task
    seen, out = set(), []
    for f in found:
        key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def plan_outputs(inputs, out_dir):
    """
    Output path of every input. Inputs from one folder go to ``out_dir/<name>``;
    inputs from several folders keep their folders below the deepest folder they
    share (``a/x.ply``, ``b/x.ply`` -> ``out_dir/a/x.ply``, ``out_dir/b/x.ply``),
    so two inputs never get one output. A label image becomes ``<name>.ply`` (its
    interfaces with their regions); ``x.npy`` beside ``x.ply`` would clash, so that
    is refused by :func:`run_batch`.
    """
    if not inputs:
        return []
    absolute = [os.path.abspath(f) for f in inputs]
    common = os.path.commonpath([os.path.dirname(a) for a in absolute])
    outs = [os.path.join(out_dir, os.path.relpath(a, common)) for a in absolute]
    # label images become meshes with regions
    return [_label_output(o) if is_labels(o) else o for o in outs]


def _label_output(path):
    """The output of a label image in a batch: the same name as a .ply with regions."""
    ext = _extension(path)
    return path[: len(path) - len(ext)] + ".ply"


def check_report_path(path, overwrite=False, resume=False):
    """
    Check a ``--report`` path before any work: its folder must exist and be
    writable, and an existing report is replaced only with ``overwrite`` or merged
    with ``resume``.

    Raises
    ------
    ValueError
    """
    if path is None:
        return
    if os.path.exists(path) and (overwrite or resume):
        if os.path.isdir(path):
            raise ValueError(f"the report {path} is a folder: give a file name")
        check_writable(os.path.dirname(os.path.abspath(path)), "the report folder")
        return
    if os.path.exists(path):
        raise ValueError(
            f"the report {path} exists: pass --resume to merge this run into it, "
            "--overwrite to replace it, or another --report")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the report folder {folder} does not exist")
    check_writable(folder, "the report folder")


def load_previous_report(path):
    """Records of an earlier report, by input path; {} when there is none."""
    if not path or not os.path.exists(path):
        return {}
    try:
        with open(path) as fh:
            data = json.load(fh)
        return {os.path.abspath(r["input"]): r for r in data.get("files", [])
                if isinstance(r, dict) and "input" in r}
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"cannot read the report {path} to resume from it: {exc}; "
                         "pass another --report") from exc


def same_file(a, b):
    """True when ``a`` and ``b`` name one file (or one path, when either is missing)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)
