"""
The output folder of a chunked run (:func:`trimesh_conserve.smooth_labels`): its
settings and the fingerprint of its input, and whether a folder may be written,
resumed or replaced. Nothing that an earlier run of ours did not write is removed.
"""

import hashlib
import json
import os
import shutil

import numpy as np

from ..atomic import write_bytes_atomic
from ..regions.chunkfiles import MANIFEST

__all__ = ["WORK", "settings_of", "prepare_folder"]

#: the folder inside the output that holds the passes before the last, the records
#: and the job's settings until the job is done
WORK = ".work"


def settings_of(source, shape, spacing, origin, outside, method, sweeps, chunks, passes,
              options):
    return {"shape": list(shape), "spacing": [float(x) for x in spacing],
            "origin": [float(x) for x in origin], "outside": int(outside),
            "method": method, "sweeps": int(sweeps), "chunk_size": [int(c) for c in chunks],
            "passes": int(passes), "options": json.loads(json.dumps(dict(options), default=(
                lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))),
            "source": source.path if source.path else source.kind,
            # what the labels are, so that a resume never mixes two volumes
            "fingerprint": _fingerprint(source)}

def _fingerprint(source):
    """An array's content hash, a dask array's name (its graph's token), or the
    count, total size and latest change of the files of a store, folder or file."""
    if source.kind == "array":
        return hashlib.sha1(np.ascontiguousarray(source.array)).hexdigest()
    if source.kind == "dask":
        return str(source.array.name)
    files = ([source.path] if os.path.isfile(source.path) else
             [os.path.join(d, f) for d, _, names in os.walk(source.path) for f in names])
    stats = [os.stat(f) for f in files]
    return [len(stats), int(sum(x.st_size for x in stats)),
            int(max((x.st_mtime_ns for x in stats), default=0))]

def prepare_folder(out, settings, resume, overwrite):
    """The output folder: new, or an unfinished run of the same job to resume, or a
    finished one to replace (``overwrite``)."""
    job = os.path.join(out, WORK, "job.json")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise ValueError(f"the folder {parent} (where {out} goes) does not exist")
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"{out} is a file: a chunked run writes a folder")
    if os.path.isdir(out):
        done = os.path.isfile(os.path.join(out, MANIFEST))
        started = os.path.isfile(job)
        if done and not overwrite:
            raise ValueError(f"{out} holds a finished run: pass overwrite=True (--overwrite) "
                             "to replace it, or write elsewhere")
        if started and not (resume or overwrite):
            raise ValueError(f"{out} holds an unfinished run: resume it with resume=True "
                             "(--resume), or replace it with overwrite=True (--overwrite)")
        if started and resume:
            try:
                with open(job) as fh:
                    old = json.load(fh)
            except ValueError:
                raise ValueError(f"{job} is damaged: the run cannot be resumed; replace it "
                                 "with overwrite=True (--overwrite)") from None
            if old != json.loads(json.dumps(settings)):
                diff = sorted(k for k in settings if old.get(k) != json.loads(
                    json.dumps(settings[k])))
                raise ValueError(f"{out} holds a run with other settings ({', '.join(diff)}): "
                                 "resume with the same ones, or pass overwrite=True")
            return
        if os.listdir(out) and not (done or started):
            raise ValueError(f"{out} is not empty and holds no run of ours: write elsewhere")
        if os.path.exists(os.path.join(out, WORK)) and not started:
            raise ValueError(f"{out} holds a {WORK} folder that is no run's of ours: move it "
                             "away or write elsewhere")
        if overwrite:  # what the earlier run wrote, and nothing else
            for f in _written(out):
                os.remove(os.path.join(out, f))
            if done:
                os.remove(os.path.join(out, MANIFEST))
            if started:
                shutil.rmtree(os.path.join(out, WORK))
    try:
        os.makedirs(os.path.join(out, WORK), exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot write to {out}: {exc}") from exc
    write_bytes_atomic(json.dumps(settings), job)

def _written(out):
    """The chunk files of the last pass an earlier run wrote into ``out`` (from its
    manifest, or from the records of an unfinished one)."""
    names = set()
    try:
        with open(os.path.join(out, MANIFEST)) as fh:
            names |= {f["file"] for f in json.load(fh)["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        pass
    work = os.path.join(out, WORK)
    for d in (os.listdir(work) if os.path.isdir(work) else []):
        if d.startswith("records-"):
            names |= {f[:-5] + ".ply" for f in os.listdir(os.path.join(work, d))
                      if f.endswith(".json")}
    return sorted(f for f in names if os.path.isfile(os.path.join(out, f)))
