"""The result of :func:`fastfeat.detect`: named arrays in the caller's point order."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fastfeat.params import Parameters


@dataclass(frozen=True)
class DistanceField:
    """Output of :func:`fastfeat.distance_field` (arrays in the caller's point order).

    Attributes
    ----------
    distance : (N,) float64
        Raw h: radius of the stopping neighbourhood (input units); 0 where the
        ratio test fired at ``k_min`` (the point is on a feature).
    radius : (N,) float64
        Radius of the stopping neighbourhood, also where ``distance`` is 0.
    k_stop : (N,) int32
        Neighbourhood size at which the test fired, or the largest size tried.
    fired : (N,) bool
        Whether the ratio test fired at all (False: growth ran to ``k_max``).
    normal : (N, 3) float64
        Unit eigenvector of the smallest eigenvalue at the stopping size.
    eigenvalues : (N, 3) float64
        ``a <= b <= c`` of the stopping neighbourhood's moment matrix (input units squared).
    spacing : float
        Mean distance from each point to its nearest neighbour at a non-zero
        distance (exact duplicates do not count), input units.  Method
        'robust' leaves out isolated points, whose nearest neighbour is more
        than 6x the median distance away (``spacing.SPACING_CUT``), and those
        the growth's scatter test types volumetric scatter (strays, tree
        crowns; ``spacing.spacing_skips_scatter``) unless every point is.
    """

    distance: np.ndarray
    radius: np.ndarray
    k_stop: np.ndarray
    fired: np.ndarray
    normal: np.ndarray
    eigenvalues: np.ndarray
    spacing: float


@dataclass(frozen=True)
class FeatureResult:
    """Output of :func:`fastfeat.detect` (arrays in the caller's point order).

    Attributes
    ----------
    distance : (N,) float64
        Raw h, the distance to the nearest feature (input units); see
        :class:`DistanceField`.
    filtered : (N,) float64
        h after the −max(h) replacement and the bilateral filter (input units).
    is_feature : (N,) bool
        ``filtered <= threshold`` and not volumetric scatter.
    feature_type : (N,) uint8
        1 edge (``is_feature``), 2 volumetric scatter (vegetation-like: the
        neighbourhood is not a surface, whatever h says; see
        ``Parameters.scatter_threshold``), 0 the rest (surface).
    k_stop : (N,) int32
        Stopping neighbourhood size.
    normal : (N, 3) float64
        Unit normal (smallest-eigenvalue eigenvector) at the stopping size.
    eigenvalues : (N, 3) float64
        Eigenvalues at the stopping size.
    params : Parameters
        Parameters used.
    spacing : float
        Mean nearest-neighbour distance, duplicates excluded (input units);
        method 'robust' leaves out isolated points and volumetric scatter (see
        :class:`DistanceField`).
    max_distance : float
        max(h), the value used for the −max replacement and relative thresholds.
    threshold : float
        The absolute threshold Th applied to ``filtered`` (input units).
    noise_sigma : float
        Estimated noise standard deviation along the normal (input units;
        method 'robust' only, else 0; median a/k at 24 neighbours).
    denoise_neighbors : int
        Method 'robust': the K of the plane projection the growth ran on (0 = none:
        the noise read at 12 neighbours, by a quadric, so curvature adds almost nothing, was
        below 0.09 mean spacings where it reads alike at every sample, at most 0.04 where it
        does not, so the paper's growth ran unchanged).
    distance_estimate : str
        What h is: 'radius' (of the stopping neighbourhood) or 'plane' (see
        ``Parameters.distance_estimate``; 'auto' resolves to one of them).
    local_noise : bool
        Whether the plane estimate's tolerances (and the denoising's crease test) followed
        each point's surrounding noise rather than the cloud's median: method 'robust' where
        the noise did not read alike at every sample (see
        :func:`fastfeat.noise.follows_local_noise`).
    timings : dict
        ``{stage: (wall seconds, cpu seconds)}``, in order: 'order' (validation, Morton sort),
        'noise' (the noise sample), 'denoise' (only where the robust method denoises),
        'neighbors', 'grow', 'plane' (only with the plane distance estimate), 'filter', 'extract'.
    """

    distance: np.ndarray
    filtered: np.ndarray
    is_feature: np.ndarray
    feature_type: np.ndarray
    k_stop: np.ndarray
    normal: np.ndarray
    eigenvalues: np.ndarray
    params: Parameters
    spacing: float
    max_distance: float
    threshold: float
    noise_sigma: float = 0.0
    denoise_neighbors: int = 0
    distance_estimate: str = "radius"
    local_noise: bool = False
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def n_features(self) -> int:
        """Number of points flagged as features."""
        return int(np.count_nonzero(self.is_feature))

    @property
    def filter_settings(self) -> tuple:
        """``(range sigma in mean spacings, blend alpha)`` the bilateral filter ran with: the
        parameters' ``filter_sigma_range`` and ``filter_alpha``, or their defaults for this cloud's
        distance estimate and denoising (:func:`fastfeat.filtering.filter_settings`)."""
        from fastfeat.filtering import run_filter_settings
        return run_filter_settings(self.params, self)

    def fields(self) -> dict:
        """The per-point outputs under the names used in every file format."""
        return result_fields(self.distance, self.filtered, self.is_feature, self.feature_type, self.k_stop,
                             self.normal)


# dtype of every field result_fields gives (files store them as io.base.stored_type says)
FIELD_DTYPES = {"feature_distance": np.float64, "feature_distance_filtered": np.float64, "is_feature": np.bool_,
                "feature_type": np.uint8, "k_stop": np.int32, "nx": np.float64, "ny": np.float64, "nz": np.float64}


def result_fields(distance, filtered, is_feature, feature_type, k_stop, normal) -> dict:
    """Per-point outputs under their file field names (``normal`` is (N, 3))."""
    return {"feature_distance": distance, "feature_distance_filtered": filtered, "is_feature": is_feature,
            "feature_type": feature_type, "k_stop": k_stop, "nx": normal[:, 0], "ny": normal[:, 1],
            "nz": normal[:, 2]}
