"""Tiled (out-of-core) and Dask runs give exactly the in-memory result."""
import os

import numpy as np
import pytest
from pykdtree.kdtree import KDTree

import fastfeat
import fastfeat.datasets as ds
from fastfeat.io import InputError, read_points
from fastfeat.io.metadata import read_metadata, result_metadata
from fastfeat.params import Parameters
from fastfeat.tile_plan import plan_tiles, scan
from fastfeat.tiles import detect_tiled, parse_memory, tile_points_for
from fastfeat.sources import ArraySource

FIELDS = ("distance", "filtered", "is_feature", "feature_type", "k_stop", "normal", "eigenvalues")


def assert_same(a, b):
    for k in FIELDS:
        x, y = getattr(a, k), getattr(b, k)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{k}: {np.sum(x != y)} points differ"
    assert a.spacing == b.spacing and a.max_distance == b.max_distance and a.threshold == b.threshold


@pytest.fixture(scope="module")
def million():
    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 1_000_000, seed=5, sampling="uniform").points
    return pts[np.random.default_rng(1).permutation(len(pts))]


def test_million_points_in_eight_or_more_tiles_equal_in_memory(million):
    ref = fastfeat.detect(million)
    run = detect_tiled(million, tile_points=120_000)
    assert run.tiles >= 8
    assert run.loaded > len(million)  # the halos really were loaded
    assert_same(ref, run.result)
    # clean: 'auto' is the plane estimate (crease lines included), in tiles too
    assert ref.distance_estimate == run.result.distance_estimate == run.distance_estimate == "plane"


def _noisy_with_outliers(n, seed):
    v, f = ds.box_cylinder_mesh()
    s = ds.sample_mesh(v, f, n, seed=seed, noise=0.3, outliers=0.002)
    rng = np.random.default_rng(seed)
    far = rng.uniform(-3, 3, size=(20, 3)) * [1, 1, 0.2] + [0, 0, 2.5]  # isolated points far above
    dense = rng.normal(size=(3000, 3)) * 0.01 + [0.3, 0.1, 0.6]  # a 1000x denser clump
    return np.vstack([s.points, far, dense])[rng.permutation(n + 3020)]


@pytest.mark.parametrize("method", ["paper", "robust"])
def test_outliers_and_density_contrast_fetch_balls_and_stay_exact(method):
    pts = _noisy_with_outliers(60_000, 2)
    ref = fastfeat.detect(pts, method=method, filter_iterations=2)
    run = detect_tiled(pts, tile_points=6_000, method=method, filter_iterations=2)
    assert run.rounds["grow"] >= 2  # the isolated points needed more than the halo
    assert (ref.feature_type == 2).sum() > 100  # the dense clump is volumetric scatter
    assert_same(ref, run.result)
    assert ref.noise_sigma == run.result.noise_sigma
    # 'robust' leaves the far points (> 6x the median) and the clump (volumetric scatter) out of the
    # mean spacing, in tiles too (assert_same); the paper's is the plain mean
    nn = KDTree(pts).query(pts, k=2)[0][:, 1]
    if method == "paper":
        assert ref.spacing == pytest.approx(nn.mean(), rel=1e-12)
    else:
        surface = (nn <= 6 * np.median(nn)) & (ref.feature_type != 2)
        assert ref.spacing == pytest.approx(nn[surface].mean(), rel=0.02) and abs(ref.spacing / nn.mean() - 1) > 1e-3
    assert ref.denoise_neighbors == run.result.denoise_neighbors == run.denoise_neighbors
    assert (ref.denoise_neighbors >= 8) == (method == "robust")  # noise 0.3: the growth ran on projected points
    assert ("replan" in run.seconds) == (method == "robust")  # tiles cut again with the denoising reach
    # Gaussian noise reads alike at every sample: 'auto' is the plane estimate on the projected points
    assert ref.distance_estimate == run.distance_estimate == ("plane" if method == "robust" else "radius")


