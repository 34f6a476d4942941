"""fastfeat render: a real PNG of the requested size, headless."""
import numpy as np
import pytest

import fastfeat
from fastfeat import datasets

pytest.importorskip("matplotlib")


def test_render_png_size_and_content(tmp_path):
    from matplotlib.image import imread

    from fastfeat.render import render

    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 6000, seed=2)
    res = fastfeat.detect(s.points)
    out = tmp_path / "view.png"
    render(s.points, res.filtered, out, is_feature=res.is_feature, width=640, height=360, views=("iso", "top"))
    img = imread(out)
    assert img.shape[:2] == (360, 640)
    flat = img[..., :3].reshape(-1, 3)
    assert len(np.unique(flat.round(2), axis=0)) > 20  # not a single colour
    red = (flat[:, 0] > 0.7) & (flat[:, 1] < 0.3) & (flat[:, 2] < 0.4)
    assert red.sum() > 100  # features are drawn in red
    assert sorted(p.name for p in tmp_path.iterdir()) == ["view.png"]


@pytest.mark.parametrize("width, views", [(400, ("iso",)), (800, ("iso",)), (1600, ("front", "side", "top", "iso"))])
def test_render_colour_bar_label_is_not_cut(tmp_path, width, views):
    from matplotlib.image import imread

    from fastfeat.render import render

    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 3000, seed=2)
    res = fastfeat.detect(s.points)
    out = tmp_path / "view.png"
    render(s.points, res.filtered * 1000.0, out, is_feature=res.is_feature, width=width, height=400, views=views)
    img = imread(out)[..., :3]
    assert img.shape[:2] == (400, width)
    dark = img.max(axis=2) < 0.5  # text and the bar's outline
    cols = np.flatnonzero(dark.any(axis=0))
    assert cols.max() < width - 4  # the label ends inside the picture (it was cut at the edge)


def test_render_draws_scatter_green(tmp_path):
    from matplotlib.image import imread

    from fastfeat.render import render

    rng = np.random.default_rng(3)
    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 6000, seed=2)
    bush = rng.normal(size=(1500, 3)) * 0.08 + [0.5, 0.5, 1.3]  # a volumetric clump above the cube
    pts = np.vstack([s.points, bush])
    res = fastfeat.detect(pts)
    assert (res.feature_type[len(s.points):] == 2).mean() > 0.5
    out = tmp_path / "bush.png"
    render(pts, res.filtered, out, is_feature=res.is_feature, scatter=res.feature_type == 2, width=640, height=360,
           views=("front",))
    flat = imread(out)[..., :3].reshape(-1, 3)
    green = (flat[:, 1] > 0.7) & (flat[:, 0] > 0.5) & (flat[:, 0] < 0.7) & (flat[:, 2] < 0.35)
    assert green.sum() > 100


def test_render_draws_feature_lines_navy(tmp_path):
    from matplotlib.image import imread

    from fastfeat.render import render

    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 6000, seed=2)
    res = fastfeat.detect(s.points)
    lines = fastfeat.feature_lines(s.points, res.is_feature, res.spacing)
    assert len(lines.polylines) > 0

    def navy(path, **kw):
        render(s.points, res.filtered, path, is_feature=res.is_feature, width=640, height=360, views=("iso",), **kw)
        flat = imread(path)[..., :3].reshape(-1, 3)
        return np.count_nonzero((flat[:, 2] > 0.35) & (flat[:, 0] < 0.15) & (flat[:, 1] < 0.15))

    assert navy(tmp_path / "lines.png", lines=lines) > 200 + navy(tmp_path / "plain.png")


@pytest.mark.parametrize("view, axis", [("top", 2), ("front", 1)])
def test_render_near_surfaces_hide_what_lies_behind(tmp_path, view, axis):
    # two parallel i.i.d. sampled squares a unit apart; the camera looks down (top: from +z) or
    # along +y (front: from -y); the features are on one of them, a feature line on each
    from matplotlib.image import imread

    from fastfeat.lines import FeatureLines
    from fastfeat.render import render

    rng = np.random.default_rng(0)
    near_level = 1.0 if view == "top" else 0.0

    def square(level):
        p = rng.random((5000, 3))
        p[:, axis] = level
        return p

    pts = np.vstack([square(near_level), square(1.0 - near_level)])
    near = np.arange(len(pts)) < 5000

    def colour_share(features, lines=None):
        out = tmp_path / "two.png"
        render(pts, np.ones(len(pts)), out, is_feature=features, width=400, height=400, views=(view,), lines=lines)
        flat = imread(out)[200:, :, :3].reshape(-1, 3)  # the bottom row
        red = (flat[:, 0] > 0.7) & (flat[:, 1] < 0.3) & (flat[:, 2] < 0.4)
        navy = (flat[:, 2] > 0.35) & (flat[:, 0] < 0.15) & (flat[:, 1] < 0.15)
        return red.sum(), navy.sum()

    assert colour_share(~near)[0] < 0.05 * colour_share(near)[0]  # the far square's features hidden
    # a line across each square: only the near one's is drawn
    for lvl in (0.0, 1.0):
        along = np.repeat(np.linspace(0.2, 0.8, 11)[:, None], 3, axis=1)
        along[:, axis] = lvl
        drawn = colour_share(near, FeatureLines(along, [np.arange(11)]))[1]
        assert (drawn > 30) == (lvl == near_level), (lvl, drawn)


def test_render_up_axis_turns_the_cloud_without_mirroring(tmp_path):
    from fastfeat.render import _up_is_z, render

    p = np.random.default_rng(1).random((50, 3))
    for up, axis in (("y", 1), ("x", 0)):
        q = _up_is_z(p, up)
        np.testing.assert_array_equal(q[:, 2], p[:, axis])  # that axis is up
        m = np.linalg.lstsq(p, q, rcond=None)[0]  # q = p @ m
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)  # orthogonal ...
        assert np.linalg.det(m) > 0  # ... and no reflection
    with pytest.raises(ValueError, match="up must be one of"):
        render(p, np.ones(50), tmp_path / "x.png", up="-z")


@pytest.mark.parametrize("n", [3, 20])
def test_render_draws_few_or_coincident_points_with_lines(tmp_path, n):
    # no splat width to read (fewer than 7 points, or the 6th neighbour at distance 0): still a picture
    from matplotlib.image import imread

    from fastfeat.lines import FeatureLines
    from fastfeat.render import render

    p = np.zeros((n, 3))
    p[n // 2:, 0] = 1.0
    lines = FeatureLines(np.array([[0.0, 0, 0], [1, 0, 0]]), [np.array([0, 1])])
    render(p, np.ones(n), tmp_path / "few.png", is_feature=np.ones(n, bool), lines=lines, views=("iso",),
           width=200, height=200)
    assert imread(tmp_path / "few.png").shape[:2] == (200, 200)


def test_render_rejects_bad_arguments(tmp_path):
    from fastfeat.render import render

    pts = np.random.default_rng(0).random((100, 3))
    with pytest.raises(ValueError, match="views"):
        render(pts, pts[:, 0], tmp_path / "a.png", views=("back",))
    with pytest.raises(ValueError, match="width"):
        render(pts, pts[:, 0], tmp_path / "a.png", width=10)
