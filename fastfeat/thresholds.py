"""Default feature thresholds (in mean spacings) and the final threshold step."""
from __future__ import annotations

import numpy as np

from fastfeat.params import Parameters


# default Th in mean spacings: the best-F1 threshold against "within 2 spacings of a sharp edge"
TH_RADIUS = 3.25
# Parameters.feature_band b: the default threshold times 1 + FEATURE_BAND_SLOPE x (b - 2). Scored
# against "within b spacings", the best threshold over the nine models (seed 0) is that factor times
# the band-2 default to within 0.05 at 0 / 0.2 / 0.4 / 0.6 spacings of noise: 0.61-0.67 at b = 1,
# 0.80-0.81 at 1.5, 1.07-1.20 at 2.5, 1.27-1.42 at 3 (clean i.i.d. 0.63 / 0.83 / 1.28 / 1.48; the
# paper's radius 0.75 / 0.83 / 1.27 / 1.52), not b / 2: the filtered h is compressed near the
# crease and under noise. Median default F1 at b = 1 / 1.5 / 3, clean: 0.818 / 0.928 / 0.970
# against the best 0.822 / 0.926 / 0.979 (Th = b spacings: 0.714 / 0.876 / 0.978), at 0.4
# spacings 0.681 / 0.794 / 0.869 against 0.689 / 0.802 / 0.893 (0.609 / 0.792 / 0.775).
FEATURE_BAND_SLOPE = 0.375
# the plane estimate's: 2.15 units of threshold_spacing, lowered by PLANE_TH_PER_NOISE per unit of
# noise above PLANE_TH_NOISE, down to PLANE_TH_MIN (plane_threshold). Before, 2.15 mean spacings less
# 1.5x the noise in mean spacings above 0.1: the mean spacing grows with noise along the normal
# (1.09x the clean one at 0.4 spacings) but shrinks with isotropic noise (0.90x), and i.i.d.
# samples' best threshold does not fall with noise at all, so one schedule could not serve the
# three. Nine models (benchmarks/quality.py), median default-parameter F1, old -> new (with the far
# fit in density spacings, PLANE_FAR_RADIUS): noise along the normal 0 / 0.1 / 0.2 / 0.4 / 0.6 /
# 0.8 / 1.0 spacings 0.954 / 0.938 / 0.873 / 0.817 / 0.757 / 0.676 / 0.559 -> 0.957 / 0.938 /
# 0.883 / 0.829 / 0.769 / 0.687 / 0.559; isotropic 0.2 / 0.4 / 0.6: 0.795 / 0.617 / 0.542 -> 0.872
# / 0.767 / 0.691; i.i.d. samples 0 / 0.2 / 0.4: 0.807 / 0.720 / 0.569 -> 0.843 / 0.782 / 0.653.
# Fitted offline on those clouds' filtered h: 2.15 / 0.7 / 0.15; slopes 0.4-1.3 and knees 0.1-0.25
# lose up to 0.003 in the mean over the fourteen sets, 2.2 costs the clean models 0.011 in the
# median; the floor acts only above 1.08 units of noise.
TH_PLANE = 2.15
PLANE_TH_NOISE = 0.15
PLANE_TH_PER_NOISE = 0.7
PLANE_TH_MIN = 1.5
# mean nearest-neighbour distance / sqrt(median squared 24th-neighbour distance) of clean
# Poisson-disk samples (0.278-0.285 over the nine quality models): times the latter, the spacing
# an even sample of the cloud's density would have (threshold_spacing)
DENSITY_SPACING = 0.2795
# isotropic noise of sigma density spacings clumps an even sample: density / in-plane spacing
# rises by 1.05 per spacing of it above 0.05 (fandisk 100k: 1.05 / 1.14 / 1.26 / 1.36 / 1.50 at
# 0.1 / 0.2 / 0.3 / 0.4 / 0.6; 0.9 or 1.2 per spacing score within 0.002 of it)
JITTER_PER_NOISE = 1.05
JITTER_NOISE = 0.05