def test_scatter_vote_without_filter_passes_stays_exact():
    pts = _noisy_with_outliers(30_000, 4)
    ref = fastfeat.detect(pts, filter_iterations=0)
    assert (ref.feature_type == 2).sum() > 100
    assert_same(ref, detect_tiled(pts, tile_points=4_000, filter_iterations=0).result)


def test_point_order_does_not_change_tiled_result():
    pts = _noisy_with_outliers(30_000, 3)
    perm = np.random.default_rng(0).permutation(len(pts))
    a = detect_tiled(pts, tile_points=4_000).result
    b = detect_tiled(pts[perm], tile_points=3_000).result
    assert np.array_equal(a.filtered[perm], b.filtered)
    assert np.array_equal(a.k_stop[perm], b.k_stop)


def _write_las(path, pts, offset, scale=0.001):
    import laspy

    h = laspy.LasHeader(point_format=6, version="1.4")
    h.offsets = offset
    h.scales = [scale] * 3
    las = laspy.LasData(h)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.intensity = (np.arange(len(pts)) % 65535).astype(np.uint16)
    las.classification = (np.arange(len(pts)) % 7).astype(np.uint8)
    las.write(path)


@pytest.mark.parametrize("ext", [".laz", ".las"])
def test_laz_file_streamed_in_tiles_equals_in_memory_and_keeps_fields(tmp_path, ext):
    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 150_000, seed=4).points * 100 + [500000, 4000000, 100]
    pts = pts[np.random.default_rng(2).permutation(len(pts))]
    src = tmp_path / f"in{ext}"
    _write_las(src, pts, [500000, 4000000, 0])
    cloud = read_points(src)
    ref = fastfeat.detect(cloud.xyz)
    out = tmp_path / f"out{ext}"
    run = detect_tiled(src, output=out, tile_points=20_000, chunk=25_000)
    assert run.tiles >= 8 and run.features == ref.n_features
    got = read_points(out)
    assert np.array_equal(got.xyz, cloud.xyz)
    for name in ("intensity", "classification"):
        assert np.array_equal(got.fields[name], cloud.fields[name])
    assert np.array_equal(got.fields["feature_distance"], ref.distance)
    assert np.array_equal(got.fields["feature_distance_filtered"], ref.filtered)
    assert np.array_equal(got.fields["is_feature"].astype(bool), ref.is_feature)
    assert np.array_equal(got.fields["k_stop"], ref.k_stop)
    assert got.fields["feature_type"].dtype == np.uint8
    assert np.array_equal(got.fields["feature_type"], ref.feature_type)
    assert np.allclose(got.fields["nx"], ref.normal[:, 0], atol=1e-6)
    assert read_metadata(out) == result_metadata(ref)  # the same spacing and threshold as in memory
    assert not [p for p in os.listdir(tmp_path) if ".part" in p]


def test_coarse_las_scale_reads_as_alike_noise_in_tiles_and_in_memory(tmp_path):
    # a scale of half a spacing: the rounding is most of the noise the sample reads; both paths
    # recognise the lattice from the same sampled points and agree exactly
    v, f = ds.lathe_mesh(seed=3)
    s = ds.sample_mesh(v, f, 60_000, seed=2)
    src = tmp_path / "coarse.las"
    _write_las(src, s.points * 100 + [500000, 4000000, 100], [500000, 4000000, 0], scale=0.5 * s.spacing * 100)
    cloud = read_points(src)
    ref = fastfeat.detect(cloud.xyz)
    assert ref.distance_estimate == "plane"
    run = detect_tiled(src, tile_points=15_000, chunk=20_000)
    assert run.tiles >= 4
    assert np.array_equal(run.result.filtered, ref.filtered)
    assert np.array_equal(run.result.is_feature, ref.is_feature)


