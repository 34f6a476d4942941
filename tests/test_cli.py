"""The command line end to end, through a subprocess."""
import json
import subprocess
import sys

import numpy as np
import pytest

import fastfeat
from fastfeat.io import read_points
from conftest import shared_file


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fastfeat", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_version():
    p = run("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"fastfeat {fastfeat.__version__}", (p.stdout, p.stderr)


def test_detect_fields_equal_api(tmp_path):
    src = shared_file("scans/simple.laz")
    out = tmp_path / "out.laz"
    p = run("detect", src, "-o", out, "--k-max", 32, "--threads", 1, "--summary", tmp_path / "s.json")
    assert p.returncode == 0, p.stderr
    got = read_points(out)
    ref = fastfeat.detect(read_points(src).xyz, k_max=32)
    np.testing.assert_array_equal(got.fields["k_stop"], ref.k_stop)
    np.testing.assert_array_equal(got.fields["is_feature"].astype(bool), ref.is_feature)
    np.testing.assert_allclose(got.fields["feature_distance_filtered"], ref.filtered)
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["features"] == ref.n_features and s["params"]["k_max"] == 32
    assert s["distance_estimate"] == ref.distance_estimate and s["threshold"] == ref.threshold
    assert (s["filter_sigma_range"], s["filter_alpha"]) == ref.filter_settings


def test_exit_codes_and_no_partial_output(tmp_path):
    p = run("detect", tmp_path / "missing.las", "-o", tmp_path / "o.las")
    assert p.returncode == 2 and "no such file" in p.stderr and "Traceback" not in p.stderr
    (tmp_path / "bad.las").write_bytes(b"LASF" + b"\x00" * 300)
    p = run("detect", tmp_path / "bad.las", "-o", tmp_path / "o.las")
    assert p.returncode == 2 and "bad.las" in p.stderr
    assert not (tmp_path / "o.las").exists()
    np.save(tmp_path / "a.npy", np.random.default_rng(0).random((500, 3)))
    (tmp_path / "exists.npy").write_bytes(b"keep")
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "exists.npy")
    assert p.returncode == 2 and "exists" in p.stderr
    assert (tmp_path / "exists.npy").read_bytes() == b"keep"
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "nofolder" / "o.npy")
    assert p.returncode == 2 and "folder" in p.stderr
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "o.npy", "--k-min", "2")
    assert p.returncode == 2 and "k_min" in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.npy", "bad.las", "exists.npy"]


def test_info_and_demo(tmp_path):
    p = run("info", shared_file("scans/simple.las"))
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["points"] == 1065 and "intensity" in info["fields"] and info["mean_spacing_estimate"] > 0
    assert "detection" not in info
    p = run("detect", shared_file("scans/simple.las"), "-o", tmp_path / "d.las", "--k-max", 32,
            "--summary", tmp_path / "s.json")
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    info = json.loads(run("info", tmp_path / "d.las").stdout)  # the detection's own spacing and threshold
    assert (info["detection"]["spacing"], info["detection"]["threshold"]) == (s["mean_spacing"], s["threshold"])
    p = run("demo", "--points", 4000, "-o", tmp_path)
    assert p.returncode == 0, p.stderr
    demo = json.loads(p.stdout)
    assert demo["features"] > 0 and (tmp_path / "box_cylinder_features.ply").exists()
    # clean: 'auto' = plane, Th 2.15 in-plane spacings, which the mean spacing matches within a few %
    assert demo["distance_estimate"] == "plane" and 2.0 <= demo["threshold_spacings"] <= 2.15
    p = run("demo", "--shape", "lathe", "--seed", 3, "--points", 20000)
    assert p.returncode == 0, p.stderr
    demo = json.loads(p.stdout)
    assert (demo["shape"], demo["seed"]) == ("lathe", 3) and demo["f1_vs_2_spacings"] > 0.9