def threshold_spacing(sigma, inplane, density):
    """The length the plane estimate's default threshold is counted in (input units; 0 where
    the sample reads none): the in-plane spacing ``inplane`` (mean distance to the nearest
    neighbour in the tangent plane, which noise along the normal does not inflate), raised
    towards the density spacing ``density`` (the spacing an even Poisson-disk sample of the
    same density would have, see DENSITY_SPACING) by at most what in-plane jitter of the noise
    ``sigma`` (input units) explains.

    Both read alike on even samples (1.0-1.06 of each other from 0 to 0.6 spacings of noise
    along the normal). Isotropic noise's in-plane jitter clumps the points as i.i.d. sampling
    does: the in-plane spacing falls (0.75x the clean one at 0.4 spacings) while the density
    spacing does not, and then the density spacing is the unit. i.i.d. samples (density /
    in-plane 1.53 without any noise) keep the in-plane one, the truth's unit too; a grid
    (below 1) keeps it as well."""
    if not (inplane > 0.0 and density > 0.0):
        return 0.0
    jitter = 1.0 + JITTER_PER_NOISE * max(0.0, sigma / density - JITTER_NOISE)
    return inplane * min(max(density / inplane, 1.0), jitter)


def plane_threshold(sigma, spacing, inplane=0.0, density=0.0):
    """Default Th of the plane estimate, in mean spacings ``spacing``, for a cloud with noise
    ``sigma`` (read at 12 neighbours; input units, as are ``inplane`` and ``density``, see
    :func:`threshold_spacing`): 2.15 units, less 0.7x the noise in units above 0.15, down to
    1.5. Noise the denoising leaves behind shrinks h; the estimate's dependence on the crease
    angle is corrected per point (``PLANE_ANGLE_GAIN``), so one threshold serves right-angle and
    gentle creases alike. Without a unit from the sample (0) the unit is the mean spacing."""
    unit = threshold_spacing(sigma, inplane, density) or spacing
    if not unit > 0.0:
        return TH_PLANE
    return max(PLANE_TH_MIN, TH_PLANE - PLANE_TH_PER_NOISE * max(0.0, sigma / unit - PLANE_TH_NOISE)) * unit / spacing


def resolve_threshold(params: Parameters, spacing: float, max_distance: float, plane: bool = False,
                      default: float | None = None) -> float:
    """Absolute threshold Th (input units) for ``params.feature_threshold``.

    Parameters
    ----------
    params : Parameters
        ``threshold_unit`` 'spacing' multiplies ``feature_threshold`` by the
        mean spacing, 'relative' by max(h), 'absolute' takes it as is; the
        default is scaled for ``feature_band`` (FEATURE_BAND_SLOPE).
    spacing : float
        Mean nearest-neighbour spacing (input units).
    max_distance : float
        max(h) over the cloud (input units).
    plane : bool, default False
        Whether h is the plane estimate: ``feature_threshold`` None is then
        2.15 spacings (it does not overshoot the way the radius does), else 3.25.
    default : float, optional
        The threshold in mean spacings where ``feature_threshold`` is None;
        None: 2.15 with the plane estimate, 3.25 with the radius. Detection
        passes the one its noise sample chose for the plane
        (:func:`plane_threshold`: lower under noise).

    Returns
    -------
    float
    """
    scale = {"spacing": spacing, "relative": max_distance, "absolute": 1.0}[params.threshold_unit]
    th = params.feature_threshold
    if th is None:
        th = default if default is not None else TH_PLANE if plane else TH_RADIUS
        th *= 1.0 + FEATURE_BAND_SLOPE * (params.feature_band - 2.0)
    return float(th) * scale


def extract_features(values, threshold: float = 0.0) -> np.ndarray:
    """Feature mask ``values <= threshold`` (paper Sec. 3, last step).

    Parameters
    ----------
    values : array_like, shape (N,)
        Filtered distance function (input units).
    threshold : float, default 0.0
        Absolute threshold Th in the units of ``values`` (0 is the paper's
        Fig. 4).  :func:`resolve_threshold` converts spacing/relative units.

    Returns
    -------
    (N,) bool ndarray
    """
    vals = np.asarray(values)
    if vals.ndim != 1 or vals.dtype.kind not in "fiu":
        raise ValueError(f"values must be a 1-D real array, got shape {vals.shape} dtype {vals.dtype}")
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold}")
    return vals <= threshold
