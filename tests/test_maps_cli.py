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


def _geotiff(path, img, transform, crs="EPSG:32633", count=1):
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(path, "w", driver="GTiff", height=img.shape[0], width=img.shape[1],
                       count=count, dtype=str(img.dtype), crs=crs,
                       transform=transform) as dst:
        for b in range(1, count + 1):
            dst.write(img, b)


@pytest.mark.parametrize("north_up", [True, False])
def test_geotiff_map_lands_where_the_file_puts_it(tmp_path, north_up):
    """A GeoTIFF's transform places every pixel (rows running down the map for a
    north-up raster), and its CRS goes into the GeoJSON."""
    Affine = pytest.importorskip("rasterio.transform").Affine
    import trimesh_conserve as tc

    img = voronoi_image(n=30, k=6, seed=5).astype(np.int32)
    img[:4, :5] = 99  # a block at the first rows and columns of the file
    x0, y0, d = 500000.0, 4100000.0, 30.0
    T = Affine(d, 0, x0, 0, -d, y0) if north_up else Affine(d, 0, x0, 0, d, y0)
    src = tmp_path / "cover.tif"
    _geotiff(src, img, T)
    labels, spacing, origin, crs = tc.load_label_image(src)
    assert crs == "EPSG:32633" and np.allclose(spacing, [d, d])
    assert np.array_equal(labels, img[::-1] if north_up else img)
    out, rep = tmp_path / "cover.geojson", tmp_path / "rep.json"
    run("labels", str(src), str(out), "--sweeps", "5", "--report", str(rep))
    doc = json.loads(out.read_text())
    assert doc["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32633"
    polys = {f["properties"]["label"]: shapely.from_geojson(json.dumps(f["geometry"]))
             for f in doc["features"]}
    # the block of pixels (rows 0-3, columns 0-4 of the file) in world coordinates,
    # by the file's own transform: pixel (r, c) has its corner at T @ (c, r)
    corners = np.array([T @ (c, r) for r in (0, 4) for c in (0, 5)])
    block = shapely.box(*corners.min(axis=0), *corners.max(axis=0))
    assert polys[99].area == pytest.approx(20 * d * d, rel=1e-12)
    assert polys[99].intersection(block).area > 0.9 * block.area  # smoothed, not moved
    bounds = np.array([T @ (0, 0), T @ (30, 30)])
    whole = shapely.box(*bounds.min(axis=0), *bounds.max(axis=0))
    assert shapely.union_all(list(polys.values())).symmetric_difference(whole).area < 1e-6
    rec = json.loads(rep.read_text())["files"][0]
    assert rec["crs"] == "EPSG:32633" and rec["drift"] < 5e-12
    info = run("info", str(src)).stdout
    assert "EPSG:32633" in info and "30.0, 30.0" in info


def test_geotiff_refusals(tmp_path):
    Affine = pytest.importorskip("rasterio.transform").Affine

    img = voronoi_image(n=12, k=3, seed=1).astype(np.uint8)
    rotated = tmp_path / "rotated.tif"
    _geotiff(rotated, img, Affine(1, 0.2, 0, 0.1, -1, 0))
    proc = run("labels", str(rotated), str(tmp_path / "r.geojson"), check=False)
    assert proc.returncode != 0 and "rotated or sheared" in proc.stdout + proc.stderr
    rgb = tmp_path / "rgb.tif"
    _geotiff(rgb, img, Affine(1, 0, 10, 0, -1, 20), count=3)
    proc = run("labels", str(rgb), str(tmp_path / "c.geojson"), check=False)
    assert proc.returncode != 0 and "colour" in proc.stdout + proc.stderr
    assert not (tmp_path / "r.geojson").exists() and not (tmp_path / "c.geojson").exists()
