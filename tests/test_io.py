"""Round trips for every format, with files written by each format's own library."""
import os
import subprocess
import sys

import numpy as np
import pytest

import fastfeat
from fastfeat.io import InputError, PointFile, read_points, write_points
from conftest import shared_file

laspy = pytest.importorskip("laspy")
plyfile = pytest.importorskip("plyfile")


@pytest.fixture(scope="module")
def cloud():
    from fastfeat import datasets

    v, f = datasets.cube_mesh(10.0)
    return datasets.sample_mesh(v, f, 3000, seed=5).points


def _fields(n):
    rng = np.random.default_rng(0)
    return {"feature_distance": rng.random(n), "is_feature": rng.random(n) < 0.3,
            "k_stop": rng.integers(8, 64, n).astype(np.int32), "nx": rng.random(n)}


def _check(path_in, path_out, n):
    src = read_points(path_in)
    new = _fields(n)
    write_points(path_out, src, new)
    back = read_points(path_out)
    np.testing.assert_allclose(back.xyz, src.xyz, rtol=0, atol=1e-9 * max(1, np.abs(src.xyz).max()))
    for k, v in src.fields.items():
        np.testing.assert_array_equal(back.fields[k], v, err_msg=k)
    np.testing.assert_array_equal(back.fields["is_feature"].astype(bool), new["is_feature"])
    np.testing.assert_array_equal(back.fields["k_stop"], new["k_stop"])
    np.testing.assert_allclose(back.fields["feature_distance"], new["feature_distance"])
    return src, back


@pytest.mark.parametrize("ext", [".las", ".laz"])
def test_las_utm_offset_roundtrip(tmp_path, cloud, ext):
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.offsets = [500000.0, 4000000.0, 100.0]
    header.scales = [0.001, 0.001, 0.001]
    las = laspy.LasData(header)
    xyz = cloud + header.offsets
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.intensity = np.arange(len(xyz)) % 65535
    las.classification = np.full(len(xyz), 6)
    path = tmp_path / f"in{ext}"
    las.write(path)
    src, back = _check(path, tmp_path / f"out{ext}", len(xyz))
    np.testing.assert_allclose(src.xyz, xyz, atol=6e-4)  # scaled integers -> float64
    assert laspy.read(tmp_path / f"out{ext}").header.offsets.tolist() == [500000.0, 4000000.0, 100.0]


def test_real_laz_keeps_crs_and_vlrs(tmp_path):
    path = shared_file("scans/1_4_w_evlr.laz")
    src = read_points(path)
    write_points(tmp_path / "o.laz", src, _fields(len(src)))
    a, b = laspy.read(path), laspy.read(tmp_path / "o.laz")
    ids = lambda vl: [(v.user_id, v.record_id) for v in vl]
    assert set(ids(a.header.vlrs)) <= set(ids(b.header.vlrs))  # CRS (WKT) and every other VLR kept
    wkt = [v.string for v in a.header.vlrs if type(v).__name__ == "WktCoordinateSystemVlr"]
    assert wkt and [v.string for v in b.header.vlrs if type(v).__name__ == "WktCoordinateSystemVlr"] == wkt
    assert len(b.evlrs or []) == len(a.evlrs or [])


@pytest.mark.parametrize("text", [False, True])
def test_ply_extra_properties_and_faces(tmp_path, cloud, text):
    n = len(cloud)
    v = np.empty(n, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("quality", "f8")])
    v["x"], v["y"], v["z"] = cloud.T.astype(np.float32)
    v["red"] = np.arange(n) % 255
    v["quality"] = np.linspace(0, 1, n)
    faces = np.empty(2, dtype=[("vertex_indices", "i4", (3,))])
    faces["vertex_indices"] = [[0, 1, 2], [2, 3, 4]]
    ply = plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(faces, "face")],
                          text=text)
    ply.write(tmp_path / "in.ply")
    _check(tmp_path / "in.ply", tmp_path / "out.ply", n)
    out = plyfile.PlyData.read(tmp_path / "out.ply")
    assert out.text == text
    np.testing.assert_array_equal(np.stack(out["face"]["vertex_indices"]), [[0, 1, 2], [2, 3, 4]])


@pytest.mark.parametrize("name, delim, header", [("a.xyz", " ", False), ("b.csv", ",", True), ("c.txt", " ", True)])
def test_text_roundtrip(tmp_path, cloud, name, delim, header):
    data = np.column_stack([cloud, np.arange(len(cloud))])
    np.savetxt(tmp_path / name, data, delimiter=delim, header=delim.join("x y z intensity".split()) if header else "",
               comments="")
    src, back = _check(tmp_path / name, tmp_path / ("out_" + name), len(cloud))
    assert ("intensity" if header else "column_3") in back.fields


