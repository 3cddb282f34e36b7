"""Sphinx configuration: numpydoc docstrings, API reference from the package."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import trimesh_conserve  # noqa: E402
from trimesh_conserve import registry  # noqa: E402

# the method table and the list of smoother classes, made from the registry: a new
# smoother appears in the docs by registering itself (CONTRIBUTING.md)
_here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(_here, "_methods.rst"), "w") as fh:
    fh.write("\n".join(registry.method_table()) + "\n")
with open(os.path.join(_here, "_smoothers.rst"), "w") as fh:
    fh.write(".. currentmodule:: trimesh_conserve\n\n"
             ".. autosummary::\n   :toctree: generated\n   :nosignatures:\n\n")
    fh.write("".join(f"   {name}\n" for name in registry.classes()))

project = "trimesh-conserve"
author = "the trimesh-conserve developers"
copyright = "2026, the trimesh-conserve developers"
version = release = trimesh_conserve.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]
# the included lists are read for stubs too
autosummary_generate = ["api.rst", "_smoothers.rst"]
autodoc_default_options = {"members": True, "inherited-members": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
templates_path = []
exclude_patterns = ["_build", "gallery/*.rst", "_methods.rst", "_smoothers.rst"]
html_theme = "pydata_sphinx_theme"
html_title = "trimesh-conserve"
html_static_path = []
default_role = "py:obj"
nitpicky = False
