"""Feature lines: kernels against naive references, accuracy on generated and real models,
order and thread independence, output files, bad input."""
import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

import fastfeat
import naive
from conftest import shared_file
from fastfeat import datasets
from fastfeat.kernels.lines import line_projection, prune_spurs, spanning_forest, trace_polylines
from fastfeat.lines import FeatureLines, feature_lines, write_lines
from fastfeat.metrics import line_scores


def _truth(v, f):
    e = datasets.sharp_edges(v, f)
    return v[e[:, 0]], v[e[:, 1]]


@pytest.fixture(scope="module")
def cube():
    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 20_000, seed=1)
    res = fastfeat.detect(s.points)
    return s, res, _truth(v, f)


def test_line_projection_matches_naive():
    rng = np.random.default_rng(0)
    t = rng.random(300) * 10
    band = np.column_stack([t, 0.3 * rng.standard_normal(300), 0.3 * rng.standard_normal(300)])
    idx, d2 = naive.knn(band, 24)
    out = np.empty_like(band)
    line_projection(band, idx, np.sqrt(d2), 1.5, out)
    np.testing.assert_allclose(out, naive.line_projection(band, 1.5), rtol=1e-9, atol=1e-9)
    # a band around the x axis collapses towards it
    assert np.abs(out[:, 1:]).mean() < 0.5 * np.abs(band[:, 1:]).mean()


def test_line_projection_without_neighbours_in_reach_keeps_the_point():
    pts = np.array([[0.0, 0, 0], [5, 0, 0], [10, 0, 0]])
    idx, d2 = naive.knn(pts, 2)
    out = np.empty_like(pts)
    line_projection(pts, idx, np.sqrt(d2), 1.0, out)
    np.testing.assert_array_equal(out, pts)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 12), st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11),
                                              st.floats(0.01, 10, allow_nan=False)), max_size=40))
def test_spanning_forest_is_minimal(n, edges):
    edges = [(a % n, b % n, w) for a, b, w in edges if a % n != b % n]
    edges.sort(key=lambda e: e[2])
    u = np.array([e[0] for e in edges], np.int64)
    v = np.array([e[1] for e in edges], np.int64)
    w = np.array([e[2] for e in edges])
    keep = np.zeros(u.size, np.bool_)
    spanning_forest(n, u, v, keep)
    assert w[keep].sum() == pytest.approx(naive.spanning_forest_weight(n, u, v, w))
    # a forest: no cycle, as many edges as nodes less components
    comps = len({min(c) for c in _components(n, u[keep], v[keep])})
    assert keep.sum() == n - comps


def _components(n, u, v):
    adj = {i: {i} for i in range(n)}
    for a, b in zip(u, v):
        merged = adj[a] | adj[b]
        for x in merged:
            adj[x] = merged
    return [frozenset(s) for s in adj.values()]


def test_spurs_are_pruned_and_polylines_traced():
    # a path 0-1-2-3-4-5 with a short twig 2-6 and a long branch 3-7-8-9
    u = np.array([0, 1, 2, 3, 4, 2, 3, 7, 8])
    v = np.array([1, 2, 3, 4, 5, 6, 7, 8, 9])
    length = np.array([1.0, 1, 1, 1, 1, 0.5, 1, 1, 1])
    alive = np.ones(u.size, np.bool_)
    prune_spurs(10, u, v, length, 2.0, alive)
    assert not alive[5] and alive[[0, 1, 2, 3, 4, 6, 7, 8]].all()  # the twig, only
    nodes, offsets = trace_polylines(10, u, v, alive)
    lines = sorted(tuple(nodes[offsets[i]:offsets[i + 1]]) for i in range(offsets.size - 1))
    # cut at the junction 3 (degree 3): 0..3, 3..5, 3..9
    assert lines == [(0, 1, 2, 3), (3, 4, 5), (3, 7, 8, 9)]
    # a lone path is one polyline, never pruned however short
    alive = np.ones(2, np.bool_)
    prune_spurs(3, np.array([0, 1]), np.array([1, 2]), np.array([0.1, 0.1]), 5.0, alive)
    assert alive.all()


