"""Helpers shared by the benchmark scripts (timing, memory, test meshes)."""

import gc
import os
import sys
import threading
import time

import numpy as np
import trimesh

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def best_of(func, repeat=3):
    """Best wall time of ``repeat`` calls, in seconds, and the last result."""
    best, out = np.inf, None
    for _ in range(repeat):
        gc.collect()
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out


class PeakRSS:
    """Peak resident memory (MiB) of this process while the block runs, sampled."""

    def __init__(self, interval=0.005):
        self.interval = interval

    @staticmethod
    def rss():
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20

    def _watch(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, self.rss())
            time.sleep(self.interval)

    def __enter__(self):
        gc.collect()
        self.start = self.rss()
        self.peak = self.start
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self.rss())
        self.delta = self.peak - self.start


def noisy_icosphere(subdivisions, noise=0.25, seed=0):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    scale = noise * m.edges_unique_length.mean()
    return trimesh.Trimesh(m.vertices + rng.normal(scale=scale, size=m.vertices.shape),
                           m.faces, process=False)


def print_table(rows, columns):
    widths = [max(len(str(c)), *(len(f"{r.get(c, '')}") for r in rows)) for c in columns]
    line = "| " + " | ".join(str(c).ljust(w) for c, w in zip(columns, widths)) + " |"
    print(line)
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(f"{r.get(c, '')}".ljust(w) for c, w in zip(columns, widths)) + " |")
