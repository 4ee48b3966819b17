"""The tracking stage: CMC and colour cue wired around the tracker by ``[tracker]``."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.cmc import SparseFlowCMC, identity, yaw_shift
from robot_runtime.perception.tracking_stage import TrackingStage
from tdsp_core.errors import InputError
from tdsp_core.types import Detection, Frame


@pytest.fixture(scope="module")
def scene() -> np.ndarray:
    """A wide textured 'hall' the camera pans over."""
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 255, (60, 200, 3), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(texture, (2000, 480), interpolation=cv2.INTER_NEAREST),
                            (0, 0), 1.0)


def view(scene: np.ndarray, pan_px: int) -> np.ndarray:
    return np.ascontiguousarray(scene[:, pan_px:pan_px + 640])


def test_sparse_flow_recovers_a_pan(scene: np.ndarray) -> None:
    cmc = SparseFlowCMC(max_corners=150)
    assert np.allclose(cmc.estimate(view(scene, 100)), identity())  # first frame
    warp = cmc.estimate(view(scene, 137))  # camera turned: the image moves 37 px left
    assert warp[0, 2] == pytest.approx(-37.0, abs=0.5)
    assert warp[1, 2] == pytest.approx(0.0, abs=0.5)
    assert np.allclose(warp[:, :2], np.eye(2), atol=0.01)
    assert (cmc.stats.frames, cmc.stats.estimated) == (2, 1)


def test_a_featureless_view_falls_back_to_identity() -> None:
    cmc = SparseFlowCMC()
    flat = np.full((480, 640, 3), 128, np.uint8)
    cmc.estimate(flat)
    assert np.allclose(cmc.estimate(flat), identity())
    assert cmc.stats.estimated == 0


def test_cmc_rejects_bad_images_and_settings() -> None:
    with pytest.raises(InputError):
        SparseFlowCMC().estimate(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(InputError):
        SparseFlowCMC(max_corners=2)


def test_the_stage_keeps_ids_through_a_fast_pan(scene: np.ndarray) -> None:
    """Two people standing still while the robot turns 45 px a frame (more than a box width)."""
    people = [(900.0, 150.0, 935.0, 330.0), (955.0, 160.0, 990.0, 340.0)]
    stages = {
        "sparse": TrackingStage(TrackerConfig(cmc="sparse", appearance=True), fps=10.0),
        "off": TrackingStage(TrackerConfig(cmc="off"), fps=10.0),
    }
    assert stages["off"].cmc is None and stages["sparse"].cmc is not None
    for k in range(12):
        pan = 400 + 45 * k
        image = view(scene, pan)
        detections = [Detection((x1 - pan, y1, x2 - pan, y2), 0.9) for x1, y1, x2, y2 in people]
        for stage in stages.values():
            stage.step(Frame(image, k / 10.0, k), detections)
    assert stages["sparse"].tracker.stats.started == 2
    assert stages["off"].tracker.stats.started > 2


def test_a_turn_too_fast_for_the_flow_is_found_from_the_odometry(scene: np.ndarray) -> None:
    """190 px a frame (0.8 rad/s at 2.5 frames/s, 58 deg camera): the flow alone misses it;
    started from the shift the odometry predicts (off by 5 px) it finds it exactly."""
    alone, helped = SparseFlowCMC(), SparseFlowCMC()
    for cmc in (alone, helped):
        cmc.estimate(view(scene, 300))
    assert alone.estimate(view(scene, 490))[0, 2] == pytest.approx(0.0, abs=5.0)  # missed
    warp = helped.estimate(view(scene, 490), shift=-185.0)
    assert warp[0, 2] == pytest.approx(-190.0, abs=1.0)
    assert helped.stats.estimated == 1 and helped.stats.predicted == 0


def test_odometry_that_lags_does_not_fake_a_turn(scene: np.ndarray) -> None:
    """The turn has ended but the odometry still says 190 px: the flow alone is tried next."""
    cmc = SparseFlowCMC()
    cmc.estimate(view(scene, 300))
    warp = cmc.estimate(view(scene, 302), shift=-190.0)
    assert warp[0, 2] == pytest.approx(-2.0, abs=0.5)


def test_the_predicted_shift_stands_in_when_nothing_fits() -> None:
    cmc = SparseFlowCMC()
    flat = np.full((480, 640, 3), 128, np.uint8)
    cmc.estimate(flat)
    warp = cmc.estimate(flat, shift=-50.0)
    assert warp[0, 2] == -50.0 and np.allclose(warp[:, :2], np.eye(2))
    assert (cmc.stats.predicted, cmc.stats.fallbacks) == (1, 0)


def test_yaw_shift() -> None:
    focal = 320.0 / np.tan(np.radians(29.0))
    assert yaw_shift(0.32, 640, 58.0) == pytest.approx(focal * np.tan(0.32))  # left: right
    assert yaw_shift(-0.32, 640, 58.0) == pytest.approx(-focal * np.tan(0.32))
    assert yaw_shift(np.radians(90.0), 640, 58.0) is None  # an odometry reset, not a turn
    assert yaw_shift(float("nan"), 640, 58.0) is None


def test_the_stage_keeps_ids_through_a_turn_with_odometry(scene: np.ndarray) -> None:
    """Two people standing still while the robot turns 190 px a frame; the base's heading is
    given to one stage (wrapped through +-pi, as odometry is), not to the other."""
    people = [(820.0, 150.0, 870.0, 330.0), (880.0, 160.0, 930.0, 340.0)]
    focal = 320.0 / np.tan(np.radians(30.0))
    step = -float(np.arctan(190.0 / focal))  # turning right: the scene moves left
    stages = {yaw: TrackingStage(TrackerConfig(), fps=2.5, hfov_deg=60.0) for yaw in (True, False)}
    for k in range(3):
        pan = 300 + 190 * k
        detections = [Detection((x1 - pan, y1, x2 - pan, y2), 0.9) for x1, y1, x2, y2 in people]
        heading = float(np.remainder(3.0 + step * k + np.pi, 2 * np.pi) - np.pi)
        for with_yaw, stage in stages.items():
            stage.step(Frame(view(scene, pan), k / 2.5, k), detections,
                       heading if with_yaw else None)
    assert stages[True].tracker.stats.started == 2
    assert stages[False].tracker.stats.started > 2