def test_real_evlr_file_keeps_crs_and_evlrs(tmp_path):
    from conftest import shared_file
    import laspy

    src = shared_file("scans/1_4_w_evlr.laz")
    out = tmp_path / "out.laz"
    detect_tiled(src, output=out, tile_points=300, k_max=32)
    with laspy.open(src) as a, laspy.open(out) as b:
        assert b.header.point_count == a.header.point_count
        assert len(b.read_evlrs() or []) == len(a.read_evlrs() or [])
        wkt = [v.string for v in a.header.vlrs if type(v).__name__ == "WktCoordinateSystemVlr"]
        assert wkt and [v.string for v in b.header.vlrs if type(v).__name__ == "WktCoordinateSystemVlr"] == wkt


def test_binary_ply_streamed_keeps_properties_and_faces(tmp_path):
    from plyfile import PlyData, PlyElement

    v, f = ds.cube_mesh()
    pts = ds.sample_mesh(v, f, 30_000, seed=6).points
    vert = np.empty(len(pts), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("nx", "f4"), ("ny", "f4"),
                                     ("nz", "f4"), ("red", "u1")])
    for i, c in enumerate("xyz"):
        vert[c] = pts[:, i]
    vert["nx"], vert["ny"], vert["nz"], vert["red"] = 1.0, 0.0, 0.0, 7
    faces = np.array([([0, 1, 2],), ([2, 3, 4],)], dtype=[("vertex_indices", "i4", (3,))])
    src = tmp_path / "in.ply"
    PlyData([PlyElement.describe(vert, "vertex"), PlyElement.describe(faces, "face")]).write(src)
    cloud = read_points(src)
    ref = fastfeat.detect(cloud.xyz)
    out = tmp_path / "out.ply"
    detect_tiled(src, output=out, tile_points=4_000)
    got = PlyData.read(out)
    g = got["vertex"].data
    assert np.array_equal(g["nx"], vert["nx"]) and np.array_equal(g["red"], vert["red"])  # the file's own normals
    assert np.allclose(g["feature_nx"], ref.normal[:, 0], atol=1e-6)
    assert np.array_equal(g["feature_distance_filtered"], ref.filtered)
    assert np.array_equal(g["k_stop"], ref.k_stop)
    assert len(got["face"].data) == 2
    assert read_metadata(out) == result_metadata(ref)


@pytest.mark.parametrize("layout", ["structured", "columns"])
def test_npy_file_memory_mapped_in_tiles_writes_what_write_points_writes(tmp_path, monkeypatch, layout):
    from fastfeat import sources, tiled_output
    from fastfeat.io import write_points

    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 40_000, seed=8).points
    if layout == "structured":  # the file's own normals and an old is_feature: kept / replaced in place
        arr = np.empty(len(pts), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("nx", "f4"), ("is_feature", "u1"),
                                        ("intensity", "<u2")])
        for i, c in enumerate("xyz"):
            arr[c] = pts[:, i]
        arr["nx"], arr["is_feature"], arr["intensity"] = 0.5, 9, np.arange(len(pts)) % 1000
    else:  # an (N, 4) array: its fourth column is column_3
        arr = np.column_stack([pts, np.arange(len(pts)) % 7]).astype(np.float32)
    src = tmp_path / "in.npy"
    np.save(src, arr)
    cloud = read_points(src)
    ref = fastfeat.detect(cloud.xyz)
    want = tmp_path / "want.npy"
    write_points(want, cloud, ref.fields())

    def whole(*a, **k):
        raise AssertionError("read whole")

    monkeypatch.setattr(sources, "read_points", whole)
    monkeypatch.setattr(tiled_output, "read_points", whole)
    out = tmp_path / "out.npy"
    run = detect_tiled(src, output=out, tile_points=6_000, chunk=7_000)
    assert run.tiles >= 6 and run.features == ref.n_features
    got, exp = np.load(out), np.load(want)
    assert got.dtype == exp.dtype and np.array_equal(got, exp)
    assert out.read_bytes() == want.read_bytes()
    if layout == "structured":
        assert np.all(got["nx"] == 0.5) and np.allclose(got["feature_nx"], ref.normal[:, 0])
        assert got["is_feature"].dtype == bool and np.array_equal(got["is_feature"], ref.is_feature)
    assert not [p for p in os.listdir(tmp_path) if ".part" in p]


