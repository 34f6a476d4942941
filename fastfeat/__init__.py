"""fastfeat: sharp features on 3-D point clouds by growing-neighbourhood PCA.

Implements "distance based feature detection on 3D point sets": for every
point, the radius of the smallest k-neighbourhood that reaches a feature is a
distance-to-feature function; it is bilaterally filtered and thresholded.

The public API is a handful of plain functions over numpy arrays::

    import fastfeat
    res = fastfeat.detect(points)          # FeatureResult
    res.is_feature, res.distance, res.filtered, res.k_stop, res.normal
    res.feature_type == fastfeat.FEATURE_TYPES["scatter"]   # vegetation-like points
    lines = fastfeat.feature_lines(points, res.is_feature, res.spacing)   # polylines
"""
from fastfeat.pipeline import detect, distance_field
from fastfeat.filtering import bilateral_filter
from fastfeat.thresholds import extract_features, resolve_threshold
from fastfeat.eigenfeatures import FEATURE_TYPES, surface_variation
from fastfeat.knn import neighbors
from fastfeat.duplicates import NearDuplicateWarning, merge_duplicates
from fastfeat.thinning import ScanLineWarning, scan_line_gap, thin
from fastfeat.lines import FeatureLines, feature_lines, write_lines
from fastfeat.params import Parameters
from fastfeat.result import DistanceField, FeatureResult
from fastfeat.jitcache import lock_kernel_caches

lock_kernel_caches()  # processes compiling at once must not corrupt the shared kernel cache

__version__ = "0.1.0"

__all__ = [
    "detect", "distance_field", "bilateral_filter", "extract_features", "resolve_threshold",
    "neighbors", "merge_duplicates", "NearDuplicateWarning", "thin", "scan_line_gap", "ScanLineWarning",
    "surface_variation", "feature_lines", "write_lines", "FeatureLines", "Parameters",
    "FeatureResult", "DistanceField", "FEATURE_TYPES",
    "__version__",
]
