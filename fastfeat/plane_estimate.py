"""The 'plane' distance estimate: its tolerances, read from the noise sample, and the call of
its kernel (:func:`fastfeat.kernels.plane.plane_distance`)."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fastfeat.denoise import LOCAL_NOISE_POOL
from fastfeat.kernels.plane import plane_distance
from fastfeat.thresholds import TH_PLANE


PLANE_TOL = 0.2  # 'plane' distance: off-plane tolerance in mean spacings ...
PLANE_Z = 3.5  # ... or this many noise sigmas, whichever is larger
# The tangent plane is fitted again without those of its k_min neighbours more than PLANE_TRIM x that
# tolerance off the first fit (twice, keeping at least 5; kernels.plane TRIM_PASSES / TRIM_KEEP).
# Within about a k_min radius of a crease the first fit leans towards the far face's points, and
# the near face's points then leave the tilted plane: h read the nearest of them, short of the
# crease. On clumped samples the k_min neighbours reach farther in mean spacings, so that radius is
# 2-3 spacings there: on fandisk's clean i.i.d. sample 30% of the points 2-2.5 spacings from a
# crease read h more than 0.5 spacings short (1% on the Poisson-disk one; 16% with the refit at 2x,
# 30% with the crease-line estimate off: not its doing). The 18 seed-0 sets of session 19 (noise
# along the normal, isotropic, i.i.d., range, density ratios), means summed: nine +0.009, held out
# +0.051, filleted +0.036, no set's mean lower in any group (i.i.d. clean 0.795 / 0.826 / 0.822 ->
# 0.800 / 0.841 / 0.837; noisy sets barely move: tau is then 3.5 sigmas). Its cost: rocker-arm,
# whose coarse tessellated blends the tilted fits had flagged, -0.019 on i.i.d. samples clean. At
# 2x: held out +0.052, filleted +0.056 but nine -0.002 (rocker-arm's i.i.d. clean -0.041); 4x:
# +0.008 / +0.035 / +0.012. The off-plane tolerance itself at 0.25 / 0.3 spacings instead (it also
# removed fandisk i.i.d.'s far false positives): nine -0.017 / -0.065, filleted +0.084 / +0.157.
PLANE_TRIM = 3.0
# open_boundaries: h is at most the distance to the edge of the sampled surface where that is under
# this fraction of the k_max radius (inside a surface the least reach over 16 directions reads
# 0.8-1 of it; nine models cut open at three quarters of their height: median F1 0.850 / 0.806 /
# 0.781 -> 0.920 / 0.886 / 0.858 at 0 / 0.2 / 0.4 spacings, closed ones within 0.002 on Poisson samples)
BOUNDARY_REACH = 0.5
# crease-line estimate (kernels.plane._crease_line): the far face fitted within 2.5 spacings of the
# nearest off-plane neighbour must be a plane to within max(0.03 spacings, 1.2 noise sigmas left) --
# curved faces are not -- and meet the tangent plane at more than 30 degrees (the sharp-edge angle of
# fastfeat.datasets). Measured on the six CAD models, clean and at 0.1 spacings of noise. The 2.5 are
# density spacings where those are the wider (threshold_spacing): clumped samples (i.i.d., or
# isotropic noise's in-plane jitter) have a mean spacing well below their density's, and a far fit
# that few points wide failed, leaving the nearest off-plane neighbour's overshoot at gentle creases
# (nine models, i.i.d. samples at 0 / 0.2 / 0.4 spacings of noise: median F1 0.807 / 0.744 / 0.609
# -> 0.843 / 0.782 / 0.653; isotropic 0.4: 0.741 -> 0.767; even samples unchanged; the off-plane
# tolerance in density spacings too: clean i.i.d. 0.805, the company radius: no gain).
PLANE_FAR_RADIUS = 2.5
PLANE_FAR_RMS = 0.03
PLANE_FAR_Z = 1.2
PLANE_MIN_ANGLE = 30.0
# an off-plane neighbour counts only if another one lies within 3 spacings of it: a lone point just
# off the plane is an outlier, not the far side of a crease (fandisk 100k at 0.1 spacings of noise
# plus 2% uniform outliers: F1 0.885 -> 0.905, plus 5% at 0.2: 0.792 -> 0.818; nine-model medians
# the same or up at every noise level). 2 spacings gains a little more on outliers but costs i.i.d.
# samples, whose clumps halve the mean spacing (fandisk 100k at 0.4: 0.694 -> 0.661); 1 costs the
# clean Poisson-disk samples 0.05.
PLANE_COMPANY = 3.0
# where the 24th neighbour is nearer than typical (the median over the noise sample), the density
# q times the typical with q >= 1.4, the tangent plane is fitted to q k_min neighbours, not k_min:
# the same area as elsewhere, so a curved face leaves it no nearer where the sampling is denser
# (fandisk 100k with a 4x density ratio, clean: its fillets' false positives at the dense end took
# F1 to 0.878, now 0.902; nine models at 4x: median 0.870 -> 0.895, at 10x 0.823 -> 0.856, at 10x
# plus 0.2 spacings of noise 0.818 -> 0.851; even density unchanged but 0.4 spacings, 0.763 ->
# 0.762: near creases the 3D distances shrink, so 1.2 already moved creases' planes)
PLANE_DENSE = 1.4
# The nearest off-plane neighbour lies past where the surface leaves the plane by about a sampling
# gap, and the gap shrinks with the local spacing: where the sampling is denser a curved face reads
# nearer a feature (fandisk clean at a 30x density ratio: 21% of the densest fifth's points more
# than 6 spacings from any crease flagged, 0.6% at even density; their h was 0.4 spacings below
# the same surface's at even density). So in a row q >= PLANE_GAP_DENSE times denser than typical
# whose h is that neighbour's (not the crease line: that is measured, no sample's position), h grows
# by PLANE_GAP mean spacings x (1 - 1/sqrt(q)), the local spacing's shortfall (at most 3/4). Nine
# models / the 12 held-out parts (seed 0 samples), median default F1 before -> after: at a 4x
# density ratio clean 0.906 / 0.931 -> 0.929 / 0.941; 30x at 0.2 spacings 0.800 / 0.833 -> 0.870 /
# 0.863 (models more than 0.03 below their best 4 / 7 -> 1 / 3); even density unchanged at 0.4 and
# 0.6 spacings. From q > 1 instead (4x 0.935 / 0.943, 30x 0.871 / 0.866) even samples lost 0.003-0.005
# under noise: near creases the 3-D ball holds more surface and q reads up to ~1.2 there.
# 0.8 and 1.3 spacings were worse at 4x and 30x; so was lowering h where q < 1 (30x clean: median
# 0.872 against 0.900) and growing the crease line's h too (0.895).
PLANE_GAP = 1.0
PLANE_GAP_DENSE = 1.2
# An off-plane neighbour must also rise above the tangent plane more steeply than PLANE_RISE degrees
# as seen from the point: a bend gentler than about twice that leaves nothing off the plane (the
# truth's sharp edges are those over 30 degrees; tessellated curved faces bend by 5-25 degrees
# between facets), nor does a curved face nearer than about its radius x tan(8 deg).
# Clean, nine models / 12 held-out parts, median default F1 0.954 / 0.960 -> 0.965 / 0.965, means
# 0.876 / 0.940 -> 0.882 / 0.945 (sharp_sphere 0.772 -> 0.793, fandisk 0.954 -> 0.966, the lathe part
# with 25-degree turns 0.934 -> 0.963; the convex polyhedra's 35-degree creases within 0.003); at a 4x
# density ratio 0.929 / 0.941 -> 0.950 / 0.950. 6 degrees gained less, 10 cost the convex polyhedra
# 0.007-0.011, 14 0.03. Until session 15 it was off under noise (denoised clouds), where at 0.1
# spacings it cost the convex polyhedra 0.006-0.007; with the two-faces estimate, on there too:
# seed-0 samples at 0.1 / 0.2 spacings, medians 0.938 / 0.887 -> 0.933 / 0.881 (nine: the convex
# polyhedra sit at the median and lose 0.005-0.009, crank 0.010) and 0.939 / 0.923 -> 0.943 / 0.924
# (held-out), means 0.866 / 0.833 -> 0.870 / 0.838 and 0.923 / 0.901 -> 0.924 / 0.905
# (sharp_sphere at 0.1 0.748 -> 0.783, within 0.03 of its best now; casting, joint, fandisk,
# rocker-arm +0.003-0.013); over 18 sets (noise along the normal, isotropic, i.i.d., range,
# density ratios) no mean fell by more than 0.001 and models more than 0.03 below their best went
# 25 -> 21; real scans flag less ground (append-bug 4.2% -> 2.9%, hexbin-crop 12.8% -> 11.0%).
PLANE_RISE = 8.0
# Under noise the plane estimate's error follows the crease angle: the denoising rounds creases off
# and the far-face fit sees the far face flatter than it is, so at right angles the crease line falls
# short (fandisk at 0.6 spacings: -0.3 spacings at a true 2), while at gentle ones (30-60 degrees)
# the fit fails the 30-degree test and the nearest off-plane neighbour overshoots by its height over
# the slope (+0.5-0.7). So wherever the far face could be fitted, h moves by PLANE_ANGLE_GAIN x (the
# noise read above 0.1 spacings) per radian of the fitted angle between the planes from 65 degrees
# (fading out below 25; kernels.plane._angle_move). Nine models, 0.2/0.4/0.6/0.8/1.0 spacings:
# median F1 at default parameters 0.862/0.776/0.734/0.636/0.493 -> 0.873/0.817/0.757/0.676/0.559
# (with the Th floor 1.5, plane_threshold), models more than 0.03 below their best threshold
# 1/3/5/6/3 -> 1/1/1/2/2; 0 and 0.1 unchanged. Gentle creases gain most (convex polyhedra at 0.4: 0.78 -> 0.83),
# right angles lose up to 0.01-0.02 at 0.2. Tried: from 0 noise (1.72 x the noise: means -0.010/-0.005 at
# 0.1/0.2), 1.3x, 2.6x above 0.15, no fade (medians +0.01-0.03, but dense curved parts turn into
# features: fandisk at a 10x density ratio and 0.2 spacings 0.897 -> 0.842, with the fade 0.869).
PLANE_ANGLE_GAIN = 2.2
# A point on a crease that the denoising rounded off fits the bisector as its tangent plane, which
# each face leaves at half the crease's angle: below the crease line's 30 degrees at gentle creases,
# so h was the nearest off-plane neighbour's, about tau / tan(half the angle) away on either side
# (42-48 degree creases at 0.4 spacings of noise: median raw h 1.7 spacings on the crease line, 1.5
# at 1-1.5 spacings from it -- h rose towards the crease). Where the far face is a plane too flat
# for the crease line, the nearest off-plane neighbour on the other side has a planar far face too,
# the two meet at over 30 degrees and their intersection line passes within PLANE_TWO_FACES x tau
# of the point along its normal (the apex of the V), h is the in-plane distance to that line
# (kernels.plane._two_faces; the planes fitted to a curved face beyond meet about as far above
# the point as they lie below its tangent plane, tau or more). Nine models / 12 held-out parts
# (seed 0 samples), median default F1, noise along the normal 0.4 / 0.6 spacings: 0.830 / 0.773
# -> 0.856 / 0.801 and 0.893 / 0.852 -> 0.900 / 0.860 (held-out means 0.865 / 0.810 -> 0.872 /
# 0.823, parts more than 0.03 below their best 1 / 2 -> 0 / 1; lathe-1 at 0.4 0.760 -> 0.808, the
# convex polyhedra 0.83 -> 0.86; right angles and curved faces lose up to 0.008: joint 0.904 ->
# 0.896, whose small bores turn partly into features); clean / 0.1 / 0.2 0.965 / 0.937 / 0.880 ->
# 0.966 / 0.938 / 0.887; isotropic 0.2 / 0.4 / 0.6 0.869 / 0.770 / 0.687 -> 0.877 / 0.789 /
# 0.710; i.i.d. samples 0.2 / 0.4 0.767 / 0.656 -> 0.773 / 0.676; range noise 0.15 / 0.3 / 0.5
# 0.920 / 0.874 / 0.824 -> 0.921 / 0.884 / 0.838; density ratios 4x / 10x at 0.2 0.871 / 0.881 ->
# 0.880 / 0.884. Means over those 18 sets never fell. Run wherever a far face was fitted (not only
# where it is too flat) the same within 0.005 at 1.6x the plane stage's time; offsets from the
# tangent plane (not the point) found fewer rounded creases for as many curved-face false positives
# (0.5 x tau: the nine models' 0.4 median 0.845); 0.75 x tau from the point gained 0.005 more in
# the means but cost joint and rocker-arm 0.017-0.019 at 0.4.
PLANE_TWO_FACES = 0.5
# ... and within at least PLANE_TWO_FACES_ROUNDING x sqrt(K + 1) mean spacings on clouds denoised
# with K neighbours. The projection onto each point's K-plane lowers a crease's apex by a sag that
# grows with the K-neighbourhood's radius (~sqrt(K + 1) spacings), not with the noise it leaves:
# on lathe-1 the apex the two faces' planes meet at lay a median 0.33 spacings above the point on
# the crease at 0.2 spacings of noise (K 8; 1.4 tau, so the test failed on 55% of them), 0.47 at
# 0.6 (K 14; 0.9 tau). Over the 18 sets (as above, seed 0): nine-model means summed +0.023,
# held-out +0.063, parts more than 0.03 below their best 21 -> 19; at 0.4 / 0.6 the nine models'
# medians 0.857 / 0.799 -> 0.867 / 0.822 (lathe-1 at 0.6 0.699 -> 0.767, within 0.03 of its best;
# the convex polyhedra +0.01-0.025; joint, rocker-arm -0.010-0.012, casting, fandisk -0.005: more
# of the small bores and fillets turn into features). Clean clouds (K = 0) are unchanged. A fixed
# 0.3 / 0.4 spacings read +0.024 / +0.006 (nine) and +0.052 / +0.089 (held out); 0.08 / 0.12 x
# sqrt(K + 1): +0.019 / +0.016 and +0.036 / +0.087.
PLANE_TWO_FACES_ROUNDING = 0.1
PLANE_ANGLE_NOISE = 0.1
_SIN_MIN = math.sin(math.radians(PLANE_MIN_ANGLE))
# a k_min neighbourhood with b/c <= 0.05 is a line, not a surface: no CAD sample has one (the 1st
# percentile is 0.26); 22% of fullwave.laz (UAV scan lines) and 8% of append-bug.laz do. Nor do
# far faces that spread less and no more than LINE_WIDTH tolerances across fix a plane (session 26):
# on scan-line samples (datasets 'scanlines') the off-plane points beyond a crease often lie on one
# line, and the crease line drawn from any plane through it landed anywhere (a cube on lines 3
# spacings apart: 97 points more than 4 spacings from any edge read h < 1 spacing, now 0). Nine
# models, lines 1.5 / 2 / 3 spacings apart, clean and at 0.2: means +0.012 / +0.013 / +0.017 /
# +0.009 / +0.002 / +0.004 (casting +0.07-0.11 at 1.5-2, joint +0.04 at 2-3; the convex polyhedra
# -0.025 / -0.069 at 3 clean, where planes through one line had read about right); Poisson-disk
# and i.i.d. samples (nine, held out, filleted) unchanged; real scans flag 0-0.5 points less, on
# ground and vegetation (append-bug 5.8% -> 5.5%, MixedConifer 13.9% -> 13.4%, buildings unchanged)
PLANE_MIN_SPREAD = 0.05


# The plane estimate's tolerances take the noise the denoising left as sigma / sqrt(K + 1): what the
# projection leaves of noise drawn independently at every point. Noise correlated over a few
# spacings (a smooth error field, as dense matching leaves in photogrammetric clouds: datasets'
# 'wavy' noise, 5 spacings' wavelength) survives it, and the tolerances then read its bumps as far
# faces (fandisk at 0.4 spacings RMS: 18% of the points more than 8 spacings from any crease
# flagged). So NOISE_LEFT_SAMPLES of the noise sample are read again on the denoised points, by the
# quadric at NOISE_K neighbours (noise_left_values), and the off-plane tolerance follows
# NOISE_LEFT_GAIN x its NOISE_LEFT_QUANTILE quantile (as a sigma) where that is above
# sigma / sqrt(K + 1) (left_tolerances). That quantile over sigma / sqrt(K + 1): 0.49-0.69 for independent noise
# (Poisson-disk and i.i.d. samples of fandisk, crank, casting, rocker-arm at 0.2-0.4 spacings,
# along the normal or a scanner's rays), 1.22-1.30 for the 5-spacing waves at 0.2-0.4. Nine
# models (seed 1, 50k), waves of 5 spacings at 0.2 / 0.3 / 0.4 RMS, median default F1 0.822 /
# 0.670 / 0.551 -> 0.854 / 0.780 / 0.717 (means 0.786 / 0.657 / 0.566 -> 0.811 / 0.755 / 0.704;
# single-scale baseline's best 0.809 / 0.772 / 0.718; crank -0.05, rocker-arm -0.02 to -0.027 at
# 0.2-0.3, their ribs and bends read as roughness; fandisk, block, joint +0.23-0.29 at 0.4);
# Poisson-disk and i.i.d. samples, range and Student-t noise unchanged (within 0.005). With the
# far-face RMS bound lifted too: 0.871 / 0.757 / 0.713 (means 0.808 / 0.747 / 0.690) and rough
# ground passed as far faces (below); the median instead of the 25th percentile (1.2x): 0.4 0.725,
# crank i.i.d. at 0.2 -0.051; the 10th percentile (1.8x): 0.703 (both with the RMS bound lifted).
NOISE_LEFT_QUANTILE = 0.25
NOISE_LEFT_GAIN = 1.5


def uses_plane(params):
    """Whether h is the 'plane' estimate: asked for, or 'auto' with method 'robust' (the paper's
    method keeps the paper's radius)."""
    return params.distance_estimate == "plane" or (
        params.distance_estimate == "auto" and params.method == "robust")


class PlaneTolerance(NamedTuple):
    """Tolerances of the 'plane' distance estimate (input units; see
    :func:`fastfeat.kernels.plane.plane_distance`) and its default threshold."""
    tau: float = 0.0  # off-plane tolerance
    far_radius: float = 0.0  # radius of the far-face fit around the nearest off-plane neighbour
    far_rms: float = 0.0  # largest RMS residual of that fit
    threshold: float = TH_PLANE  # default threshold, in mean spacings (plane_threshold)
    company: float = 0.0  # an off-plane neighbour counts only with another off-plane one this near
    area_r2: float = 0.0  # typical squared distance of the NOISE_K-th neighbour (the plane's fit area)
    angle_gain: float = 0.0  # h moves by this times the crease angle's offset from 65 degrees (per radian)
    gap: float = 0.0  # h grows by this times the local spacing's shortfall where the sampling is denser
    rise: float = 0.0  # off-plane neighbours must rise more steeply than this slope (tangent)
    # where > 0: each point's tau is at least this, and far_rms at least rms_per_sigma, times the
    # noise sigma of its surroundings (LOCAL_NOISE_POOL); 0: one tolerance for the whole cloud
    tau_per_sigma: float = 0.0
    rms_per_sigma: float = 0.0
    two_faces_floor: float = 0.0  # the two-faces apex tolerance's least value (the denoising's sag)
    support_seed: float = 0.0  # raw h at most this marks the zero set (supported_distance; 0: off)
    # a point whose test fired at k_min has h = 0 only where the plane estimate puts a crease within
    # this and within its k_min radius (see FIRST_FIRE_UNITS; 0: always, the paper's rule)
    first_fire: float = 0.0

    @property
    def active(self) -> bool:
        """Whether h is the plane estimate (else the radius)."""
        return self.tau > 0.0

    @property
    def default_threshold(self):
        """The default threshold in mean spacings for :func:`fastfeat.thresholds.resolve_threshold` where h is the
        plane estimate, else None (the radius's)."""
        return self.threshold if self.active else None


def left_tolerances(plane, sigma, k, values):
    """The :class:`PlaneTolerance` ``plane`` of a cloud denoised with ``k`` neighbours at the noise
    ``sigma`` (input units), its off-plane tolerance (``tau``, ``tau_per_sigma``) raised where the
    noise left reads above the ``sigma / sqrt(k + 1)`` it assumes: NOISE_LEFT_GAIN x the square
    root of the NOISE_LEFT_QUANTILE quantile of ``values`` (:func:`fastfeat.noise.noise_left_values` of the noise
    sample; correlated noise), else ``plane`` itself."""
    left = sigma / math.sqrt(k + 1)
    if not (plane.active and values.size and left > 0.0):
        return plane
    lift = NOISE_LEFT_GAIN * math.sqrt(float(np.quantile(values, NOISE_LEFT_QUANTILE))) / left
    if not lift > 1.0:
        return plane
    # the far faces' RMS bound stays: lifted too, it passed rough ground as planes, and crease lines
    # drawn through them flagged more of it (4_6_crop.las ground 3.0% -> 4.4%, 3.2% with tau alone)
    return plane._replace(tau=max(plane.tau, PLANE_Z * left * lift), tau_per_sigma=plane.tau_per_sigma * lift)


def plane_tolerance(spacing, density, sigma, small, k, area_r2, threshold, local, support_seed=0.0, first_fire=0.0):
    """The :class:`PlaneTolerance` of a cloud.

    Parameters
    ----------
    spacing : float
        The sample's mean spacing (input units; > 0).
    density : float
        The spacing an even sample of the cloud's density would have (input units;
        :data:`fastfeat.thresholds.DENSITY_SPACING`).
    sigma : float
        The cloud's noise sigma (input units); the tolerances take what the denoising with ``k``
        neighbours leaves of it, sigma / sqrt(k + 1).
    small : float
        The noise read at NOISE_K_SMALL neighbours, in mean spacings.
    k : int
        Neighbours of the denoising projection (0: not denoised).
    area_r2 : float
        Typical squared distance of the NOISE_K-th neighbour (input units squared).
    threshold : float
        Default threshold in mean spacings (:func:`fastfeat.thresholds.plane_threshold`).
    local : bool
        Whether the tolerances follow each point's surrounding noise (less what the denoising
        removed, as for ``sigma``).
    support_seed, first_fire : float, optional
        The zero-set seed and the first-k rule's reach (input units;
        :func:`fastfeat.support.support_lengths`; default 0: off).
    """
    shrink = 1.0 / math.sqrt(k + 1) if k else 1.0
    left = sigma * shrink
    plane = PlaneTolerance(max(PLANE_TOL * spacing, PLANE_Z * left),
                           PLANE_FAR_RADIUS * max(spacing, density),
                           max(PLANE_FAR_RMS * spacing, PLANE_FAR_Z * left), threshold,
                           PLANE_COMPANY * spacing, area_r2,
                           PLANE_ANGLE_GAIN * max(0.0, small - PLANE_ANGLE_NOISE) * spacing,
                           PLANE_GAP * spacing, math.tan(math.radians(PLANE_RISE)),
                           two_faces_floor=PLANE_TWO_FACES_ROUNDING * math.sqrt(k + 1) * spacing if k else 0.0,
                           support_seed=support_seed, first_fire=first_fire)
    if local and plane.active:
        plane = plane._replace(tau_per_sigma=PLANE_Z * shrink, rms_per_sigma=PLANE_FAR_Z * shrink)
    return plane


def plane_distances(spts, q, idx, d2, cnt, params, plane, area_k, out, disp=None, local_var=None):
    """The plane estimate of h (input units) for the rows ``q`` / ``idx`` / ``d2`` / ``cnt``, into
    ``out``, with the tolerances ``plane`` (:func:`fastfeat.kernels.plane.plane_distance`; its
    ``area_r2`` read at the ``area_k``-th neighbour): of the points moved by ``disp`` (float32
    displacements; None: as given), the tolerances following the per-point noise variance
    ``local_var`` where ``plane.tau_per_sigma`` > 0."""
    plane_distance(spts, q, idx, d2, cnt, params.k_min, params.k_max, plane.tau, plane.far_radius,
                   plane.far_rms, _SIN_MIN, PLANE_MIN_SPREAD, out, disp, plane.company,
                   plane.area_r2, area_k, PLANE_DENSE, plane.angle_gain,
                   plane.gap, PLANE_GAP_DENSE, plane.rise,
                   local_var if plane.tau_per_sigma > 0.0 else None, LOCAL_NOISE_POOL,
                   plane.tau_per_sigma, plane.rms_per_sigma, PLANE_TWO_FACES, plane.two_faces_floor,
                   PLANE_TRIM, BOUNDARY_REACH if params.open_boundaries else 0.0)
