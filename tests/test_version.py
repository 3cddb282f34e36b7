"""One version: the package, the command line and the installed metadata agree."""

import subprocess
import sys
from importlib import metadata

import trimesh_conserve as tc
from trimesh_conserve import _version


def test_version_has_one_source():
    assert tc.__version__ == _version.__version__
    assert metadata.version("trimesh-conserve") == tc.__version__
    out = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert tc.__version__ in out
