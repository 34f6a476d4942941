"""open_boundaries: the edge of the sampled surface (a mesh's hole or open rim) as a feature."""
import numpy as np
import pytest

import fastfeat
import fastfeat.datasets as ds
from fastfeat.metrics import mask_scores
from fastfeat.tiles import detect_tiled


def _open_box():
    """The unit cube without its top: four open edges (the rim) besides eight creases."""
    v, f = ds.cube_mesh()
    return v, f[ds.face_normals(v, f)[0][:, 2] < 0.5]


@pytest.fixture(scope="module")
def open_box():
    return ds.sample_mesh(*_open_box(), 30_000, seed=3, noise=0.2)


def _rim(s):
    z = s.points[:, 2]
    return (s.edge_distance <= 2.0 * s.spacing) & (z > z.max() - 2.0 * s.spacing)


def test_an_open_rim_is_found_only_when_asked(open_box):
    s = open_box
    truth, rim = s.edge_distance <= 2.0 * s.spacing, _rim(open_box)
    off, on = fastfeat.detect(s.points), fastfeat.detect(s.points, open_boundaries=True)
    assert off.is_feature[rim].mean() < 0.2  # no neighbour leaves a plane at a rim
    assert on.is_feature[rim].mean() > 0.95
    # the creases are found as before, and nothing far from every edge is flagged
    crease = truth & ~rim
    assert abs(on.is_feature[crease].mean() - off.is_feature[crease].mean()) < 0.01
    assert not on.is_feature[s.edge_distance > 4.0 * s.spacing].any()
    f_off, f_on = (mask_scores(r.is_feature, truth)["f1"] for r in (off, on))
    assert f_on > f_off + 0.05 and f_on > 0.9
    # the distance function reads the distance to the rim (where the k_max radius did)
    err_on, err_off = (np.median(np.abs(r.distance[rim] - s.edge_distance[rim])) / s.spacing for r in (on, off))
    assert err_on < 0.5 < 2.0 < err_off


def test_a_closed_surface_reads_the_same(open_box):
    s = ds.sample_mesh(*ds.cube_mesh(), 30_000, seed=3, noise=0.2)
    off, on = fastfeat.detect(s.points), fastfeat.detect(s.points, open_boundaries=True)
    assert np.mean(off.is_feature != on.is_feature) < 0.002
    assert on.threshold == off.threshold and on.spacing == off.spacing


def test_open_boundaries_in_tiles_equal_in_memory(open_box):
    from test_tiles import assert_same

    ref = fastfeat.detect(open_box.points, open_boundaries=True)
    run = detect_tiled(open_box.points, tile_points=5_000, open_boundaries=True)
    assert run.tiles >= 4
    assert_same(ref, run.result)


def test_open_boundaries_do_not_depend_on_order_or_threads(open_box):
    pts = open_box.points
    perm = np.random.default_rng(0).permutation(len(pts))
    a = fastfeat.detect(pts, open_boundaries=True, threads=1)
    b = fastfeat.detect(pts[perm], open_boundaries=True, threads=2)
    np.testing.assert_array_equal(a.is_feature[perm], b.is_feature)
    np.testing.assert_array_equal(a.distance[perm], b.distance)


@pytest.mark.parametrize("kw, err, msg", [
    (dict(method="paper"), ValueError, "open_boundaries=True needs the 'plane' distance estimate"),
    (dict(distance_estimate="radius"), ValueError, "distance_estimate='radius'"),
])
def test_open_boundaries_need_the_plane_estimate(kw, err, msg):
    with pytest.raises(err, match=msg):
        fastfeat.Parameters(open_boundaries=True, **kw)
    fastfeat.Parameters(open_boundaries=True, distance_estimate="plane", method="paper")  # asked for: fine


def test_open_boundaries_must_be_a_bool():
    with pytest.raises(TypeError, match="open_boundaries must be a bool"):
        fastfeat.Parameters(open_boundaries=1)


def test_strays_off_the_surface_read_no_edge_of_it():
    # an outlier has its neighbours to one side as a rim point does; only a point its tangent plane
    # passes within the tolerance of reads the edge (without that test 43 of these 461 strays were
    # flagged, with it 20; 3 without open_boundaries)
    s = ds.sample_mesh(*ds.cube_mesh(), 30_000, seed=3, outliers=0.02, noise=0.2)
    stray = fastfeat.neighbors(s.points, 1)[1][:, 0] > 3.0 * s.spacing
    on = fastfeat.detect(s.points, open_boundaries=True)
    assert stray.sum() > 300 and on.is_feature[stray].mean() < 0.06
