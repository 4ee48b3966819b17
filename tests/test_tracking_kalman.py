"""The batched box Kalman filter (robot_runtime.perception.tracking.kalman)."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime.perception.tracking import kalman


def test_initiate_starts_still_with_size_scaled_uncertainty() -> None:
    means, covariances = kalman.initiate(np.array([[100.0, 50.0, 40.0, 100.0]]))
    assert means.shape == (1, 8) and covariances.shape == (1, 8, 8)
    assert np.allclose(means[0], [100, 50, 40, 100, 0, 0, 0, 0])
    variances = np.diag(covariances[0])
    assert variances[1] > variances[0]  # taller than wide: more vertical position uncertainty
    assert np.count_nonzero(covariances[0] - np.diag(variances)) == 0


def test_predict_moves_by_velocity_and_grows_uncertainty() -> None:
    means, covariances = kalman.initiate(np.array([[100.0, 50.0, 40.0, 100.0]]))
    means[0, 4:6] = [3.0, -2.0]
    predicted, predicted_cov = kalman.predict(means, covariances)
    assert np.allclose(predicted[0, :4], [103, 48, 40, 100])
    assert np.all(np.diag(predicted_cov[0]) > np.diag(covariances[0]))
    assert means[0, 0] == 100.0  # inputs untouched


def test_update_pulls_towards_the_measurement_and_shrinks_uncertainty() -> None:
    means, covariances = kalman.predict(*kalman.initiate(np.array([[100.0, 50.0, 40.0, 100.0]])))
    updated, updated_cov = kalman.update(means, covariances, np.array([[110.0, 50.0, 40.0, 100.0]]))
    assert 100.0 < updated[0, 0] < 110.0
    assert updated[0, 4] > 0  # it learns the motion
    assert np.all(np.diag(updated_cov[0])[:4] < np.diag(covariances[0])[:4])
    assert np.allclose(updated_cov[0], updated_cov[0].T)
    assert np.all(np.linalg.eigvalsh(updated_cov[0]) > 0)


def test_constant_velocity_target_is_learned() -> None:
    means, covariances = kalman.initiate(np.array([[0.0, 0.0, 30.0, 80.0]]))
    for step in range(1, 40):
        means, covariances = kalman.predict(means, covariances)
        means, covariances = kalman.update(
            means, covariances, np.array([[4.0 * step, 1.0 * step, 30.0, 80.0]])
        )
    assert means[0, 4] == pytest.approx(4.0, abs=0.05)
    assert means[0, 5] == pytest.approx(1.0, abs=0.05)


def test_batch_equals_rows_one_at_a_time() -> None:
    rng = np.random.default_rng(3)
    boxes = np.column_stack([rng.uniform(0, 600, 5), rng.uniform(0, 400, 5),
                             rng.uniform(10, 60, 5), rng.uniform(40, 200, 5)])
    means, covariances = kalman.predict(*kalman.initiate(boxes))
    measured = boxes + rng.normal(0, 2, boxes.shape)
    batch_means, batch_cov = kalman.update(means, covariances, measured)
    for i in range(5):
        one_mean, one_cov = kalman.update(means[i:i + 1], covariances[i:i + 1], measured[i:i + 1])
        assert np.allclose(one_mean[0], batch_means[i])
        assert np.allclose(one_cov[0], batch_cov[i])


def test_warp_moves_centres_and_scales_sizes() -> None:
    means, covariances = kalman.initiate(np.array([[100.0, 50.0, 40.0, 100.0]]))
    shift = np.array([[1.0, 0.0, -30.0], [0.0, 1.0, 5.0]])
    moved, _ = kalman.warp(means, covariances, shift)
    assert np.allclose(moved[0, :4], [70, 55, 40, 100])
    zoom = np.array([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    zoomed, zoomed_cov = kalman.warp(means, covariances, zoom)
    assert np.allclose(zoomed[0, :4], [200, 100, 80, 200])
    assert np.allclose(np.diag(zoomed_cov[0]), 4 * np.diag(covariances[0]))


@pytest.mark.parametrize("box", [[0, 0, 10, 20], [-5.5, 3.0, 40.0, 90.25]])
def test_box_conversions_round_trip(box: list[float]) -> None:
    xyxy = np.array([box])
    assert np.allclose(kalman.xywh_to_xyxy(kalman.xyxy_to_xywh(xyxy)), xyxy)
