"""
The local process pool of a batch: worker processes that each run one task at a
time, so that a worker that dies (killed by the out-of-memory killer, say) costs
one file, which is recorded as failed, and a new worker takes its place. Ctrl-C
stops the workers at once.
"""

import multiprocessing
import os
from multiprocessing.connection import wait
import signal
import threading
import time

from .tasks import set_threads, smooth_file

__all__ = ["run_local"]


def _die_with_parent(parent):
    """Exit this worker as soon as its parent process is gone (killed, say)."""
    try:  # Linux: the kernel sends SIGKILL when the parent dies
        import ctypes  # only where the platform has prctl

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent:  # died before the watch started
        os._exit(3)


def _worker(conn, parent):
    """A worker process: smooth the tasks it is sent until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _die_with_parent(parent)
    set_threads(1)  # one numba thread per process: the processes fill the cores
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(smooth_file(task))


class _Pool:
    """
    Worker processes that each run one task at a time, so that a worker that dies
    is known to have died on its task; a new worker takes its place.
    """

    def __init__(self, jobs):
        self._ctx = multiprocessing.get_context("spawn")
        self.jobs = jobs
        self.workers = []  # [process, connection, task or None]

    def _start(self):
        parent_end, child_end = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker, args=(child_end, os.getpid()), daemon=True)
        p.start()
        child_end.close()
        w = [p, parent_end, None]
        self.workers.append(w)
        return w

    def run(self, tasks, on_done):
        pending = list(reversed(tasks))
        for _ in range(min(self.jobs, len(pending))):
            self._start()
        for w in self.workers:
            self._give(w, pending)
        while any(w[2] is not None for w in self.workers):
            busy = [w for w in self.workers if w[2] is not None]
            ready = wait([w[1] for w in busy] + [w[0].sentinel for w in busy])
            for w in busy:
                if w[2] is None:
                    continue
                rec = None
                if w[1] in ready or w[0].sentinel in ready:
                    try:
                        if w[1].poll():
                            rec = w[1].recv()
                    except (EOFError, OSError):
                        rec = None
                    if rec is None and not w[0].is_alive():
                        rec = self._died(w)
                if rec is None:
                    continue
                on_done(rec)
                w[2] = None
                if not w[0].is_alive():
                    self.workers.remove(w)
                    if pending:
                        w = self._start()
                self._give(w, pending)

    def _give(self, w, pending):
        while pending:
            w[2] = pending.pop()
            try:
                w[1].send(w[2])
                return
            except (OSError, ValueError):  # it died while idle: try the task again
                pending.append(w[2])
                w[2] = None
                self.workers.remove(w)
                w[0].join(1)
                w = self._start()

    def _died(self, w):
        p, task = w[0], w[2]
        p.join(1)
        code = p.exitcode
        how = (f"killed by signal {-code}" if code is not None and code < 0
               else f"exit status {code}")
        hint = " (the out-of-memory killer sends SIGKILL)" if code == -signal.SIGKILL else ""
        if os.path.exists(task["output"]):
            hint += ("; it had written the output (complete: outputs are renamed into "
                     "place) but not measured it")
        return {"input": task["input"], "output": task["output"], "status": "failed",
                "error": f"worker died ({how}){hint}", "method": task.get("method"),
                "sweeps": task.get("sweeps"), "options": dict(task.get("options") or {}),
                "warnings": [], "seconds": None}

    def drain(self, on_done):
        """Hand on the results that workers have sent but nobody has read yet."""
        for w in self.workers:
            try:
                while w[2] is not None and w[1].poll():
                    on_done(w[1].recv())
                    w[2] = None
            except (EOFError, OSError):
                pass

    def close(self, kill=False):
        for p, conn, _ in self.workers:
            if kill:
                p.kill()
            else:
                try:
                    conn.send(None)
                except (OSError, ValueError):
                    pass
        for p, conn, _ in self.workers:
            p.join(5)
            if p.is_alive():
                p.kill()
                p.join(1)
            conn.close()
        self.workers = []


def run_local(tasks, jobs, on_done):
    if jobs == 1:
        for t in tasks:
            on_done(smooth_file(t))
        return
    pool = _Pool(jobs)
    try:
        pool.run(tasks, on_done)
    except BaseException:
        pool.drain(on_done)
        pool.close(kill=True)
        raise
    pool.close()