def test_lines_command(tmp_path):
    from fastfeat import datasets
    from fastfeat.lines import feature_lines

    v, f = datasets.cube_mesh()
    pts = datasets.sample_mesh(v, f, 8000, seed=1).points
    np.save(tmp_path / "cube.npy", pts)
    assert run("detect", tmp_path / "cube.npy", "-o", tmp_path / "d.ply").returncode == 0
    p = run("lines", tmp_path / "d.ply", "-o", tmp_path / "l.obj")
    assert p.returncode == 0, p.stderr
    assert "polylines" in p.stderr and "features of a detect output, streamed" in p.stderr
    res = fastfeat.detect(pts)
    # the PLY holds the detection's spacing: only the feature points are read, in its lengths
    want = feature_lines(pts, res.is_feature, res.spacing)
    text = (tmp_path / "l.obj").read_text().splitlines()
    assert sum(t.startswith("v ") for t in text) == want.vertices.shape[0]
    assert sum(t.startswith("l ") for t in text) == len(want.polylines)
    p = run("lines", tmp_path / "d.ply", "-o", tmp_path / "short.obj", "--link", 1.2)  # reaches fewer gaps
    short = feature_lines(pts, res.is_feature, res.spacing, link=1.2)
    text = (tmp_path / "short.obj").read_text().splitlines()
    assert p.returncode == 0 and sum(t.startswith("l ") for t in text) == len(short.polylines), p.stderr
    assert short.length < 0.5 * want.length  # a cube's 12 edges fall apart into short pieces, dropped
    # an NPY detect output holds no spacing: the mean nearest distance is measured again, the same
    assert run("detect", tmp_path / "cube.npy", "-o", tmp_path / "d.npy").returncode == 0
    p = run("lines", tmp_path / "d.npy", "-o", tmp_path / "n.obj")
    assert p.returncode == 0 and "streamed" not in p.stderr, p.stderr
    assert (tmp_path / "n.obj").read_text() == (tmp_path / "l.obj").read_text()
    p = run("render", tmp_path / "d.npy", "-o", tmp_path / "n.png", "--lines", "--views", "top")
    assert p.returncode == 0 and "fields of a detect output" in p.stderr and "streamed" not in p.stderr, p.stderr
    # a plain point file is detected first; an existing output is kept
    p = run("lines", tmp_path / "cube.npy", "-o", tmp_path / "l.ply")
    assert p.returncode == 0 and "detected now" in p.stderr, p.stderr
    p = run("lines", tmp_path / "cube.npy", "-o", tmp_path / "l.ply")
    assert p.returncode == 2 and "exists" in p.stderr
    p = run("lines", tmp_path / "cube.npy", "-o", tmp_path / "l.txt", "--overwrite")
    assert p.returncode == 2 and ".obj or .ply" in p.stderr and not (tmp_path / "l.txt").exists()
    # far strays do not stretch the spacing the lengths are in (as detect reads it; the plain mean: 2.9x)
    strays = np.random.default_rng(4).random((160, 3)) * 20 - 10
    np.save(tmp_path / "strays.npy", np.vstack([pts, strays]))
    assert run("detect", tmp_path / "strays.npy", "-o", tmp_path / "s.ply").returncode == 0
    p = run("lines", tmp_path / "s.ply", "-o", tmp_path / "s.obj")
    got = float(p.stderr.rsplit("spacing ", 1)[1].rstrip(")\n"))
    ref = fastfeat.detect(np.vstack([pts, strays])).spacing
    assert p.returncode == 0 and abs(got / ref - 1) < 1e-5, (got, ref)
    # rows with NaN coordinates: detect drops them, lines leaves them out (detected now or from its output)
    bad = np.vstack([pts, [[np.nan, 0.0, 0.0]]])
    np.save(tmp_path / "nan.npy", bad)
    assert run("lines", tmp_path / "nan.npy", "-o", tmp_path / "nan.obj").returncode == 0
    assert run("detect", tmp_path / "nan.npy", "-o", tmp_path / "dnan.npy", "--nonfinite", "drop").returncode == 0
    p = run("lines", tmp_path / "dnan.npy", "-o", tmp_path / "dnan.obj")
    assert p.returncode == 0, p.stderr
    for name in ("nan.obj", "dnan.obj"):
        assert any(t.startswith("l ") for t in (tmp_path / name).read_text().splitlines()), name
    # measured again (an NPY output): within 1%
    assert run("detect", tmp_path / "strays.npy", "-o", tmp_path / "s2.npy").returncode == 0
    p = run("lines", tmp_path / "s2.npy", "-o", tmp_path / "s2.obj")
    got = float(p.stderr.rsplit("spacing ", 1)[1].rstrip(")\n"))
    assert p.returncode == 0 and abs(got / ref - 1) < 0.01, (got, ref)