@pytest.mark.parametrize("name", ["a.npy", "a.npz"])
def test_numpy_roundtrip(tmp_path, cloud, name):
    if name.endswith(".npy"):
        np.save(tmp_path / name, cloud)
    else:
        np.savez(tmp_path / name, points=cloud)
    _check(tmp_path / name, tmp_path / ("out_" + name), len(cloud))


def test_numpy_fields_named_like_part_of_xyz_are_kept(tmp_path):
    from fastfeat.sources import open_source

    arr = np.zeros(5, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("xy", "f4")])
    arr["xy"] = 3
    np.save(tmp_path / "a.npy", arr)
    np.savez(tmp_path / "b.npz", x=np.zeros(5), y=np.zeros(5), z=np.zeros(5), yz=np.ones(5))
    assert np.all(read_points(tmp_path / "a.npy").fields["xy"] == 3)
    assert open_source(tmp_path / "a.npy").field_names == ("xy",)  # the memory-mapped source too
    assert np.all(read_points(tmp_path / "b.npz").fields["yz"] == 1)


@pytest.mark.parametrize("extent, scale", [(1e-3, 1e-9), (1.0, 1e-6), (100.0, 1e-4), (1e5, 1e-4), (1e6, 1e-3)])
def test_new_las_header_keeps_a_millionth_of_any_extent(tmp_path, extent, scale):
    # a fixed 1e-4 scale rounded a millimetre-wide cloud to a lattice of 10 steps and overflowed
    # the 32-bit coordinates of one 1,000 km wide
    pts = np.random.default_rng(2).random((500, 3)) * extent + 5 * extent
    write_points(tmp_path / "a.laz", PointFile.from_xyz(pts), {})
    back = read_points(tmp_path / "a.laz")
    assert np.abs(back.xyz - pts).max() <= 1e-6 * extent
    np.testing.assert_allclose(back.source.header.scales, scale, rtol=1e-12)


@pytest.mark.parametrize("ext", [".laz", ".ply"])
def test_las_or_ply_from_another_format_keeps_its_fields(tmp_path, ext):
    arr = np.zeros(50, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("intensity", "u2"), ("temperature", "f4"),
                              ("flag", "?"), ("is_feature", "u1")])
    arr["x"], arr["intensity"], arr["temperature"], arr["flag"], arr["is_feature"] = np.arange(50), 7, 1.5, True, 9
    np.save(tmp_path / "a.npy", arr)
    write_points(tmp_path / f"o{ext}", read_points(tmp_path / "a.npy"), {"is_feature": np.zeros(50, bool)})
    back = read_points(tmp_path / f"o{ext}").fields
    assert back["intensity"].dtype == np.uint16 and np.all(back["intensity"] == 7)  # LAS: its own dimension
    assert back["temperature"].dtype == np.float32 and np.all(back["temperature"] == 1.5)
    assert np.all(back["flag"] == 1) and np.all(back["is_feature"] == 0)  # ours replace the old
    text = np.array(["a"] * 50)
    kind = "LAS/LAZ" if ext == ".laz" else "PLY"
    with pytest.raises(InputError, match=rf"o2{ext}: field 'label' \(<U1, shape \(50,\)\) has no {kind} type"):
        write_points(tmp_path / f"o2{ext}", PointFile(np.zeros((50, 3)), {"label": text}, None), {})


FORMATS = [".las", ".laz", ".ply", ".xyz", ".csv", ".npy", ".npz"]


@pytest.mark.parametrize("src_ext", FORMATS)
def test_every_format_converts_to_every_other(tmp_path, src_ext):
    # a file read from one format and written to another was handed the first format's original
    # (a laspy LasData given to the PLY writer): LAS -> PLY and PLY -> LAS failed, .csv got spaces
    rng = np.random.default_rng(5)
    arr = np.zeros(40, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("intensity", "u2")])
    arr["x"], arr["y"], arr["z"] = (rng.random((3, 40)) * 10).round(3)
    arr["intensity"] = rng.integers(0, 60_000, 40)
    np.save(tmp_path / "seed.npy", arr)
    write_points(tmp_path / f"src{src_ext}", read_points(tmp_path / "seed.npy"), {})
    src = read_points(tmp_path / f"src{src_ext}")
    for ext in FORMATS:
        if ext == src_ext:
            continue
        out = tmp_path / f"out{ext}"
        write_points(out, src, {"h": np.arange(40.0)})
        back = read_points(out)
        np.testing.assert_allclose(back.xyz, np.column_stack([arr["x"], arr["y"], arr["z"]]), atol=1e-6,
                                   err_msg=f"{src_ext} -> {ext}")
        assert np.all(back.fields["intensity"] == arr["intensity"]), f"{src_ext} -> {ext}"
        assert np.all(back.fields["h"] == np.arange(40.0)), f"{src_ext} -> {ext}"