def test_tiled_las_output_refuses_nan_coordinates_before_the_work(tmp_path, monkeypatch):
    from fastfeat import tiles

    pts = _noisy_with_outliers(20_000, 9)
    pts[[3, 40]] = np.nan
    np.save(tmp_path / "in.npy", pts)

    def no_work(*a, **k):
        raise AssertionError("tiles grown")

    monkeypatch.setattr(tiles, "TileSet", no_work)
    with pytest.raises(InputError, match=r"out.laz: LAS/LAZ cannot store NaN .*\(2 such points in .*in.npy\)"):
        detect_tiled(tmp_path / "in.npy", output=tmp_path / "out.laz", tile_points=5_000, nonfinite="drop")
    assert sorted(os.listdir(tmp_path)) == ["in.npy"]


def test_tiled_output_refuses_fields_it_cannot_hold_before_the_work(tmp_path, monkeypatch):
    from fastfeat import tiles

    pts = _noisy_with_outliers(20_000, 9)
    arr = np.zeros(len(pts), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("classification", "i4"),
                                    ("wall temperature", "f4")])
    arr["x"], arr["y"], arr["z"] = pts.T
    arr["classification"][7] = 1_000
    np.save(tmp_path / "in.npy", arr)
    monkeypatch.setattr(tiles, "scan", lambda *a, **k: pytest.fail("scanned"))
    with pytest.raises(InputError, match=r"out.laz: field 'classification' .* point 7 has 1000"):
        detect_tiled(tmp_path / "in.npy", output=tmp_path / "out.laz", tile_points=5_000)
    with pytest.raises(InputError, match=r"out.ply: field name 'wall temperature' cannot be a PLY property"):
        detect_tiled(tmp_path / "in.npy", output=tmp_path / "out.ply", tile_points=5_000)
    assert sorted(os.listdir(tmp_path)) == ["in.npy"]


def test_npy_source_reads_rows_in_chunks_in_either_order(tmp_path):
    from fastfeat.sources import open_source

    arr = np.random.default_rng(5).random((1_003, 5)).astype(np.float32)
    for name, a in (("c.npy", arr), ("f.npy", np.asfortranarray(arr))):
        np.save(tmp_path / name, a)
        src = open_source(tmp_path / name)
        parts = list(src.chunks_with(100, ("column_4",)))
        assert [p[0] for p in parts] == list(range(0, 1_003, 100)), name
        np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), arr[:, :3].astype(np.float64))
        np.testing.assert_array_equal(np.concatenate([p[2]["column_4"] for p in parts]), arr[:, 4])


def test_npy_source_names_what_is_wrong(tmp_path):
    from fastfeat.sources import open_source

    np.save(tmp_path / "flat.npy", np.zeros((10, 2)))
    with pytest.raises(InputError, match=r"flat.npy: expected an \(N, 3\) array"):
        open_source(tmp_path / "flat.npy")
    np.save(tmp_path / "noz.npy", np.zeros(4, dtype=[("x", "f8"), ("y", "f8")]))
    with pytest.raises(InputError, match="noz.npy: structured array has no 'z' field"):
        open_source(tmp_path / "noz.npy")
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    with pytest.raises(InputError, match="junk.npy: cannot read as NPY file"):
        open_source(tmp_path / "junk.npy")


def test_nonfinite_points_raise_with_the_name_or_are_dropped():
    pts = _noisy_with_outliers(20_000, 7)
    pts[[5, 900]] = np.nan
    with pytest.raises(ValueError, match=r"NaN or infinite.*point 5\b"):
        detect_tiled(pts, tile_points=3_000)
    ref = fastfeat.detect(pts, nonfinite="drop")
    got = detect_tiled(pts, tile_points=3_000, nonfinite="drop").result
    assert_same(ref, got)
    assert got.k_stop[5] == -1 and np.isnan(got.filtered[900])


