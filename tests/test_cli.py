import json
import re
import os
import subprocess
import sys

import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SAMPLES = os.path.join(ROOT, "sample_meshes")


def run(*args, check=True, **kwargs):
    proc = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=ROOT, **kwargs)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_version_and_help():
    out = run("--version").stdout
    assert "trimesh-conserve" in out
    for cmd in ("smooth", "batch", "info", "demo"):
        assert "usage" in run(cmd, "--help").stdout


def test_demo_prints_the_table():
    out = run("demo", "--sweeps", "5").stdout
    for name in ("noisy_icosphere", "voxel_ball", "pixel_disk", "noisy_polyline"):
        assert name in out
    rows = [line for line in out.splitlines() if line.startswith(("noisy", "voxel", "pixel"))]
    assert len(rows) == 6
    for r in rows:
        # the relative drift column is the one number in scientific notation
        drift = re.findall(r"\s(\d\.\de[+-]\d\d)\s", r)
        assert len(drift) == 1, r
        assert float(drift[0]) < 1e-12
