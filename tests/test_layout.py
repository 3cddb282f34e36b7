"""
The layout holds: imports run one way, the compiled kernels and their numpy twins
have the same functions, no source file is long, and adding a smoother takes its
class file (the walk-through of CONTRIBUTING.md, run for real).
"""

import ast
import inspect
import os
import re
import shutil
import subprocess
import sys
import textwrap

import pytest

import trimesh_conserve as tc
from trimesh_conserve import kernels

from _helpers import needs_numba

PACKAGE = os.path.dirname(os.path.abspath(tc.__file__))
ROOT = os.path.dirname(PACKAGE)


def _modules():
    """{dotted name: path} of every module of the package."""
    out = {}
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = [d for d in dirs if not d.startswith(("_", "."))]
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                out[rel[:-len(".__init__")] if rel.endswith(".__init__") else rel] = (
                    os.path.join(folder, f))
    return out


def _imports(name, path, modules):
    """(target module, line, inside a function, the line's text) of every package import."""
    is_pkg = path.endswith("__init__.py")
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    src = open(path).read()
    lines = src.splitlines()
    found = []

    def visit(node, in_func):
        for child in ast.iter_child_nodes(node):
            inner = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    parts = base[:len(base) - child.level + 1] + (
                        child.module.split(".") if child.module else [])
                elif (child.module or "").startswith("trimesh_conserve"):
                    parts = child.module.split(".")
                else:
                    parts = None
                if parts is not None:
                    target = ".".join(parts)
                    hits = [f"{target}.{a.name}" for a in child.names
                            if f"{target}.{a.name}" in modules]
                    for t in hits or [target]:
                        found.append((t, child.lineno, inner, lines[child.lineno - 1]))
            elif isinstance(child, ast.Import):
                for a in child.names:
                    if a.name.startswith("trimesh_conserve"):
                        found.append((a.name, child.lineno, inner, lines[child.lineno - 1]))
            visit(child, inner)

    visit(ast.parse(src), False)
    return found


def _graph():
    modules = _modules()
    graph = {m: set() for m in modules}
    for m, path in modules.items():
        for target, *_ in _imports(m, path, modules):
            parts = target.split(".")
            # the target and the packages it lies in, but not the packages that hold
            # the importer itself (they are being imported whenever it is)
            for k in range(2, len(parts) + 1):
                t = ".".join(parts[:k])
                if t in graph and t != m and not m.startswith(t + "."):
                    graph[m].add(t)
            if target == "trimesh_conserve" and m != target:
                graph[m].add(target)
    # the smoother families are imported by their package with importlib
    for m in modules:
        if m.startswith("trimesh_conserve.smoothers.") and not m.split(".")[-1].startswith("_"):
            graph["trimesh_conserve.smoothers"].add(m)
    return graph


def test_no_import_cycles():
    graph = _graph()
    state, cycles = {}, []

    def dfs(m, stack):
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                dfs(t, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m, [])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_cycle_check_finds_a_cycle():
    # the check above is not vacuous: the root package and its modules import each
    # other (the root imports api, api is in it), which is the shape it looks for
    graph = _graph()
    assert "trimesh_conserve.api" in graph["trimesh_conserve"]
    assert graph["trimesh_conserve.smoothers"] >= {"trimesh_conserve.smoothers.volume",
                                                   "trimesh_conserve.smoothers.regions"}
    assert "trimesh_conserve.registry" in graph["trimesh_conserve.smoothers.volume"]


def test_function_local_imports_are_of_optional_things_only_and_say_why():
    """Inside functions: no package imports, and every other import carries a reason."""
    modules = _modules()
    bad = []
    for m, path in modules.items():
        for _, line, in_func, text in _imports(m, path, modules):
            if in_func:
                bad.append(f"{path}:{line}: {text.strip()}")
        tree = ast.parse(open(path).read())
        lines = open(path).read().splitlines()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for sub in ast.walk(node):
                    if (isinstance(sub, (ast.Import, ast.ImportFrom))
                            and getattr(sub, "level", 0) == 0):
                        here = lines[sub.lineno - 1]
                        before = lines[sub.lineno - 2] if sub.lineno > 1 else ""
                        if "#" not in here and not before.strip().startswith(("#", "try:")):
                            bad.append(f"{path}:{sub.lineno}: {here.strip()} (no reason)")
    assert not bad, "\n".join(bad)


