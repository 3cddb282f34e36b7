"""
The region benchmark (``benchmarks/bench_regions.py``) as a user runs it: its peak
memory measure, and one configuration of ours and VTK's on a small volume in a
fresh process.
"""

import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "benchmarks", "bench_regions.py")


def bench():
    spec = importlib.util.spec_from_file_location("bench_regions", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def can_reset():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


@pytest.mark.skipif(not can_reset(), reason="no /proc/self/clear_refs to reset the peak")
def test_the_peak_is_the_runs_own_not_an_earlier_one():
    """An array of 256 MiB touched and freed before ``start_peak`` is not in the peak
    measured after it; one touched after it is."""
    b = bench()
    big = np.ones(32 * 2 ** 20)  # 256 MiB, every page written
    del big
    base = b.start_peak()
    assert b.peak_mib() - base < 64
    base = b.start_peak()
    big = np.ones(32 * 2 ** 20)
    grown = b.peak_mib() - base
    del big
    assert 200 < grown < 400


def child(one, *extra):
    out = subprocess.run([sys.executable, SCRIPT, "--one", one, "--size", "14", "--grains",
                          "6", "--sweeps", "2", *extra], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_ours_in_a_fresh_process():
    """Every grain exact, the sweeps timed, a peak measured, the dihedral falling."""
    r = child("volume-edge", "--target", "100")
    assert r["faces"] > 500
    assert r["worst_drift"] < 1e-12
    assert len(r["dihedral"]) == 2 and r["dihedral"][1] < r["dihedral"][0]
    assert np.isfinite(r["peak_added"]) and r["peak_added"] >= 0
    assert r["sweeps_to_quality"] == 1  # a target above any dihedral: the first sweep


def test_vtk_in_a_fresh_process():
    pytest.importorskip("vtk")
    r = child("vtk")
    assert r["faces"] > 500
    # VTK's smoothing moves the grains' volumes; its dihedral is measured as ours
    assert abs(r["worst_change"]) > 1e-6
    assert 0 < r["dihedral"] < 90
    assert np.isfinite(r["peak_added"]) and r["peak_added"] >= 0
