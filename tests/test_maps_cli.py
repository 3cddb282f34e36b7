"""The command line on 2-D label images: polygon maps in GeoJSON, SVG and DXF."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import shapely
import trimesh

from test_plane import voronoi_image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "trimesh_conserve.cli", *args],
                          capture_output=True, text=True, cwd=ROOT)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def image(tmp_path):
    img = voronoi_image(n=40, k=8, seed=2)
    p = tmp_path / "grains.npy"
    np.save(p, img)
    return p, img


def test_geojson_map_with_report_and_plot(tmp_path, image):
    src, img = image
    out, rep, png = tmp_path / "map.geojson", tmp_path / "rep.json", tmp_path / "map.png"
    args = ["labels", str(src), str(out), "--sweeps", "8", "--spacing", "0.5", "2",
            "--report", str(rep)]
    if pytest.importorskip("matplotlib"):
        args += ["--plot", str(png)]
    proc = run(*args)
    assert "junction angle" in proc.stdout and "worst relative drift" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    labels, counts = np.unique(img, return_counts=True)
    assert sorted(f["properties"]["label"] for f in doc["features"]) == list(labels)
    polys = {f["properties"]["label"]: shapely.from_geojson(json.dumps(f["geometry"]))
             for f in doc["features"]}
    for lab, n in zip(labels, counts):
        assert polys[lab].is_valid
        assert polys[lab].area == pytest.approx(n * 1.0, rel=1e-12)  # GEOS: pixel 0.5 x 2
        feature = next(f for f in doc["features"] if f["properties"]["label"] == lab)
        assert feature["properties"]["area"] == pytest.approx(n * 1.0, rel=1e-12)
    union = shapely.union_all(list(polys.values()))
    assert union.area == pytest.approx(img.size * 1.0, rel=1e-12)
    rec = json.loads(rep.read_text())["files"][0]
    assert rec["kind"] == "map" and rec["drift"] < 1e-12 * 8
    assert rec["angle_error_after"] < rec["angle_error_before"]
    assert rec["triple_junctions"] > 0 and rec["border_vertices"] > 0
    if png.exists():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("ext", [".svg", ".dxf"])
def test_svg_and_dxf_maps(tmp_path, image, ext):
    src, img = image
    out = tmp_path / ("map" + ext)
    run("labels", str(src), str(out), "--quiet", "--fix-junctions")
    path = trimesh.load(str(out))
    assert len(path.entities) > 0
    lo, hi = path.bounds
    assert np.allclose(hi - lo, [img.shape[1], img.shape[0]])


def test_map_errors(tmp_path, image):
    src, _ = image
    proc = run("labels", str(src), str(tmp_path / "map.ply"), check=False)
    assert proc.returncode != 0 and "polygon map" in proc.stdout + proc.stderr
    vol = tmp_path / "vol.npy"
    np.save(vol, np.zeros((4, 4, 4), int))
    proc = run("labels", str(vol), str(tmp_path / "v.geojson"), check=False)
    assert proc.returncode != 0 and "2-D image" in proc.stdout + proc.stderr
    proc = run("labels", str(src), str(tmp_path / "m.geojson"), "--spacing", "1", check=False)
    assert proc.returncode != 0 and "--spacing" in proc.stderr
    out = tmp_path / "m.geojson"
    out.write_text("keep")
    proc = run("labels", str(src), str(out), check=False)
    assert proc.returncode != 0 and out.read_text() == "keep"  # nothing overwritten unasked


def test_geopackage_map(tmp_path, image):
    geopandas = pytest.importorskip("geopandas")
    src, img = image
    out = tmp_path / "map.gpkg"
    run("labels", str(src), str(out), "--quiet", "--sweeps", "5")
    frame = geopandas.read_file(out).sort_values("label")
    labels, counts = np.unique(img, return_counts=True)
    assert list(frame["label"]) == list(labels) and frame.is_valid.all()
    np.testing.assert_allclose(frame.area.values, counts, rtol=1e-12)
    np.testing.assert_allclose(frame["area"].values, counts, rtol=1e-12)
    assert not [p for p in os.listdir(tmp_path) if "partial" in p]


def test_png_label_images(tmp_path):
    from PIL import Image

    img = voronoi_image(n=32, k=6, seed=4).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / "grains.png")
    out = tmp_path / "map.geojson"
    run("labels", str(tmp_path / "grains.png"), str(out), "--quiet")
    doc = json.loads(out.read_text())
    labels, counts = np.unique(img, return_counts=True)
    got = {f["properties"]["label"]: f["properties"]["area"] for f in doc["features"]}
    assert got == pytest.approx(dict(zip(labels.tolist(), counts.astype(float).tolist())),
                                rel=1e-12)
    rgb = np.stack([img * 20, img * 5, img], axis=-1).astype(np.uint8)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    proc = run("labels", str(tmp_path / "rgb.png"), str(tmp_path / "rgb.geojson"), check=False)
    assert proc.returncode != 0 and "colour image" in proc.stderr + proc.stdout
    assert "np.unique" in proc.stderr + proc.stdout


def test_info_on_a_label_image(image):
    src, img = image
    info = json.loads(run("info", str(src), "--json").stdout)
    assert info["kind"] == "label image (2-D)" and info["regions"] == len(np.unique(img))
    assert info["triple_junctions_inside"] > 0 and info["border_vertices"] > 0
    assert info["junctions"] >= info["triple_junctions_inside"]