def _with(fn, **consts):
    from fastfeat import lines as lines_mod

    old = {k: getattr(lines_mod, k) for k in consts}
    try:
        for k, v in consts.items():
            setattr(lines_mod, k, v)
        return fn()
    finally:
        for k, v in old.items():
            setattr(lines_mod, k, v)


def test_lines_bending_through_a_corner_are_cut_there_and_circles_are_not(cube):
    s, res, _ = cube
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    corners = corners * (s.points.max(axis=0) - s.points.min(axis=0)) + s.points.min(axis=0)

    def reached(lines):
        gap = np.linalg.norm(lines.vertices[None] - corners[:, None], axis=2).min(axis=1) / s.spacing
        return np.count_nonzero(gap <= 1.5)

    plain = _with(lambda: feature_lines(s.points, res.is_feature, res.spacing), BEND_ANGLE=180.0)  # no bends
    assert reached(plain) <= 7  # a polyline that bends through a corner rounds it off
    assert reached(feature_lines(s.points, res.is_feature, res.spacing)) == 8
    # a lathe part's sharp edges are circles, at 2,000 points about 12 spacings in radius: they turn
    # by over 60 degrees across the windows, but within each window too, so no bend is cut
    v, f = datasets.generated_mesh("lathe", seed=0)
    smp = datasets.sample_mesh(v, f, 2_000, seed=2)
    r = fastfeat.detect(smp.points)

    def lines(**consts):
        return _with(lambda: feature_lines(smp.points, r.is_feature, r.spacing), **consts)

    got, ref = lines(), lines(BEND_ANGLE=180.0)
    assert len(got.polylines) == len(ref.polylines) and np.array_equal(got.vertices, ref.vertices)
    assert len(lines(BEND_LEG_TURN=180.0).polylines) > len(ref.polylines)  # cut, were arcs straight


def test_cube_lines_follow_its_edges(cube):
    s, res, (ta, tb) = cube
    lines = feature_lines(s.points, res.is_feature, res.spacing)
    sc = line_scores(lines.vertices, lines.edges, ta, tb, s.spacing)
    assert sc["precision"] >= 0.95 and sc["recall"] >= 0.95, sc
    assert 8 <= len(lines.polylines) <= 30
    # the lines reach the corners where three of them meet, also where one polyline bends through
    # a corner (cut there, its two ends meet like the rest; about 2 spacings short before)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    corners = corners * (s.points.max(axis=0) - s.points.min(axis=0)) + s.points.min(axis=0)
    gap = np.linalg.norm(lines.vertices[None] - corners[:, None], axis=2).min(axis=1) / s.spacing
    assert np.count_nonzero(gap <= 1.5) == 8, gap
    assert sc["length"] == pytest.approx(lines.length)
    # the feature points themselves, unprojected and unthinned, score far worse as "lines"
    assert lines.vertices.shape[0] < 0.5 * res.n_features


def test_line_ends_meet_at_the_corner_they_stop_short_of():
    from fastfeat.lines import _snap_corners
    # two straight lines along x and y, ending 2 units short of the corner at the origin
    a = np.array([[x, 0.0, 0.0] for x in np.arange(2.0, 15.0)])
    b = np.array([[0.0, y, 0.0] for y in np.arange(2.0, 15.0)])
    nodes = np.vstack([a, b])
    lines = [np.arange(13), np.arange(13, 26)[::-1]]  # the second one ends at its corner side
    out_nodes, out_lines = _snap_corners(nodes, lines, 6.0, 1.5)
    corner = out_nodes[out_lines[0][0]]
    np.testing.assert_allclose(corner, [0, 0, 0], atol=1e-12)
    assert out_lines[1][-1] == out_lines[0][0]  # both end at the new corner vertex
    # parallel lines side by side have no corner between them
    c = b + [1.0, 0, 0]
    _, kept = _snap_corners(np.vstack([b, c]), [np.arange(13), np.arange(13, 26)], 6.0, 1.5)
    assert [len(p) for p in kept] == [13, 13]