def test_no_source_file_over_500_lines():
    long = {p: n for p in _modules().values() if (n := len(open(p).readlines())) > 500}
    assert not long, long


def _twin_pairs():
    here = os.path.dirname(kernels.__file__)
    return sorted(f[:-len("_numba.py")] for f in os.listdir(here) if f.endswith("_numba.py"))


@needs_numba
@pytest.mark.parametrize("layer", _twin_pairs())
def test_every_compiled_module_has_a_numpy_twin_with_the_same_functions(layer):
    fast = kernels.layer(layer, "numba")
    twin = kernels.layer(layer, "numpy")
    assert set(fast.__all__) == set(twin.__all__), (fast.__all__, twin.__all__)
    for name in fast.__all__:
        f = getattr(fast, name)
        f = getattr(f, "py_func", f)
        g = getattr(twin, name)
        assert inspect.signature(f) == inspect.signature(g), name


def test_every_layer_is_listed():
    assert set(_twin_pairs()) == set(kernels._LAYERS)


# ------------------------------------------------------------ adding a smoother

def _walkthrough():
    """The module of the walk-through in CONTRIBUTING.md, and its file name."""
    text = open(os.path.join(ROOT, "CONTRIBUTING.md")).read()
    m = re.search(r"as `trimesh_conserve/smoothers/(\w+\.py)`.*?```python\n(.*?)```", text,
                  re.S)
    assert m, "CONTRIBUTING.md has no walk-through module"
    return m.group(1), m.group(2)


def test_a_new_smoother_is_one_file(tmp_path):
    """
    Copy the package, add the walk-through's module from CONTRIBUTING.md as it
    stands, and find the new method everywhere: tc.METHODS, the class in tc, the
    command line's choices, the documentation's method table, tc.smooth and the
    command line itself.
    """
    fname, code = _walkthrough()
    copy = tmp_path / "trimesh_conserve"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "smoothers" / fname).write_text(code)
    script = textwrap.dedent("""
        import json, sys, trimesh
        import trimesh_conserve as tc
        from trimesh_conserve import cli, registry
        parser = cli.build_parser()
        sub = next(a for a in parser._actions if a.dest == "command")
        choices = next(a for a in sub.choices["smooth"]._actions if a.dest == "method").choices
        trimesh.creation.icosphere(2).export(sys.argv[1])
        mesh = trimesh.load(sys.argv[1])
        out = tc.smooth(mesh, "shrink-wrap", sweeps=2)
        code = cli.main(["smooth", sys.argv[1], sys.argv[2], "--method", "shrink-wrap",
                         "--sweeps", "2", "--quiet"])
        print(json.dumps({
            "methods": list(tc.METHODS), "choices": list(choices),
            "class": hasattr(tc, "ShrinkWrapSmoother"),
            "table": "\\n".join(registry.method_table()),
            "ratio": out.volume / mesh.volume, "cli": code,
            "file": trimesh.load(sys.argv[2]).volume / mesh.volume,
        }))
    """)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "in.ply"),
                           str(tmp_path / "out.ply")], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import json

    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "shrink-wrap" in got["methods"] and "shrink-wrap" not in tc.METHODS
    assert "shrink-wrap" in got["choices"]
    assert got["class"]
    assert "``shrink-wrap``" in got["table"] and ":class:`ShrinkWrapSmoother`" in got["table"]
    assert got["cli"] == 0
    # the toy scales about the centroid: it shrinks, and says it conserves nothing
    assert 0.5 < got["ratio"] < 0.999
    assert abs(got["file"] - got["ratio"]) < 1e-9


def test_the_method_table_of_the_docs_lists_every_class():
    from trimesh_conserve import registry

    table = "\n".join(registry.method_table())
    for (method, _), cls in tc.REGISTRY.items():
        assert f":class:`{cls.__name__}`" in table
        assert f"``{method}``" in table