@pytest.mark.parametrize("name, values, message", [
    ("classification", np.full(20, 300), r"'classification' is LAS/LAZ's own 8-bit dimension, which holds whole "
                                         r"numbers 0\.\.255; point 0 has 300"),
    ("return_number", np.r_[np.ones(19), 2.5], r"'return_number' is LAS/LAZ's own 4-bit .* point 19 has 2\.5"),
    ("X", np.zeros(20), r"'X' would overwrite LAS/LAZ's integer coordinates"),
    ("a_field_name_well_over_32_bytes_long", np.zeros(20), r"name '\w+' is longer than LAS/LAZ's 32 bytes"),
])
def test_new_las_refuses_fields_it_would_wrap_or_clobber(tmp_path, name, values, message):
    # a field named like a LAS dimension is stored in it: 300 in 'classification' wrapped to 44
    cloud = PointFile(np.random.default_rng(0).random((20, 3)), {name: values}, None)
    with pytest.raises(InputError, match=rf"a\.laz: field {message}"):
        write_points(tmp_path / "a.laz", cloud, {})
    assert not os.listdir(tmp_path)
    ok = PointFile(cloud.xyz, {"classification": np.arange(20.0), "user_data": np.full(20, 255, np.int64)}, None)
    write_points(tmp_path / "b.laz", ok, {})  # whole numbers in range are stored, floats or not
    back = read_points(tmp_path / "b.laz").fields
    assert np.all(back["classification"] == np.arange(20)) and np.all(back["user_data"] == 255)


def test_new_ply_or_text_refuses_names_its_header_cannot_hold(tmp_path):
    cloud = PointFile(np.zeros((5, 3)), {"surface temperature": np.ones(5)}, None)
    with pytest.raises(InputError, match=r"a\.ply: field name 'surface temperature' cannot be a PLY property"):
        write_points(tmp_path / "a.ply", cloud, {})
    for name in ("a.xyz", "a.csv"):  # read back, the header would not match the columns: names lost
        with pytest.raises(InputError, match=rf"{name}: field name 'surface temperature' cannot head a text"):
            write_points(tmp_path / name, cloud, {})
    with pytest.raises(InputError, match=r"a\.csv: field name 'a,b' cannot head"):
        write_points(tmp_path / "a.csv", PointFile(np.zeros((5, 3)), {"a,b": np.ones(5)}, None), {})
    assert not os.listdir(tmp_path)


def test_las_refuses_nan_coordinates_before_any_work(tmp_path):
    pts = np.random.default_rng(3).random((2_000, 3))
    pts[11] = np.nan
    with pytest.raises(InputError, match=r"a.las: LAS/LAZ cannot store NaN .* the first is point 11"):
        write_points(tmp_path / "a.las", PointFile.from_xyz(pts), {})
    assert not os.listdir(tmp_path)
    np.save(tmp_path / "in.npy", pts)
    p = subprocess.run([sys.executable, "-m", "fastfeat", "detect", str(tmp_path / "in.npy"), "-o",
                        str(tmp_path / "out.laz"), "--nonfinite", "drop"], capture_output=True, text=True)
    assert p.returncode == 2 and "cannot store NaN" in p.stderr and "grow" not in p.stderr, p.stderr
    assert sorted(os.listdir(tmp_path)) == ["in.npy"]


def test_refuses_existing_output_and_the_input(tmp_path, cloud):
    np.save(tmp_path / "a.npy", cloud)
    src = read_points(tmp_path / "a.npy")
    with pytest.raises(InputError, match="input file"):
        write_points(tmp_path / "a.npy", src, {}, overwrite=True)
    (tmp_path / "b.npy").write_bytes(b"keep")
    with pytest.raises(InputError, match="exists"):
        write_points(tmp_path / "b.npy", src, {})
    assert (tmp_path / "b.npy").read_bytes() == b"keep"


@pytest.mark.parametrize("ext", [".las", ".ply", ".npy", ".xyz"])
def test_outputs_get_a_new_files_permissions_or_keep_the_replaced_ones(tmp_path, cloud, ext, monkeypatch):
    # written to a private (0600) temporary file and renamed: not left unreadable to the group
    import fastfeat.io.base as base

    assert base._UMASK == base._read_umask() == os.umask(base._UMASK)  # os.umask sets it back
    monkeypatch.setattr(base, "_UMASK", 0o027)
    out = tmp_path / f"new{ext}"
    write_points(out, PointFile.from_xyz(cloud), {})
    assert os.stat(out).st_mode & 0o777 == 0o640
    os.chmod(out, 0o604)
    write_points(out, PointFile.from_xyz(cloud), {"f": np.ones(len(cloud))}, overwrite=True)
    assert os.stat(out).st_mode & 0o777 == 0o604