def test_info_streams_las_ply_npy_chunk_by_chunk(tmp_path, monkeypatch, capsys):
    from fastfeat import cli, datasets, detect_output, sources, spacing_estimate

    v, f = datasets.box_cylinder_mesh()
    # i.i.d., as scans are more nearly (the spacing from whole cells: tests/test_spacing_estimate.py)
    pts = datasets.sample_mesh(v, f, 5_000, seed=3, sampling="uniform").points * 100 + [500000, 4000000, 100]
    pts[7] = np.nan  # not a bound
    arr = np.empty(len(pts), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("intensity", "u2")])
    arr["x"], arr["y"], arr["z"], arr["intensity"] = *pts.T, 5
    np.save(tmp_path / "a.npy", arr)
    np.save(tmp_path / "b.npy", arr[np.isfinite(pts).all(axis=1)])  # LAS holds no NaN
    assert run("detect", tmp_path / "b.npy", "-o", tmp_path / "d.laz").returncode == 0
    assert run("detect", tmp_path / "a.npy", "-o", tmp_path / "d.ply", "--nonfinite", "drop").returncode == 0
    monkeypatch.setattr(detect_output, "CHUNK", 700)
    monkeypatch.setattr(spacing_estimate, "SAMPLE_POINTS", 1_000)  # cells of about a fifth

    def whole(*a, **k):
        raise AssertionError("read whole")

    monkeypatch.setattr(sources, "read_points", whole)
    ok = pts[np.isfinite(pts).all(axis=1)]
    for name in ("a.npy", "d.laz", "d.ply"):
        assert cli.main(["info", str(tmp_path / name)]) == 0
        info = json.loads(capsys.readouterr().out)
        assert info["points"] == len(pts) - name.endswith(".laz") and info["fields"]["intensity"] == "uint16", name
        tol = 1e-3 if name.endswith(".laz") else 0  # LAS stores millimetres
        np.testing.assert_allclose(info["bounds_min"], ok.min(axis=0), atol=tol, rtol=0)
        np.testing.assert_allclose(info["bounds_max"], ok.max(axis=0), atol=tol, rtol=0)
        ref = datasets.mean_spacing(ok)
        assert abs(info["mean_spacing_estimate"] / ref - 1) < 0.1, (name, info["mean_spacing_estimate"], ref)
        assert ("detection" in info) == (name != "a.npy")


def test_lines_and_render_stream_a_las_detect_output_chunk_by_chunk(tmp_path, monkeypatch):
    from fastfeat import cli, datasets, detect_output
    from fastfeat.io.metadata import read_metadata
    from fastfeat.lines import feature_lines, write_lines

    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, 20_000, seed=2).points * 100 + [500000, 4000000, 100]
    np.save(tmp_path / "bc.npy", pts)
    assert run("detect", tmp_path / "bc.npy", "-o", tmp_path / "d.laz").returncode == 0
    d = read_points(tmp_path / "d.laz")
    spacing = read_metadata(tmp_path / "d.laz")["spacing"]
    mask = d.fields["is_feature"].astype(bool) & (d.fields["feature_type"] != 2)
    want = feature_lines(d.xyz, mask, spacing)
    monkeypatch.setattr(detect_output, "CHUNK", 1_500)  # 14 chunks
    assert cli.main(["lines", str(tmp_path / "d.laz"), "-o", str(tmp_path / "l.obj"), "--quiet"]) == 0
    write_lines(tmp_path / "w.obj", want)
    assert want.polylines and (tmp_path / "l.obj").read_text() == (tmp_path / "w.obj").read_text()
    # every point where the file has no more than the sample asked; else about that many, at random
    got = detect_output.read_streamed(tmp_path / "d.laz", sample=len(d))
    np.testing.assert_array_equal(got.xyz, d.xyz)
    np.testing.assert_array_equal(got.filtered, d.fields["feature_distance_filtered"])
    np.testing.assert_array_equal(got.features, d.xyz[mask])
    got = detect_output.read_streamed(tmp_path / "d.laz", sample=2_000)
    assert 1_800 < len(got.xyz) < 2_200 and got.features.shape == (int(mask.sum()), 3)
    at = {tuple(p): i for i, p in enumerate(d.xyz)}
    rows = np.array([at[tuple(p)] for p in got.xyz])
    assert np.all(np.diff(rows) > 0)  # in file order
    np.testing.assert_array_equal(got.filtered, d.fields["feature_distance_filtered"][rows])
    np.testing.assert_array_equal(got.scatter, d.fields["feature_type"][rows] == 2)
    monkeypatch.undo()
    p = run("render", tmp_path / "d.laz", "-o", tmp_path / "d.png", "--lines", "--views", "top")
    assert p.returncode == 0 and "streamed" in p.stderr and f"{int(mask.sum()):,} features" in p.stderr, p.stderr