def test_bad_budget_and_output_are_named(tmp_path):
    with pytest.raises(ValueError, match="memory_limit"):
        parse_memory("lots")
    with pytest.raises(ValueError, match="memory_limit must exceed"):
        parse_memory("10MB")
    assert parse_memory("2GB") == 2 * 2 ** 30 and parse_memory("1.5 GiB") == int(1.5 * 2 ** 30)
    with pytest.raises(ValueError, match="tile_points"):
        detect_tiled(np.random.default_rng(0).random((500, 3)), tile_points=0)
    existing = tmp_path / "out.laz"
    existing.write_bytes(b"keep me")
    with pytest.raises(InputError, match="exists"):
        detect_tiled(np.random.default_rng(0).random((500, 3)), output=existing)
    assert existing.read_bytes() == b"keep me"


def test_plan_respects_tile_size_and_partitions_the_plane():
    pts = _noisy_with_outliers(40_000, 8)
    sc = scan(ArraySource(pts), 10_000)
    boxes = plan_tiles(sc, 5_000)
    owner = np.zeros(len(pts), int)
    for x0, x1, y0, y1 in boxes:
        owner += (pts[:, 0] >= x0) & (pts[:, 0] < x1) & (pts[:, 1] >= y0) & (pts[:, 1] < y1)
    assert np.all(owner == 1)  # every point in exactly one core box
    assert len(boxes) >= 8
    assert tile_points_for(parse_memory("2GB")) > 1_000_000


@pytest.mark.parametrize("tile_points", [7_000, 13_000, 21_000])
def test_plan_needs_about_points_over_tile_points_tiles(tile_points):
    # splits by the tiles each side needs, not at the median: 40k points at 7k a tile make 6-7
    # tiles, not 8
    pts = _noisy_with_outliers(40_000, 8)
    sc = scan(ArraySource(pts), 10_000)
    boxes = plan_tiles(sc, tile_points)
    sizes = [int(((pts[:, 0] >= x0) & (pts[:, 0] < x1) & (pts[:, 1] >= y0) & (pts[:, 1] < y1)).sum())
             for x0, x1, y0, y1 in boxes]
    assert sum(sizes) == len(pts) and max(sizes) <= tile_points
    assert len(boxes) <= -(-len(pts) // tile_points) + 1


def test_dask_local_cluster_array_and_file_equal_in_memory(tmp_path):
    distributed = pytest.importorskip("distributed")
    import fastfeat.distributed as fdist

    pts = _noisy_with_outliers(50_000, 9)
    ref = fastfeat.detect(pts, method="robust")
    src = tmp_path / "in.laz"
    _write_las(src, pts * 10, [0, 0, 0])
    cloud = read_points(src)
    ref_file = fastfeat.detect(cloud.xyz)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            distributed.Client(cl) as client:
        got = fdist.detect(client, pts, method="robust", tile_points=8_000)
        assert ref.denoise_neighbors >= 8
        assert_same(ref, got)
        # a scanner's range noise: read point by point, on the cluster too
        ranged = ds.sample_mesh(*ds.box_cylinder_mesh(), 30_000, seed=8, noise=0.3, noise_model="range").points
        ref_range = fastfeat.detect(ranged)
        got_range = fdist.detect(client, ranged, tile_points=6_000)
        assert ref_range.local_noise and got_range.local_noise
        assert_same(ref_range, got_range)
        run = fdist.detect(client, src, output=tmp_path / "out.laz", tile_points=8_000, scratch=tmp_path)
    assert run.tiles >= 4
    out = read_points(tmp_path / "out.laz")
    assert np.array_equal(out.fields["feature_distance_filtered"], ref_file.filtered)
    assert np.array_equal(out.fields["k_stop"], ref_file.k_stop)


def test_cli_tiles_under_a_budget_and_writes_the_same_fields(tmp_path):
    import json
    import subprocess
    import sys

    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 60_000, seed=8).points * 50
    src = tmp_path / "in.laz"
    _write_las(src, pts, [0, 0, 0])
    ref = fastfeat.detect(read_points(src).xyz)
    out, summ = tmp_path / "out.laz", tmp_path / "s.json"
    cmd = [sys.executable, "-m", "fastfeat", "detect", str(src), "-o", str(out), "--tile-points", "8000",
           "--summary", str(summ), "--quiet"]
    subprocess.run(cmd, check=True, capture_output=True)
    s = json.loads(summ.read_text())
    assert s["tiles"] >= 8 and s["features"] == ref.n_features
    assert np.array_equal(read_points(out).fields["feature_distance_filtered"], ref.filtered)
    bad = subprocess.run(cmd[:7] + ["--memory-limit", "lots", "--overwrite"], capture_output=True, text=True)
    assert bad.returncode == 2 and "memory_limit" in bad.stderr



