import numpy as np
import pytest

from fastfeat.metrics import best_threshold, distance_rmse, f1_score, mask_scores


def test_mask_scores_against_hand_counts():
    m = np.array([1, 1, 0, 0, 1, 0], bool)
    t = np.array([1, 0, 1, 0, 1, 0], bool)
    s = mask_scores(m, t)
    assert (s["tp"], s["fp"], s["fn"], s["tn"]) == (2, 1, 1, 2)
    assert s["precision"] == pytest.approx(2 / 3) and s["recall"] == pytest.approx(2 / 3)
    assert s["f1"] == pytest.approx(2 / 3)
    assert s["mcc"] == pytest.approx((2 * 2 - 1 * 1) / np.sqrt(3 * 3 * 3 * 3))
    assert f1_score(np.zeros(3, bool), np.zeros(3, bool)) == 1.0
    with pytest.raises(ValueError, match="length"):
        mask_scores(m, t[:3])


def test_best_threshold_finds_the_separating_value():
    v = np.array([0.0, 0.1, 0.2, 0.9, 1.0, np.nan])
    t = np.array([1, 1, 1, 0, 0, 0], bool)
    f1, th = best_threshold(v, t, thresholds=[0.05, 0.2, 0.95])
    assert f1 == 1.0 and th == 0.2


def test_distance_rmse_truncates():
    est = np.array([-5.0, 1.0, 2.0, 50.0])
    true = np.array([0.0, 1.5, 2.0, 30.0])
    assert distance_rmse(est, true, cap=10.0) == pytest.approx(np.sqrt((0 + 0.25 + 0) / 3))


def test_distance_rmse_per_point_cap():
    est = np.array([3.0, 1.0, 9.0])
    true = np.array([2.0, 1.5, 8.0])
    # the last point is beyond its own cap (5) and does not count; the first is clipped to its cap 2.5
    assert distance_rmse(est, true, cap=np.array([2.5, 10.0, 5.0])) == pytest.approx(np.sqrt((0.25 + 0.25) / 2))