def test_render_command_on_detect_output(tmp_path):
    src = shared_file("scans/simple.las")
    assert run("detect", src, "-o", tmp_path / "d.las", "--k-max", 32).returncode == 0
    p = run("render", tmp_path / "d.las", "-o", tmp_path / "v.png", "--width", 800, "--height", 400)
    assert p.returncode == 0, p.stderr
    from matplotlib.image import imread

    assert imread(tmp_path / "v.png").shape[:2] == (400, 800)
    p = run("render", src, "-o", tmp_path / "w.png", "--k-max", 32, "--views", "top")
    assert p.returncode == 0 and (tmp_path / "w.png").exists()
    p = run("render", tmp_path / "d.las", "-o", tmp_path / "l.png", "--lines", "--views", "iso")
    assert p.returncode == 0 and (tmp_path / "l.png").exists(), p.stderr
    # an existing picture is kept unless asked
    before = (tmp_path / "l.png").read_bytes()
    p = run("render", tmp_path / "d.las", "-o", tmp_path / "l.png", "--views", "top")
    assert p.returncode == 2 and "exists" in p.stderr and (tmp_path / "l.png").read_bytes() == before
    assert run("render", tmp_path / "d.las", "-o", tmp_path / "l.png", "--views", "top", "--overwrite").returncode == 0
    # a y-up mesh sample: the picture turned, a bad axis named
    p = run("render", tmp_path / "d.las", "-o", tmp_path / "y.png", "--views", "front", "--up", "y")
    assert p.returncode == 0 and (tmp_path / "y.png").exists(), p.stderr
    p = run("render", tmp_path / "d.las", "-o", tmp_path / "w2.png", "--up", "w")
    assert p.returncode == 2 and "--up" in p.stderr and not (tmp_path / "w2.png").exists()


def test_nonfinite_drop_through_cli(tmp_path):
    pts = np.random.default_rng(0).random((400, 3))
    pts[7] = np.nan
    np.save(tmp_path / "a.npy", pts)
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "o.npy")
    assert p.returncode == 2 and "first at index 7" in p.stderr
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "o.npy", "--nonfinite", "drop", "--k-max", 16)
    assert p.returncode == 0, p.stderr
    out = np.load(tmp_path / "o.npy")
    assert out["k_stop"][7] == -1 and not out["is_feature"][7] and np.isnan(out["feature_distance"][7])