def test_cli_runs_in_memory_exactly_while_the_in_memory_model_fits(tmp_path):
    # the in-memory-or-tiled decision follows in_memory_bytes (fastfeat.detect's peak), not the
    # tiles' per-loaded-point model, which is larger
    import argparse

    from fastfeat import tile_plan, tiles
    from fastfeat.cli import _use_tiles

    src = tmp_path / "in.laz"
    _write_las(src, np.random.default_rng(3).random((20_000, 3)) * 100, [0, 0, 0])
    need = tiles.in_memory_bytes(20_000)
    assert need < tile_plan.BASE_BYTES + tile_plan.BYTES_PER_POINT * 20_000

    def tiled(limit):
        return _use_tiles(argparse.Namespace(tile_points=None, input=str(src), memory_limit=str(limit)))

    assert not tiled(need) and tiled(need - 1)
    assert _use_tiles(argparse.Namespace(tile_points=5000, input=str(src), memory_limit=None))


@pytest.mark.parametrize("noise", [0.12, 0.3])
def test_range_noise_read_point_by_point_in_tiles_equals_in_memory(noise):
    # a scanner's range noise reads differently face to face: the denoising's crease test and the
    # plane estimate's tolerances follow each point's local noise, read from the denoising's planes
    # two hops of rows away, and tiles prove those rows exact as well
    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 40_000, seed=6, noise=noise, noise_model="range").points
    ref = fastfeat.detect(pts)
    assert ref.local_noise and ref.denoise_neighbors >= 8
    run = detect_tiled(pts, tile_points=5_000)
    assert run.tiles >= 6 and run.local_noise and run.result.local_noise
    assert_same(ref, run.result)


def test_correlated_noise_left_after_denoising_in_tiles_equals_in_memory():
    # waves of 5 spacings survive the denoising: the plane's tolerances follow the noise it left,
    # read on the denoised noise sample, which tiles read in a pass of their own
    from fastfeat import pipeline
    from fastfeat.estimates import sample_estimates
    v, f = ds.box_cylinder_mesh()
    pts = ds.sample_mesh(v, f, 40_000, seed=6, noise=0.4, noise_model="wavy", wavelength=5.0).points
    ref = fastfeat.detect(pts)
    assert ref.denoise_neighbors >= 8
    spts, _, rows, search = pipeline._prepare(pts, Parameters(), None, None)
    est = sample_estimates(spts, rows, Parameters())
    lifted = pipeline._denoised(spts, rows, search, Parameters(), est, pipeline.StageTimer())[2]
    assert lifted.plane.tau > 1.2 * est.plane.tau  # the lift is on
    run = detect_tiled(pts, tile_points=5_000)
    assert run.tiles >= 6 and run.rounds["noise_left"] >= 1
    assert_same(ref, run.result)
