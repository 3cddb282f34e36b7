"""
Safe writing: output checks and atomic writes. Ground floor: imports nothing of the
package.

Outputs are written to a temporary file in the destination folder and renamed into
place, so an interrupted run never leaves a partial file; nothing is overwritten
unless asked for. Temporary files are named ``.<name>.<random>.<pid>.tc-partial``:
no loader picks them up, and :func:`remove_stale_partials` deletes those whose
process has died.
"""

import os
import tempfile

__all__ = ["file_extension", "check_output", "check_writable", "write_bytes_atomic",
           "remove_stale_partials", "PARTIAL_SUFFIX"]

#: the suffix of this package's temporary files
PARTIAL_SUFFIX = ".tc-partial"
_PARTIAL = PARTIAL_SUFFIX


def file_extension(path):
    """The lower-case extension of ``path``, ``.nii.gz`` taken as one."""
    name = os.fspath(path).lower()
    return ".nii.gz" if name.endswith(".nii.gz") else os.path.splitext(name)[1]


def check_output(path, overwrite=False, inputs=()):
    """
    Refuse to write ``path`` if it exists (unless ``overwrite``) or is an input, or
    if its folder is missing or not writable.

    Raises
    ------
    ValueError
    """
    path = os.fspath(path)
    if os.path.exists(path):
        for src in inputs:
            if os.path.exists(src) and os.path.samefile(src, path) and not overwrite:
                raise ValueError(
                    f"refusing to overwrite the input {path}: choose another output or "
                    "pass --overwrite")
        if os.path.isdir(path):
            raise ValueError(f"the output {path} is a folder: give a file name")
        if not overwrite:
            raise ValueError(f"refusing to overwrite {path}: it exists; pass --overwrite")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"the output folder {folder} does not exist")
    check_writable(folder)


def check_writable(folder, what="the output folder"):
    """
    Refuse a folder where no file can be created: try it (permissions alone do not
    tell, e.g. for root on a read-only filesystem).

    Raises
    ------
    ValueError
    """
    try:
        fd, probe = tempfile.mkstemp(prefix=".", suffix=f".{os.getpid()}{_PARTIAL}",
                                     dir=folder)
    except OSError as exc:
        raise ValueError(f"{what} {folder} is not writable: {exc.strerror or exc}") from exc
    try:
        os.close(fd)
    finally:  # also when interrupted (Ctrl-C) right here
        os.unlink(probe)


def _file_mode(path):
    """The mode a plain ``open(path, "w")`` would leave: the file's own, or 666 - umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_bytes_atomic(data, path):
    """Write ``data`` to ``path`` through a temporary file in its folder and a rename."""
    path = os.fspath(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    folder, base = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".{os.getpid()}{_PARTIAL}",
                               dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def remove_stale_partials(folder, own=False):
    """
    Delete this package's temporary files in ``folder`` whose writing process is
    gone (killed mid-write), and with ``own`` this process's too (when it writes
    nothing more: one left by a Ctrl-C between a temporary file's creation and its
    removal). Returns the paths removed.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(".") and name.endswith(_PARTIAL)):
            continue
        pid = name[: -len(_PARTIAL)].rsplit(".", 1)[-1]
        if not pid.isdigit():
            continue
        try:
            if not (own and int(pid) == os.getpid()):
                os.kill(int(pid), 0)
                continue  # still running
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # another user's live process
        try:
            os.unlink(os.path.join(folder, name))
            removed.append(os.path.join(folder, name))
        except OSError:
            pass
    return removed
