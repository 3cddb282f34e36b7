"""Optional extras that are missing give a clear error naming the extra to install."""

import sys

import pytest

from trimesh_conserve import batch, plots


def _hide(monkeypatch, *modules):
    for name in list(sys.modules):
        if any(name == m or name.startswith(m + ".") for m in modules):
            monkeypatch.delitem(sys.modules, name)
    for m in modules:
        monkeypatch.setitem(sys.modules, m, None)  # import now raises ImportError


def test_plot_without_matplotlib_names_the_plot_extra(monkeypatch):
    _hide(monkeypatch, "matplotlib")
    with pytest.raises(ValueError,
                       match=r"needs matplotlib: pip install 'trimesh-conserve\[plot\]'"):
        plots._pyplot()


def test_dask_scheduler_without_dask_names_the_dask_extra(monkeypatch):
    _hide(monkeypatch, "dask", "distributed")
    with pytest.raises(ValueError, match=r"pip install 'trimesh-conserve\[dask\]'"):
        batch.cluster.run_dask([], "tcp://127.0.0.1:1", lambda record: None)


def test_command_line_plot_without_matplotlib_is_one_clear_message(monkeypatch, tmp_path,
                                                                  capsys):
    from trimesh_conserve import cli
    from trimesh_conserve.samples import noisy_icosphere

    src = tmp_path / "in.ply"
    noisy_icosphere(2).export(str(src))
    _hide(monkeypatch, "matplotlib")
    code = cli.main(["smooth", str(src), str(tmp_path / "out.ply"), "--sweeps", "1",
                     "--plot", str(tmp_path / "p.png"), "--quiet"])
    err = capsys.readouterr().err
    assert code != 0
    assert "trimesh-conserve[plot]" in err and "Traceback" not in err


def test_base_install_has_what_trimesh_needs_for_paths():
    # shapely and rtree are base dependencies: Path2D areas and polygons work
    import numpy as np
    import trimesh

    sq = trimesh.load_path(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float))
    assert sq.area == pytest.approx(1.0)
    assert len(sq.polygons_full) == 1