def test_sigint_leaves_no_output_and_keeps_existing(tmp_path):
    import signal
    import time

    pts = np.random.default_rng(0).random((1_500_000, 3))
    np.save(tmp_path / "big.npy", pts)
    (tmp_path / "out.npy").write_bytes(b"previous result")
    # `python -m fastfeat`, with Python's Ctrl-C handler even where this run inherited SIGINT ignored
    # (a job started with `&` from a script: Python then leaves it ignored)
    launch = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
              "runpy.run_module('fastfeat', run_name='__main__', alter_sys=True)")
    proc = subprocess.Popen([sys.executable, "-c", launch, "detect", str(tmp_path / "big.npy"), "-o",
                             str(tmp_path / "out.npy"), "--overwrite", "--threads", "1"],
                            stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert (tmp_path / "out.npy").read_bytes() == b"previous result"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["big.npy", "out.npy"]


@pytest.mark.parametrize("name", ["simple.las", "simple.laz"])
def test_truncated_real_files_exit_2(tmp_path, name):
    data = shared_file(f"scans/{name}").read_bytes()
    bad = tmp_path / name
    bad.write_bytes(data[: len(data) // 2])
    p = run("detect", bad, "-o", tmp_path / ("out" + bad.suffix))
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert name in p.stderr and "Traceback" not in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == [name]


def test_truncated_binary_ply_and_wrong_extension(tmp_path):
    import plyfile

    pts = np.random.default_rng(0).random((500, 3)).astype("f4")
    v = np.empty(500, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    v["x"], v["y"], v["z"] = pts.T
    plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")]).write(tmp_path / "a.ply")
    data = (tmp_path / "a.ply").read_bytes()
    (tmp_path / "a.ply").write_bytes(data[: len(data) - 3000])
    p = run("detect", tmp_path / "a.ply", "-o", tmp_path / "o.ply")
    assert p.returncode == 2 and "a.ply" in p.stderr
    (tmp_path / "scan.e57").write_bytes(b"x")
    p = run("detect", tmp_path / "scan.e57", "-o", tmp_path / "o.ply")
    assert p.returncode == 2 and "unsupported extension" in p.stderr
    p = run("detect", tmp_path, "-o", tmp_path / "o.ply")
    assert p.returncode == 2
    assert not (tmp_path / "o.ply").exists()


def test_unreadable_file(tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("running as root: file permissions do not stop reads")
    np.save(tmp_path / "a.npy", np.zeros((10, 3)))
    (tmp_path / "a.npy").chmod(0)
    p = run("detect", tmp_path / "a.npy", "-o", tmp_path / "o.npy")
    assert p.returncode == 2 and "permission" in p.stderr


def test_detect_thins_scan_lines_far_apart_when_asked(tmp_path):
    from fastfeat import datasets
    from fastfeat.metrics import mask_scores

    s = datasets.sample_mesh(*datasets.cube_mesh(), 20_000, sampling="scanlines", line_ratio=6.0, seed=1)
    pts = s.points.copy()
    pts[7] = np.nan
    np.save(tmp_path / "lines.npy", pts)
    p = run("detect", tmp_path / "lines.npy", "-o", tmp_path / "plain.npy", "--quiet", "--nonfinite", "drop")
    assert p.returncode == 0 and "ScanLineWarning" in p.stderr and "--thin" in p.stderr
    p = run("detect", tmp_path / "lines.npy", "-o", tmp_path / "thin.npy", "--thin", "--nonfinite", "drop",
            "--summary", tmp_path / "s.json")
    assert p.returncode == 0 and "ScanLineWarning" not in p.stderr, p.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    keep = fastfeat.thin(np.delete(s.points, 7, axis=0))
    assert summary["thinned_points"] == len(pts) - 1 - keep.size and summary["points"] == len(pts)
    got = read_points(tmp_path / "thin.npy").fields["is_feature"]
    assert got.size == len(pts) and not got[7]  # the dropped point keeps its own (empty) result
    # every point takes its nearest kept point's flag: the edges at the lines' resolution
    band = 2.0 * summary["mean_spacing"]
    ok = np.arange(len(pts)) != 7
    assert mask_scores(got[ok], s.edge_distance[ok] <= band)["f1"] > 0.85
    plain = read_points(tmp_path / "plain.npy").fields["is_feature"]
    assert mask_scores(plain[ok], s.edge_distance[ok] <= band)["f1"] < 0.3
    for extra, message in ((["--thin=0"], "expected a distance > 0"),
                           (["--thin", "--merge-duplicates"], "give one"),
                           (["--thin", "--tile-points", "5000"], "--thin runs in memory only")):
        p = run("detect", tmp_path / "lines.npy", "-o", tmp_path / "t.npy", *extra)
        assert p.returncode == 2 and message in p.stderr, p.stderr


def test_detect_merges_near_duplicates_when_asked(tmp_path):
    from fastfeat import datasets

    s = datasets.sample_mesh(*datasets.cube_mesh(), 20_000, seed=3)
    rng = np.random.default_rng(4)
    twin = np.flatnonzero(rng.random(len(s.points)) < 0.3)
    pts = np.concatenate([s.points, s.points[twin] + rng.normal(0, 1e-3 * s.spacing, (twin.size, 3))])
    np.save(tmp_path / "twins.npy", pts)
    p = run("detect", tmp_path / "twins.npy", "-o", tmp_path / "plain.npy", "--quiet")
    assert p.returncode == 0 and "NearDuplicateWarning" in p.stderr and "--merge-duplicates" in p.stderr
    p = run("detect", tmp_path / "twins.npy", "-o", tmp_path / "merged.npy", "--merge-duplicates",
            "--summary", tmp_path / "s.json")
    assert p.returncode == 0 and "NearDuplicateWarning" not in p.stderr, p.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["merged_points"] == twin.size and summary["points"] == len(pts)
    got = read_points(tmp_path / "merged.npy").fields["is_feature"]
    assert got.size == len(pts) and np.array_equal(got[len(s.points):], got[twin])  # a twin gets its group's
    ref = fastfeat.detect(s.points)
    assert abs(summary["mean_spacing"] / ref.spacing - 1) < 0.01
    p = run("detect", tmp_path / "twins.npy", "-o", tmp_path / "t.npy", "--merge-duplicates", "--tile-points", 5000)
    assert p.returncode == 2 and "--merge-duplicates runs in memory only" in p.stderr
    p = run("detect", tmp_path / "twins.npy", "-o", tmp_path / "t.npy", "--merge-duplicates=-1")
    assert p.returncode == 2 and "expected a distance >= 0" in p.stderr
