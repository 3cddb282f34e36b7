"""The registry, the declared options and what each class conserves."""

import inspect

import numpy as np
import pytest
import trimesh

import trimesh_conserve as tc
from trimesh_conserve import cli, registry
from trimesh_conserve.smoothers.base import Smoother

CLASSES = sorted(set(tc.REGISTRY.values()), key=lambda c: c.__name__)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_declared_options_are_the_keyword_only_parameters(cls):
    sig = inspect.signature(cls.__init__)
    params = list(sig.parameters.values())
    assert [p.name for p in params[:2]] == ["self", "geometry"]
    assert all(p.kind is p.KEYWORD_ONLY for p in params[2:])
    assert not any(p.kind is p.VAR_KEYWORD for p in params)
    assert sorted(p.name for p in params[2:]) == sorted(cls.options)


def test_smooth_has_an_explicit_signature_covering_every_option():
    sig = inspect.signature(tc.smooth)
    assert not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    every = set().union(*(c.options for c in CLASSES))
    assert every <= set(sig.parameters)
    keyword_only = {n for n, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY}
    assert every <= keyword_only


def test_method_lists_are_derived_from_the_registry():
    assert set(tc.METHODS) == {m for m, _ in tc.REGISTRY}
    assert set(tc.SURFACE_METHODS) == {m for m, k in tc.REGISTRY if k == "surface"}
    assert set(tc.CURVE_METHODS) == {m for m, k in tc.REGISTRY if k == "curve"}
    conserving = {m for (m, _), c in tc.REGISTRY.items() if c.conserves}
    assert set(tc.CONSERVING_METHODS) == conserving
    assert set(tc.CONSERVING_METHODS) == {"area-node", "area-edge", "volume-node",
                                          "volume-edge", "tsur", "bilateral", "lowpass"}
    # every registered class says what it is and what it keeps
    for (method, kind), cls in tc.REGISTRY.items():
        assert issubclass(cls, Smoother)
        assert kind in cls.kinds
        assert cls.conserves in (None, "volume", "area")
        kept = {"surface": "volume", "curve": "area", "regions": "volume"}[kind]
        assert cls.conserves in (None, kept)
        assert registry.conserved_quantity(method, kind) == cls.conserves


def test_command_line_choices_come_from_the_registry():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    method = next(a for a in sub.choices["smooth"]._actions if a.dest == "method")
    assert tuple(method.choices) == tc.METHODS


def test_the_baselines_conserve_nothing_and_say_so():
    mesh = trimesh.creation.icosphere(3)
    for (method, kind), cls in tc.REGISTRY.items():
        if kind != "surface":
            continue
        out = tc.smooth(mesh, method, sweeps=3)
        change = abs(out.volume / mesh.volume - 1)
        if cls.conserves:
            assert change < 1e-12 * 3
        else:
            assert change > 1e-6


def test_unknown_method_lists_the_methods():
    with pytest.raises(ValueError, match="unknown method 'smooth-it'.*volume-edge"):
        tc.smooth(trimesh.creation.box(), "smooth-it")


def test_backend_is_checked_in_one_place():
    from trimesh_conserve import kernels, schedule

    t = tc.SurfaceTable(trimesh.creation.box().faces, 8)
    calls = [
        lambda: tc.SurfaceTable(t.faces, 8, backend="fortran"),
        lambda: schedule.node_schedule(t, np.ones(8, bool), backend="fortran"),
        lambda: kernels.get_backend("fortran"),
        lambda: tc.VolumeEdgeSmoother(trimesh.creation.icosphere(1), backend="fortran"),
    ]
    for call in calls:
        with pytest.raises(ValueError, match="`backend` must be 'auto', 'numba' or 'numpy', "
                           "got 'fortran'"):
            call()


def test_smooth_conserving_shows_the_explicit_options():
    from trimesh.path import Path2D

    for cls, default in ((trimesh.Trimesh, None), (Path2D, "area-edge")):  # None: picked
        sig = inspect.signature(cls.smooth_conserving)
        assert not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        assert sig.parameters["method"].default == default
        assert {"sweeps", "relax", "fixed", "guard"} <= set(sig.parameters)