def test_a_short_line_joined_at_both_ends():
    from fastfeat.lines import _snap_corners
    # a short line along x between two corners, each with a line along y that stops 2 short
    s_line = np.array([[x, 0.0, 0.0] for x in np.arange(2.0, 11.0)])  # 9 vertices, x = 2 .. 10
    p_line = np.array([[0.0, y, 0.0] for y in np.arange(2.0, 15.0)])
    q_line = np.array([[12.0, y, 0.0] for y in np.arange(2.0, 15.0)])
    nodes = np.vstack([s_line, p_line, q_line])
    lines = [np.arange(9), np.arange(9, 22), np.arange(22, 35)]
    out_nodes, out_lines = _snap_corners(nodes, lines, 6.0, 1.5)
    np.testing.assert_allclose(out_nodes[out_lines[0][0]], [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(out_nodes[out_lines[0][-1]], [12, 0, 0], atol=1e-9)
    assert out_lines[1][0] == out_lines[0][0] and out_lines[2][0] == out_lines[0][-1]


def test_lines_on_noisy_fandisk():
    v, f = datasets.load_mesh(shared_file("fandisk.off"))
    s = datasets.sample_mesh(v, f, 50_000, seed=3, noise=0.2)
    res = fastfeat.detect(s.points)
    lines = feature_lines(s.points, res.is_feature, res.spacing)
    sc = line_scores(lines.vertices, lines.edges, *_truth(v, f), s.spacing)
    assert sc["f1"] >= 0.85, sc


def test_lines_on_iid_samples_follow_the_sampling_not_the_mean_spacing():
    # an i.i.d. sample's mean spacing is 0.65 of an even one's of the same density, and its band of
    # feature points has holes: in mean spacings the lines fell apart (F1 0.46 here at 1 even-sample
    # spacing, 52 pieces); counted in the feature points' own unevenness they hold together (0.90, 19)
    from fastfeat.lines import unevenness

    v, f = datasets.box_cylinder_mesh()
    even = datasets.sample_mesh(v, f, 40_000, seed=2)
    iid = datasets.sample_mesh(v, f, 40_000, seed=2, sampling="uniform")
    res_even, res_iid = fastfeat.detect(even.points), fastfeat.detect(iid.points)
    u_even = unevenness(even.points[res_even.is_feature], res_even.spacing)
    u_iid = unevenness(iid.points[res_iid.is_feature], res_iid.spacing)
    assert 1.0 <= u_even < 1.1 and 1.35 < u_iid < 1.75, (u_even, u_iid)
    lines = feature_lines(iid.points, res_iid.is_feature, res_iid.spacing)
    sc = line_scores(lines.vertices, lines.edges, *_truth(v, f), even.spacing)
    assert sc["f1"] >= 0.85 and len(lines.polylines) <= 40, (sc, len(lines.polylines))


def _segments(lines):
    e = lines.edges
    a, b = lines.vertices[e[:, 0]], lines.vertices[e[:, 1]]
    pairs = [tuple(sorted((tuple(x), tuple(y)))) for x, y in zip(a, b)]
    return sorted(pairs)


def test_lines_do_not_depend_on_point_order_or_threads(cube):
    s, res, _ = cube
    base = feature_lines(s.points, res.is_feature, res.spacing)
    perm = np.random.default_rng(5).permutation(len(s.points))
    shuffled = feature_lines(s.points[perm], res.is_feature[perm], res.spacing)
    assert _segments(base) == _segments(shuffled)
    single = feature_lines(s.points, res.is_feature, res.spacing, threads=1)
    assert _segments(base) == _segments(single)


def test_no_features_no_lines(cube):
    s, res, _ = cube
    for mask in (np.zeros(len(s.points), bool), np.eye(1, len(s.points), 0, dtype=bool)[0]):
        lines = feature_lines(s.points, mask, res.spacing)
        assert lines.vertices.shape == (0, 3) and lines.polylines == [] and lines.edges.shape == (0, 2)


@pytest.mark.parametrize("kw, match", [
    (dict(features=np.zeros(5, bool)), "features must be a boolean array of shape"),
    (dict(features=np.zeros(20_000)), "features must be a boolean array"),
    (dict(spacing=0.0), "spacing must be > 0"),
    (dict(spacing=float("nan")), "spacing must be finite"),
    (dict(step=-1.0), "step must be > 0"),
    (dict(radius="2"), "radius must be a real number"),
    (dict(iterations=-1), "iterations must be an integer >= 0"),
])
def test_bad_input_names_the_parameter(cube, kw, match):
    s, res, _ = cube
    args = dict(features=res.is_feature, spacing=res.spacing)
    args.update(kw)
    with pytest.raises((TypeError, ValueError), match=match):
        feature_lines(s.points, args.pop("features"), args.pop("spacing"), **args)


def test_write_lines_obj_and_ply(tmp_path, cube):
    plyfile = pytest.importorskip("plyfile")
    s, res, _ = cube
    lines = feature_lines(s.points, res.is_feature, res.spacing)
    write_lines(tmp_path / "l.ply", lines)
    ply = plyfile.PlyData.read(str(tmp_path / "l.ply"))
    xyz = np.column_stack([ply["vertex"][c] for c in "xyz"])
    np.testing.assert_array_equal(xyz, lines.vertices)
    np.testing.assert_array_equal(np.column_stack([ply["edge"]["vertex1"], ply["edge"]["vertex2"]]), lines.edges)
    write_lines(tmp_path / "l.obj", lines)
    text = (tmp_path / "l.obj").read_text().splitlines()
    v = np.array([[float(x) for x in t.split()[1:]] for t in text if t.startswith("v ")])
    ls = [[int(x) - 1 for x in t.split()[1:]] for t in text if t.startswith("l ")]
    np.testing.assert_array_equal(v, lines.vertices)
    assert [list(p) for p in lines.polylines] == ls
    # an existing file is kept unless asked; a wrong extension is refused; no temporary left
    from fastfeat.io import InputError
    before = (tmp_path / "l.obj").read_bytes()
    with pytest.raises(InputError, match="exists"):
        write_lines(tmp_path / "l.obj", FeatureLines(np.zeros((0, 3)), []))
    assert (tmp_path / "l.obj").read_bytes() == before
    with pytest.raises(InputError, match=r"\.obj or \.ply"):
        write_lines(tmp_path / "l.las", lines)
    write_lines(tmp_path / "l.obj", FeatureLines(np.zeros((0, 3)), []), overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["l.obj", "l.ply"]


def test_line_scores():
    ta, tb = np.array([[0.0, 0, 0]]), np.array([[10.0, 0, 0]])
    # half the truth, found exactly (and 0.5 more within r of its end); a stray segment far off
    v = np.array([[0.0, 0, 0], [5, 0, 0], [0, 5, 0], [5, 5, 0]])
    sc = line_scores(v, np.array([[0, 1], [2, 3]]), ta, tb, 0.5)
    assert sc["precision"] == pytest.approx(0.5) and sc["recall"] == pytest.approx(0.55, abs=0.013)
    assert line_scores(v[:0], np.zeros((0, 2), int), ta, tb, 0.5)["f1"] == 0.0
    with pytest.raises(ValueError, match="r must be"):
        line_scores(v, np.array([[0, 1]]), ta, tb, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 6), st.floats(0.0, 0.5))
@example(523, 2, 0.44879015024861224)  # a 7-vertex stub whose two joined ends dropped all of it
def test_feature_lines_never_break_on_random_bands(seed, n_lines, jitter):
    """Random bands of points along random segments (crossing, touching, short), with jitter:
    whatever the shape, the result is well formed."""
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(n_lines):
        a, b = rng.random(3) * 30, rng.random(3) * 30
        t = rng.random(int(rng.integers(5, 200)))[:, None]
        parts.append(a + t * (b - a) + rng.normal(size=(t.size, 3)) * jitter)
    pts = np.vstack(parts)
    mask = rng.random(len(pts)) < 0.9
    lines = feature_lines(pts, mask, 0.5)
    assert lines.vertices.ndim == 2 and lines.vertices.shape[1] == 3 and np.isfinite(lines.vertices).all()
    for p in lines.polylines:
        assert p.dtype == np.int64 and len(p) >= 2 and p.min() >= 0 and p.max() < len(lines.vertices)
    used = np.unique(np.concatenate(lines.polylines)) if lines.polylines else np.zeros(0, int)
    assert used.size == len(lines.vertices)  # every vertex is on a polyline
