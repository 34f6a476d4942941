"""The one parameter object that travels through every stage.

All lengths are in units of the cloud's mean nearest-neighbour spacing unless
the name says otherwise, so every default is invariant to the cloud's scale
and position.  The command line derives its flags from the field metadata
here, and README's parameter table is generated from it too.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

METHODS = ("paper", "robust")
RATIOS = ("a/c", "a/(a+b+c)")
CENTERS = ("point", "mean")
THRESHOLD_UNITS = ("spacing", "relative", "absolute")
DISTANCE_ESTIMATES = ("auto", "radius", "plane")


def _p(default, help, paper="", choices=None):
    return field(default=default, metadata={"help": help, "paper": paper, "choices": choices})


@dataclass(frozen=True)
class Parameters:
    """Parameters of the feature detector (validated on construction).

    Every field is documented in its metadata (``help``) and in README's
    parameter table; ``Parameters.describe()`` lists them.  Lengths are in
    mean nearest-neighbour spacings (the paper's spatial sigma) unless stated.
    """

    method: str = _p("robust", "detector: 'paper' is Sec. 3 of the paper exactly; 'robust' estimates the noise and, "
                              "from 0.09 spacings of it where it reads alike at every sample (read at 12 "
                              "neighbours), from 0.04 where it does not (then read point by point), first moves "
                              "every point onto the plane of it and its K nearest neighbours "
                              "(K = 25 per spacing of noise sigma, 50 above 0.4 spacings, 8 to 32) -- or, where "
                              "that plane straddles a crease, onto the best-fitting of its neighbours' planes -- "
                              "then runs the paper's growth on the moved points", "Sec. 5 (future work)",
                     choices=METHODS)
    # k_min 4..10 score the same on clean Poisson-disk samples (F1 0.94 fandisk, 0.97 cube);
    # 8 keeps the first neighbourhood large enough that sampling noise rarely fires it
    k_min: int = _p(8, "smallest neighbourhood size tested (neighbours, excluding the point); "
                       "a point whose ratio already exceeds T here is on a feature (h = 0; with the 'plane' "
                       "estimate only where it puts a crease within this neighbourhood's radius and 2 "
                       "spacings: a stray among the neighbours fires the test too)",
                    "Sec. 3, first k")
    k_max: int = _p(64, "largest neighbourhood size; growth stops here anyway", "Sec. 3, 'terminates anyway'")
    k_step: int = _p(1, "test every k_step-th size (the covariance still grows one neighbour at a time)")
    ratio_threshold: float = _p(0.1, "T: growth stops at the first k where the ratio exceeds T",
                                "Sec. 3, T_a/c = 0.1")
    ratio: str = _p("a/c", "flatness ratio of eigenvalues a<=b<=c: 'a/c' (paper) or 'a/(a+b+c)' (Pauly et al.)",
                    "Sec. 3", choices=RATIOS)
    center: str = _p("point", "covariance about the point itself ('point', Eq. 1) or the neighbourhood mean ('mean')",
                     "Eq. 1", choices=CENTERS)
    derivative_weight: float = _p(0.0, "alpha of the criterion f + alpha*f' (f' per neighbour, backward difference); "
                                       "0 = off", "Sec. 3, Fig. 1")
    # clean fandisk 100k, RMSE vs the true edge distance over points within their k_max radius:
    # radius 1.41 spacings (bias +1.0), plane 0.44; benchmarks/quality.py, nine models, median F1:
    # plane 0.949 vs radius 0.785 clean (convex polyhedra 0.96 vs 0.63) and ahead under Gaussian
    # noise. On real scans (uneven roughness) the plane test with one tolerance flagged rough ground,
    # so 'auto' took the radius there; with each point's own tolerance it flags less ground than the
    # radius did (ahn3_cropped_2 5.3% against 11.7%), hence 'auto' is the plane for method 'robust'
    distance_estimate: str = _p("auto", "h where the test did not fire at k_min: 'radius' of the stopping "
                                        "neighbourhood (paper); 'plane': in-plane distance to the nearest of "
                                        "the k_max neighbours off the k_min tangent plane (fitted again "
                                        "without those of its neighbours over 3 tolerances off: beside a "
                                        "crease, the far face's) by more than "
                                        "max(0.2 spacings, 3.5 noise sigmas left after denoising) (its full "
                                        "distance if it is over 45 degrees off the plane, unless the "
                                        "off-plane neighbours around it fit a plane over 45 degrees steep: "
                                        "then the in-plane distance to where that meets the tangent plane, "
                                        "a crease's far face seen from beside it; only one with "
                                        "another off-plane neighbour within 3 spacings: a lone outlier is no "
                                        "crease), or to the line "
                                        "where the plane fitted to the off-plane neighbours beyond meets the "
                                        "tangent plane, if that fit is planar and over 30 degrees steep -- "
                                        "where it is planar but flatter, to the line where it meets the far "
                                        "face on the other side of the point, if those two meet at over 30 "
                                        "degrees and that line passes the point within half the tolerance, "
                                        "and at least 0.1 x sqrt(K + 1) spacings on a cloud denoised with K "
                                        "neighbours (a crease the denoising rounded off); only neighbours rising more "
                                        "steeply than 8 degrees count; "
                                        "where the noise does not read alike at every sample (the 10th "
                                        "percentile of the 12-neighbour noise < 0.78 of the 25th, or that < "
                                        "0.70 of the median: real scans, a scanner's range noise) the sigmas "
                                        "are each point's surroundings' (median over 25 points of their "
                                        "8-neighbour planes' residuals); and where no point within two hops "
                                        "over the filter's rows reads h at most 1 spacing (no feature under a "
                                        "plateau of small h, as on a fillet), h is the radius, if larger; "
                                        "'auto': 'plane' with method 'robust', 'radius' with 'paper'",
                                "Sec. 3, h(p)",
                                choices=DISTANCE_ESTIMATES)
    # ahn3 (Delft): 59% of the vegetation points exceed 0.3 at 32 neighbours, 2% of buildings, 1% of
    # ground; on the six CAD models F1 changed by -0.002..+0.013 (casting's thin parts gain)
    scatter_neighbors: int = _p(32, "neighbourhood size (besides the point) of the scatter test")
    scatter_threshold: float = _p(0.3, "a point whose sphericity a/c about the mean of its scatter_neighbors "
                                       "nearest neighbours exceeds this, or a strict majority of it and its "
                                       "filter_neighbors do, is volumetric scatter (vegetation), not a surface: "
                                       "feature_type 2, never is_feature, left out of the noise estimate; 1 = off", "Sec. 5 (future work)")
    # off by default: a scan's edges of surface are mostly not the scene's (tile borders, the ground
    # hidden under trees and beside walls, water): on ../shared/data/scans it flagged 2-11% more of
    # every scan but epsg_4326 (ahn3_cropped_2 11.1% -> 15.5%, its ground 5.3% -> 9.5%)
    open_boundaries: bool = _p(False, "also a feature: the edge of the sampled surface (an open boundary: a "
                                      "mesh's hole or open rim, which fastfeat.datasets' truth counts as an "
                                      "edge); h is at most the distance to where the neighbours end, the least "
                                      "over 16 directions in the tangent plane of how far they reach, where "
                                      "that is under half the k_max neighbour's distance; needs the 'plane' "
                                      "estimate")
    replace_zeros: bool = _p(True, "replace h = 0 by -max(h) before filtering", "Sec. 3")
    # alpha 0.5 beat 1.0 by 0.003-0.01 F1 on every model, clean (benchmarks/tune_defaults.py); on
    # denoised points 0.7 gains 0.006-0.009 in the nine models' median from 0.2 to 1.0 spacings of
    # noise with the plane estimate (0 at 0.1; 1.0 loses 0.008 there), 0-0.002 with the radius
    filter_alpha: float | None = _p(None, "bilateral blend alpha between h (0) and its weighted mean (1); "
                                          "default (None) 0.5, 0.7 where method 'robust' denoised the points",
                                    "Sec. 3, h'_j")
    filter_sigma_spatial: float = _p(1.0, "spatial sigma of the bilateral filter, in mean spacings "
                                          "(1.0 = the paper's mean nearest-neighbour distance)", "Sec. 3, g_a")
    # the paper's 0.01 is absolute (unit-size models); 1 spacing is its scale-free analogue and
    # scored within 0.002 F1 of 3 spacings for the radius (2.5 there: -0.009 median clean). The
    # plane estimate follows the true distance (slope 1: ~2 spacings across a filter row) and
    # 2.5 smooths that while the jump to -max(h) (>= 4.5 spacings) keeps: nine models' median
    # +0.004-0.012 at every noise level 0-1.0 spacings, fandisk 100k +0.004-0.010 on every noise
    # variant (outliers, density, i.i.d.)
    filter_sigma_range: float | None = _p(None, "range sigma of the bilateral filter, in mean spacings; "
                                                "default (None) 1.0 where h is the radius, 2.5 where it is the "
                                                "plane estimate", "Sec. 3, g_b")
    filter_neighbors: int = _p(16, "neighbours (besides the point) in the bilateral filter", "Sec. 3, n")
    filter_iterations: int = _p(1, "bilateral filter passes; 0 = no filtering")
    # best-F1 threshold against "within 2 spacings of a sharp edge": 3.25 spacings for the radius on
    # all six CAD models (h overshoots the true distance: the ball must reach well past the edge),
    # 2.05-2.15 for 'plane' (nearly unbiased)
    feature_threshold: float | None = _p(None, "Th: a point is a feature when its filtered h <= Th; default "
                                               "(None) 3.25 spacings where h is the radius, about 2.15 where it "
                                               "is the plane estimate, lower under noise (result.threshold "
                                               "says; threshold_unit 'spacing' only)", "Sec. 3, Th")
    # the best threshold against "within b spacings" over b = 1 ... 3 is about Th(2) x (1 + 0.375 (b - 2))
    # (thresholds.FEATURE_BAND_SLOPE), not b: the filtered h is compressed below 2 spacings and
    # under noise
    feature_band: float = _p(2.0, "width of the band around sharp edges (mean spacings) the default Th is "
                                  "chosen to flag, the truth convention scored against (benchmarks use 1 to 2): "
                                  "Th = Th(2) x (1 + 0.375 (band - 2)); only with feature_threshold None")
    threshold_unit: str = _p("spacing", "unit of Th: 'spacing' (mean spacings), 'relative' (fraction of max h, "
                                        "as in the paper's figures) or 'absolute' (input units)",
                             "Fig. 3", choices=THRESHOLD_UNITS)

    def __post_init__(self):
        _check_int("k_min", self.k_min, 3)
        _check_int("k_max", self.k_max, 3)
        if self.k_max < self.k_min:
            raise ValueError(f"k_max must be >= k_min, got k_max={self.k_max} < k_min={self.k_min}")
        _check_int("k_step", self.k_step, 1)
        _check_int("filter_neighbors", self.filter_neighbors, 0)
        _check_int("filter_iterations", self.filter_iterations, 0)
        _check_real("ratio_threshold", self.ratio_threshold, 0.0, 1.0, low_open=True)
        _check_real("derivative_weight", self.derivative_weight, 0.0, math.inf)
        if self.filter_alpha is not None:
            _check_real("filter_alpha", self.filter_alpha, 0.0, 1.0)
        _check_real("filter_sigma_spatial", self.filter_sigma_spatial, 0.0, math.inf, low_open=True)
        if self.filter_sigma_range is not None:
            _check_real("filter_sigma_range", self.filter_sigma_range, 0.0, math.inf, low_open=True)
        _check_int("scatter_neighbors", self.scatter_neighbors, 3)
        _check_real("scatter_threshold", self.scatter_threshold, 0.0, 1.0, low_open=True)
        _check_real("feature_band", self.feature_band, 0.0, math.inf, low_open=True)
        if self.feature_threshold is not None and self.feature_band != 2.0:
            raise ValueError(f"feature_band={self.feature_band} chooses the default Th; it cannot apply with "
                             f"feature_threshold={self.feature_threshold} given (give one of them)")
        if self.feature_threshold is None:
            if self.threshold_unit != "spacing":
                raise ValueError(f"feature_threshold must be given with threshold_unit={self.threshold_unit!r} "
                                 "(its default is in mean spacings)")
        else:
            _check_real("feature_threshold", self.feature_threshold, -math.inf, math.inf)
        for name in ("replace_zeros", "open_boundaries"):
            value = getattr(self, name)
            if not isinstance(value, (bool,)) and not _is_np_bool(value):
                raise TypeError(f"{name} must be a bool, got {type(value).__name__}")
        for name in ("method", "ratio", "center", "threshold_unit", "distance_estimate"):
            allowed = self.__dataclass_fields__[name].metadata["choices"]
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
        if self.open_boundaries and (self.distance_estimate == "radius" or (
                self.distance_estimate == "auto" and self.method == "paper")):
            raise ValueError("open_boundaries=True needs the 'plane' distance estimate (method='robust' or "
                             f"distance_estimate='plane'); got method={self.method!r}, "
                             f"distance_estimate={self.distance_estimate!r}")

    # -- helpers -------------------------------------------------------------
    @classmethod
    def from_kwargs(cls, params: "Parameters | None" = None, **kwargs) -> "Parameters":
        """Build from an optional base object and keyword overrides, naming unknown keys."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise TypeError(f"unknown parameter(s) {', '.join(unknown)}; valid: {', '.join(sorted(names))}")
        if params is None:
            return cls(**kwargs)
        if not isinstance(params, cls):
            raise TypeError(f"params must be a fastfeat.Parameters, got {type(params).__name__}")
        return dataclasses.replace(params, **kwargs) if kwargs else params

    def to_dict(self) -> dict:
        """Plain dict of every field (JSON-serialisable)."""
        return dataclasses.asdict(self)

    @classmethod
    def describe(cls) -> list[tuple[str, object, str, str]]:
        """``(name, default, help, paper reference)`` for every field, in order."""
        return [(f.name, f.default, f.metadata["help"], f.metadata["paper"]) for f in dataclasses.fields(cls)]


def _is_np_bool(v):
    return type(v).__name__ == "bool_"


def _check_int(name, value, low):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")


def _check_real(name, value, low, high, low_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    ok = (value > low if low_open else value >= low) and value <= high
    if not ok:
        if high == math.inf:
            raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {value}")
        lo = "(" if low_open else "["
        raise ValueError(f"{name} must be in {lo}{low}, {high}], got {value}")
    return value
