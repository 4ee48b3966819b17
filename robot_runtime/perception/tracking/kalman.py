"""BoT-SORT's constant-velocity Kalman filter on boxes, as pure batched functions.

The 8-dimensional state space ``x, y, w, h, vx, vy, vw, vh`` holds the box centre ``(x, y)``,
its width ``w`` and height ``h`` [px] and their velocities [px/frame]. Motion is
constant-velocity with one step per frame; the measurement is ``(x, y, w, h)``. Process and
measurement noise scale with the box size (BoT-SORT's ``kalman_filter.py``, which, unlike
ByteTrack's aspect-ratio filter, tracks width directly), so a near person and a far person get
the same relative uncertainty.

Every function works on a batch: ``means`` is ``(N, 8)``, ``covariances`` is ``(N, 8, 8)`` and
measurements are ``(N, 4)``, so a frame with 50 tracks costs a handful of numpy calls instead of
50 Python loops. Pure: numpy only, inputs are never modified.
"""

from __future__ import annotations

import numpy as np

#: Process/measurement noise of the position terms, relative to the box size.
STD_WEIGHT_POSITION = 1.0 / 20
#: Process noise of the velocity terms, relative to the box size [1/frame].
STD_WEIGHT_VELOCITY = 1.0 / 160

_NDIM = 4
#: Constant-velocity transition: position += velocity (one frame).
MOTION_MATRIX = np.eye(2 * _NDIM)
MOTION_MATRIX[:_NDIM, _NDIM:] = np.eye(_NDIM)
#: Observation: the measurement is the first four state terms.
UPDATE_MATRIX = np.eye(_NDIM, 2 * _NDIM)


def _size_terms(sizes: np.ndarray) -> np.ndarray:
    """``(N, 4)`` = ``(w, h, w, h)`` from ``(N, 2)`` widths and heights, used to scale noise."""
    return np.concatenate([sizes, sizes], axis=1)


def initiate(measurements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start tracks from unassociated measurements.

    Args:
        measurements: ``(N, 4)`` boxes as centre x, centre y, width, height [px].

    Returns:
        ``(means, covariances)``: ``(N, 8)`` with zero velocity and ``(N, 8, 8)`` diagonal.
    """
    measurements = np.asarray(measurements, dtype=np.float64).reshape(-1, _NDIM)
    means = np.concatenate([measurements, np.zeros_like(measurements)], axis=1)
    size = _size_terms(measurements[:, 2:4])
    std = np.concatenate([2 * STD_WEIGHT_POSITION * size, 10 * STD_WEIGHT_VELOCITY * size], axis=1)
    covariances = np.zeros((len(means), 2 * _NDIM, 2 * _NDIM))
    index = np.arange(2 * _NDIM)
    covariances[:, index, index] = std**2
    return means, covariances


def predict(means: np.ndarray, covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One frame of constant-velocity motion.

    Args:
        means: ``(N, 8)`` states.
        covariances: ``(N, 8, 8)`` state covariances.

    Returns:
        The predicted ``(means, covariances)``, same shapes.
    """
    size = _size_terms(means[:, 2:4])
    std = np.concatenate([STD_WEIGHT_POSITION * size, STD_WEIGHT_VELOCITY * size], axis=1)
    predicted_means = means @ MOTION_MATRIX.T
    predicted = MOTION_MATRIX @ covariances @ MOTION_MATRIX.T
    index = np.arange(2 * _NDIM)
    predicted[:, index, index] += std**2
    return predicted_means, predicted


def project(means: np.ndarray, covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The state distribution seen in measurement space.

    Returns:
        ``(N, 4)`` projected means and ``(N, 4, 4)`` innovation covariances (with the
        size-scaled measurement noise added).
    """
    std = STD_WEIGHT_POSITION * _size_terms(means[:, 2:4])
    projected = covariances[:, :_NDIM, :_NDIM].copy()
    index = np.arange(_NDIM)
    projected[:, index, index] += std**2
    return means[:, :_NDIM].copy(), projected


def update(
    means: np.ndarray, covariances: np.ndarray, measurements: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Correct predicted states with associated measurements.

    Args:
        means: ``(N, 8)`` predicted states.
        covariances: ``(N, 8, 8)`` predicted covariances.
        measurements: ``(N, 4)`` centre x, centre y, width, height [px], one per state.

    Returns:
        The corrected ``(means, covariances)``.
    """
    measurements = np.asarray(measurements, dtype=np.float64).reshape(-1, _NDIM)
    projected_means, innovation_cov = project(means, covariances)
    # Kalman gain K = P H^T S^-1, computed as solve(S, H P)^T (S symmetric).
    cross = covariances[:, :, :_NDIM]  # P H^T, (N, 8, 4)
    gain = np.linalg.solve(innovation_cov, np.transpose(cross, (0, 2, 1))).transpose(0, 2, 1)
    innovation = measurements - projected_means
    new_means = means + np.einsum("nij,nj->ni", gain, innovation)
    new_covariances = covariances - gain @ innovation_cov @ np.transpose(gain, (0, 2, 1))
    return new_means, new_covariances


def warp(
    means: np.ndarray, covariances: np.ndarray, affine: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Move states into the current camera frame after the camera moved (CMC).

    The centre follows the full 2x3 affine; width and height (and their velocities) scale by the
    affine's isotropic scale ``sqrt(|det A|)``; the centre velocity is rotated by the linear part.
    (BoT-SORT applies the 2x2 part to ``(w, h)`` as if it were a point, which shears boxes when
    the camera rolls; scaling is what a box extent does under a similarity.)

    Args:
        means: ``(N, 8)`` states.
        covariances: ``(N, 8, 8)`` covariances.
        affine: ``(2, 3)`` map from previous-frame to current-frame pixels.

    Returns:
        The warped ``(means, covariances)``.
    """
    linear = np.asarray(affine[:, :2], dtype=np.float64)
    shift = np.asarray(affine[:, 2], dtype=np.float64)
    scale = float(np.sqrt(abs(np.linalg.det(linear))))
    transform = np.zeros((2 * _NDIM, 2 * _NDIM))
    transform[0:2, 0:2] = linear
    transform[4:6, 4:6] = linear
    transform[2, 2] = transform[3, 3] = transform[6, 6] = transform[7, 7] = scale
    new_means = means @ transform.T
    new_means[:, 0:2] += shift
    new_covariances = transform @ covariances @ transform.T
    return new_means, new_covariances


def xyxy_to_xywh(boxes: np.ndarray) -> np.ndarray:
    """``(N, 4)`` corner boxes to centre x, centre y, width, height."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    sizes = boxes[:, 2:4] - boxes[:, 0:2]
    return np.concatenate([boxes[:, 0:2] + sizes / 2, sizes], axis=1)


def xywh_to_xyxy(boxes: np.ndarray) -> np.ndarray:
    """``(N, 4)`` centre x, centre y, width, height to corner boxes."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    half = boxes[:, 2:4] / 2
    return np.concatenate([boxes[:, 0:2] - half, boxes[:, 0:2] + half], axis=1)
