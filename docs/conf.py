"""Sphinx configuration: numpydoc docstrings, API reference from the package."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import trimesh_conserve  # noqa: E402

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
autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
templates_path = []
exclude_patterns = ["_build", "gallery/*.rst"]
html_theme = "pydata_sphinx_theme"
html_title = "trimesh-conserve"
html_static_path = []
default_role = "py:obj"
nitpicky = False