def test_failed_write_leaves_nothing(tmp_path, cloud, monkeypatch):
    from fastfeat.io import npy

    def boom(tmp, c, f, metadata):
        with open(tmp, "wb") as fh:
            fh.write(b"partial")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(npy, "write", boom)
    (tmp_path / "out.npy").write_bytes(b"old")
    with pytest.raises(OSError):
        write_points(tmp_path / "out.npy", PointFile.from_xyz(cloud), {}, overwrite=True)
    assert os.listdir(tmp_path) == ["out.npy"] and (tmp_path / "out.npy").read_bytes() == b"old"


@pytest.mark.parametrize("name, content", [("t.las", b"LASF" + b"\0" * 50),
                                           ("t.ply", b"ply\nformat ascii 1.0\nelement vertex 5\n"),
                                           ("t.xyz", b"1 2\n3 4\n"), ("t.laz", b"garbage"), ("t.foo", b"1 2 3")])
def test_corrupt_or_unknown_files_raise_input_error(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(InputError, match=name):
        read_points(tmp_path / name)


def test_real_scans_read(tmp_path):
    for name in ["simple.las", "simple.laz", "extrabytes.las", "point-color.las.laz"]:
        pf = read_points(shared_file(f"scans/{name}"))
        assert len(pf) > 1000 and np.isfinite(pf.xyz).all()
    res = fastfeat.detect(pf.xyz, k_max=32)
    assert 0 < res.n_features < len(pf)


def test_existing_normals_are_kept(tmp_path, cloud):
    n = len(cloud)
    v = np.empty(n, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4")])
    v["x"], v["y"], v["z"] = cloud.T
    v["nx"], v["ny"], v["nz"] = 0.0, 0.0, 1.0
    plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")]).write(tmp_path / "n.ply")
    src = read_points(tmp_path / "n.ply")
    res = fastfeat.detect(src.xyz, k_max=16)
    write_points(tmp_path / "o.ply", src, res.fields())
    back = read_points(tmp_path / "o.ply")
    np.testing.assert_array_equal(back.fields["nz"], 1.0)
    np.testing.assert_allclose(back.fields["feature_nz"], res.normal[:, 2], rtol=1e-6)


@pytest.mark.parametrize("name", ["o.las", "o.laz", "o.ply", "t.ply"])
def test_detection_metadata_round_trip_and_replaced(tmp_path, cloud, name):
    from fastfeat.io.metadata import read_metadata, result_metadata

    res = fastfeat.detect(cloud)
    src = PointFile.from_xyz(cloud)
    if name == "t.ply":  # ascii PLY from plyfile, with a comment of its own
        v = np.empty(len(cloud), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])
        for i, c in enumerate("xyz"):
            v[c] = cloud[:, i]
        plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")], text=True,
                        comments=["scanned by hand"]).write(tmp_path / "in.ply")
        src = read_points(tmp_path / "in.ply")
        assert read_metadata(tmp_path / "in.ply") is None
    meta = result_metadata(res)
    write_points(tmp_path / name, src, res.fields(), metadata=meta)
    got = read_metadata(tmp_path / name)
    assert got == meta and got["spacing"] == res.spacing and got["threshold"] == res.threshold
    # detecting again on a detect output replaces the record, never adds a second one
    again = read_points(tmp_path / name)
    write_points(tmp_path / ("2" + name), again, res.fields(), metadata={**meta, "spacing": 2.0})
    assert read_metadata(tmp_path / ("2" + name))["spacing"] == 2.0
    if name.endswith(".ply"):
        comments = plyfile.PlyData.read(tmp_path / ("2" + name)).comments
        assert sum(c.startswith("fastfeat ") for c in comments) == 1
        assert ("scanned by hand" in comments) == (name == "t.ply")
    else:
        vlrs = laspy.read(tmp_path / ("2" + name)).header.vlrs
        assert sum(v.user_id == "fastfeat" for v in vlrs) == 1
    # without metadata nothing is written
    write_points(tmp_path / ("3" + name), src, res.fields())
    assert read_metadata(tmp_path / ("3" + name)) is None


def test_metadata_absent_or_unreadable_is_none(tmp_path, cloud):
    from fastfeat.io.metadata import read_metadata

    write_points(tmp_path / "o.npy", PointFile.from_xyz(cloud), {}, metadata={"spacing": 1.0})
    assert read_metadata(tmp_path / "o.npy") is None  # no header to hold it
    assert read_metadata(shared_file("scans/simple.las")) is None
    las = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    las.x, las.y, las.z = cloud[:, 0], cloud[:, 1], cloud[:, 2]
    las.header.vlrs = [laspy.VLR(user_id="fastfeat", record_id=1, record_data=b"{not json")]
    las.write(tmp_path / "bad.las")
    assert read_metadata(tmp_path / "bad.las") is None
