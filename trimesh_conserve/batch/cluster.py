"""
A batch on an existing Dask cluster: one task per file, each single-threaded (the
cluster's workers fill the cores); a worker lost on a task records that file as
failed, and Ctrl-C cancels what is left.
"""

from .tasks import smooth_file

__all__ = ["run_dask"]


def run_dask(tasks, address, on_done):
    try:  # optional: the dask extra
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise ValueError(
            "--scheduler needs dask.distributed: pip install 'trimesh-conserve[dask]'"
        ) from exc
    try:
        client = Client(address, timeout="10s")
    except Exception as exc:
        raise ValueError(f"cannot connect to the Dask scheduler at {address}: {exc}") from exc
    futures = []
    try:
        # every task runs single-threaded: the cluster's workers fill the cores
        tasks = [dict(t, threads=1) for t in tasks]
        futures = client.map(smooth_file, tasks, pure=False)
        task_of = {f.key: t for f, t in zip(futures, tasks)}
        for f in as_completed(futures):
            try:
                rec = f.result()
            except Exception as exc:  # a worker lost on this task (KilledWorker)
                t = task_of[f.key]
                rec = {"input": t["input"], "output": t["output"], "status": "failed",
                       "error": f"worker died: {type(exc).__name__}: {exc}",
                       "method": t.get("method"), "sweeps": t.get("sweeps"),
                       "options": dict(t.get("options") or {}), "warnings": [],
                       "seconds": None}
            on_done(rec)
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()
