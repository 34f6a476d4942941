"""What the noise sample decides for the whole cloud: the noise, the denoising's K, the plane
estimate's tolerances and default threshold (:class:`SampleEstimates`)."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fastfeat.denoise import denoise_neighbors
from fastfeat.duplicates import near_duplicate_fraction, warn_near_duplicates
from fastfeat.noise import (LATTICE_MAX_STEP, ROUNDING_ALIKE, follows_local_noise, read_noise_sample,
                            rounding_sigma)
from fastfeat.plane_estimate import PlaneTolerance, plane_tolerance, uses_plane
from fastfeat.spacing import mean_spacing, spacing_cut, spacing_skips_scatter
from fastfeat.support import support_lengths
from fastfeat.thinning import warn_scan_lines
from fastfeat.thresholds import DENSITY_SPACING, plane_threshold


# 'robust' denoises from this much noise (in mean spacings, read at 12 neighbours) where it reads
# alike at every sample (see noise_statistic): there the crease-keeping projection gains at 0.1
# spacings (nine models' median 0.906 -> 0.932, every model but sharp_sphere up); at 0.07 it loses a
# little (0.934 -> 0.928), and curved parts read up to ~0.06 without any noise (crank at 0.04: 0.778
# -> 0.725 if denoised). Noise that does not read alike is denoised wherever it is read per point
# (follows_local_noise: above 0.04 spacings, 0.057 before the quadric's reading), whose crease test
# keeps clean parts' creases too; until session 14 such clouds were denoised from 0.15 spacings only
# (below, the paper's growth ran)
ROBUST_MIN_ALIKE_NOISE = 0.09


class SampleEstimates(NamedTuple):
    """What the noise sample decides for the whole cloud (:func:`sample_globals`)."""
    denoise_k: int = 0  # plane neighbours K of the denoising projection (0 = none)
    noise_sigma: float = 0.0  # noise sigma (input units; method 'robust' only)
    plane: PlaneTolerance = PlaneTolerance()  # tolerances of the 'plane' estimate, if it is used
    spacing_cut: float = math.inf  # nearest distances above it are left out of the mean spacing
    local_noise: bool = False  # the denoising and the plane estimate follow each point's local noise
    sample: tuple = None  # the noise sample's (q, idx, cnt): read again after the denoising (left_tolerances)


def reads_noise_sample(params):
    """Whether the noise sample is read: method 'robust', or the 'plane' estimate's tolerances."""
    return params.method == "robust" or params.distance_estimate == "plane"


def sample_estimates(spts, rows, params):
    """:class:`SampleEstimates` from the noise sample (defaults for the paper's method)."""
    if not reads_noise_sample(params):
        return SampleEstimates()  # the paper's method: nothing to estimate
    *reading, sample = read_noise_sample(spts, rows, params)
    return sample_globals(params, *reading)._replace(sample=sample)


def sample_globals(params, nv, nn_sample, rk2_sample, inplane_sample, coords=None, scatter=None):
    """:class:`SampleEstimates` from the sample's :class:`fastfeat.noise.NoiseReading` ``nv`` (see
    :func:`fastfeat.noise.noise_statistic`), :func:`fastfeat.noise.sample_distances` ``nn_sample``, ``rk2_sample``,
    ``inplane_sample``, the sampled points' ``coords`` (m, 3: where they lie on a lattice,
    the noise is at least its rounding error, and counts as alike where that explains at least
    half of it, ROUNDING_ALIKE) and ``scatter`` (m,: the samples typed volumetric scatter, which
    the threshold's in-plane spacing leaves out)."""
    warn_near_duplicates(near_duplicate_fraction(nn_sample))
    if uses_plane(params):
        warn_scan_lines(nv.line_share, params.k_min)
    cut = spacing_cut(params, nn_sample)
    sample_spacing = mean_spacing(nn_sample, cut, scatter if spacing_skips_scatter(params) else None)
    sigma = float(np.sqrt(nv.variance))
    # the noise read at 12 neighbours, in spacings (curvature adds almost nothing there)
    # (coincident points have no spacing: the growth's extent check reports them)
    small = nv.sigma_small / sample_spacing if sample_spacing > 0 else 0.0
    alike = nv.homogeneous
    if coords is not None and coords.shape[0] and sample_spacing > 0:
        rounding = rounding_sigma(coords, LATTICE_MAX_STEP * sample_spacing)
        if rounding > 0.0:
            # at least the rounding's noise, even where exact axis-aligned faces are most samples
            sigma = max(sigma, rounding)
            small = max(small, rounding / sample_spacing)
            alike = alike or rounding >= ROUNDING_ALIKE * small * sample_spacing
    local = follows_local_noise(params, small, alike)
    k = 0
    if params.method == "robust" and sample_spacing > 0 and (
            local or (alike and small >= ROBUST_MIN_ALIKE_NOISE)):
        k = denoise_neighbors(params, sigma / sample_spacing)
    plane = PlaneTolerance()
    if uses_plane(params):  # against the noise left after denoising, if any
        area_r2 = float(np.median(rk2_sample)) if rk2_sample.size else 0.0
        density = DENSITY_SPACING * math.sqrt(area_r2)
        # a stray's or a crown's "tangent plane" spacing is not the surface's (10% outliers: +10%)
        surface = (nn_sample <= cut) if scatter is None else (nn_sample <= cut) & ~scatter
        th = plane_threshold(small * sample_spacing, sample_spacing, mean_spacing(inplane_sample[surface]),
                             density)
        plane = plane_tolerance(sample_spacing, density, sigma, small, k, area_r2, th, local,
                                **support_lengths(sample_spacing, density))
    return SampleEstimates(k, sigma if params.method == "robust" else 0.0, plane, cut, local)
