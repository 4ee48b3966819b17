"""Key-frame selection (robot_runtime.perception.keyframes)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from robot_runtime.config.keyframes import KeyframesConfig
from robot_runtime.perception.keyframes import (
    MAX_REMEMBERED_TRACKS,
    KeyframeSelector,
    describe_region,
    overlap_fractions,
    sharpness,
)
from tdsp_core.types import Frame, TrackedBox

WIDTH, HEIGHT = 640, 480


def textured_frame(index: int = 0, t: float = 0.0, blur: int = 0) -> Frame:
    rng = np.random.default_rng(5)
    image = rng.integers(0, 255, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    image = cv2.resize(cv2.resize(image, (WIDTH // 4, HEIGHT // 4)), (WIDTH, HEIGHT),
                       interpolation=cv2.INTER_NEAREST)  # 4 px blocks: strong edges
    if blur:
        image = cv2.GaussianBlur(image, (0, 0), blur)
    return Frame(image, t, index)


def track(track_id: int, box: tuple[float, float, float, float], score: float = 0.9,
          state: str = "confirmed") -> TrackedBox:
    return TrackedBox(track_id, box, score, state, hits=5, age_frames=5)


PERSON = (100.0, 100.0, 160.0, 300.0)  # 200 px tall, well inside the frame


def test_a_good_view_is_queued_with_its_pixels() -> None:
    selector = KeyframeSelector(KeyframesConfig())
    frame = textured_frame(index=7, t=0.7)
    selector.offer(frame, [track(3, PERSON)])
    crop = selector.take()
    assert crop is not None and (crop.track_id, crop.frame, crop.t) == (3, 7, 0.7)
    # The box and a tenth of its height below it (the feet a detector's box often misses).
    assert crop.image.shape == (220, 60, 3)
    assert np.array_equal(crop.image, frame.image[100:320, 100:160])
    assert 0.0 < crop.quality <= 0.9
    assert selector.take() is None
    assert (selector.stats.queued, selector.stats.taken) == (1, 1)


def test_the_describer_s_region_is_the_box_grown_below_and_clipped_to_the_frame() -> None:
    assert describe_region((100.4, 100.0, 160.0, 300.0), (480, 640, 3), 0.1) == (100, 100, 160, 320)
    assert describe_region((100.0, 100.0, 160.0, 300.0), (480, 640, 3), 0.0) == (100, 100, 160, 300)
    assert describe_region((-5.0, 300.0, 60.0, 460.0), (480, 640, 3), 0.25) == (0, 300, 60, 480)


def test_the_bottom_margin_does_not_change_the_view_s_quality() -> None:
    """Quality is the box's: a strip of floor below it must not make a view look better."""
    crops = []
    for margin in (0.0, 0.3):
        selector = KeyframeSelector(KeyframesConfig(bottom_margin=margin))
        selector.offer(textured_frame(), [track(3, PERSON)])
        crops.append(selector.take())
    assert crops[0] is not None and crops[1] is not None
    assert crops[1].image.shape[0] == 260 and crops[0].image.shape[0] == 200
    assert crops[0].quality == crops[1].quality


def test_a_crop_carries_its_frame_s_other_tracks_and_the_tracker_hint() -> None:
    """What the identity thread needs of the camera side travels on the crop: the frame's
    other tracks (cannot-links, even for an unconfirmed or lost one) and the continuation hint."""
    selector = KeyframeSelector(KeyframesConfig())
    hinted = TrackedBox(3, PERSON, 0.9, "confirmed", hits=5, age_frames=5, predecessor=1)
    selector.offer(textured_frame(index=4), [hinted, track(8, (400, 100, 460, 300), state="lost"),
                                             track(9, (250, 100, 310, 300))])
    crops = {crop.track_id: crop for crop in iter(selector.take, None)}
    assert set(crops) == {3, 9}
    assert crops[3].co_visible == {8, 9} and crops[3].predecessor == 1
    assert crops[9].co_visible == {3, 8} and crops[9].predecessor is None


@pytest.mark.parametrize(
    ("tracks", "counter"),
    [
        ([track(1, (100, 100, 130, 170))], "too_small"),  # 70 px < 80 px
        ([track(1, (0, 100, 60, 300))], "cut_by_edge"),
        ([track(1, (100, 300, 160, 480))], "cut_by_edge"),
        ([track(1, PERSON), track(2, (110, 110, 170, 310))], "occluded"),
    ],
)
def test_poor_views_are_rejected_and_counted(tracks: list[TrackedBox], counter: str) -> None:
    selector = KeyframeSelector(KeyframesConfig())
    selector.offer(textured_frame(), tracks)
    assert len(selector) == 0
    assert getattr(selector.stats, counter) == len(tracks)


def test_only_confirmed_tracks_are_candidates_but_all_occlude() -> None:
    selector = KeyframeSelector(KeyframesConfig())
    lost = track(2, (105, 100, 165, 300), state="lost")
    selector.offer(textured_frame(), [track(1, PERSON), lost])
    assert len(selector) == 0 and selector.stats.occluded == 1 and selector.stats.offered == 1


def test_untracked_detections_occlude_but_the_track_itself_does_not() -> None:
    selector = KeyframeSelector(KeyframesConfig())
    itself = (101.0, 102.0, 161.0, 298.0)  # the detection the track was updated with
    selector.offer(textured_frame(), [track(1, PERSON)], occluders=[itself])
    assert len(selector) == 1
    selector = KeyframeSelector(KeyframesConfig())
    passer_by = (120.0, 90.0, 190.0, 310.0)  # a person the tracker has not confirmed yet
    selector.offer(textured_frame(), [track(1, PERSON)], occluders=[itself, passer_by])
    assert len(selector) == 0 and selector.stats.occluded == 1


def test_a_track_is_described_once_per_interval() -> None:
    selector = KeyframeSelector(KeyframesConfig(interval_s=2.0))
    taken = []
    for k in range(50):  # 5 s at 10 fps, the describer keeps up
        selector.offer(textured_frame(k, k / 10), [track(1, PERSON)])
        crop = selector.take()
        if crop is not None:
            taken.append(crop.t)
    assert taken == pytest.approx([0.0, 2.0, 4.0])


def test_a_clearly_better_view_is_described_sooner() -> None:
    selector = KeyframeSelector(KeyframesConfig(interval_s=10.0, better_view=1.3))
    selector.offer(textured_frame(0, 0.0), [track(1, PERSON, score=0.4)])
    assert selector.take() is not None
    selector.offer(textured_frame(1, 0.1), [track(1, PERSON, score=0.45)])  # only a bit better
    assert selector.take() is None
    selector.offer(textured_frame(2, 0.2), [track(1, PERSON, score=0.9)])
    crop = selector.take()
    assert crop is not None and crop.frame == 2


def test_a_waiting_crop_is_replaced_by_a_better_view() -> None:
    selector = KeyframeSelector(KeyframesConfig())
    selector.offer(textured_frame(0, 0.0, blur=3), [track(1, PERSON)])
    selector.offer(textured_frame(1, 0.1), [track(1, PERSON)])
    selector.offer(textured_frame(2, 0.2, blur=3), [track(1, PERSON)])
    assert len(selector) == 1 and selector.stats.replaced == 1
    crop = selector.take()
    assert crop is not None and crop.frame == 1


def test_a_full_queue_drops_the_least_useful_crop_and_counts() -> None:
    selector = KeyframeSelector(KeyframesConfig(queue_size=3))
    frame = textured_frame()
    boxes = [(20 + 120 * i, 100.0, 80 + 120 * i, 300.0) for i in range(5)]
    scores = [0.5, 0.9, 0.6, 0.3, 0.8]
    tracks = [track(i, box, s) for i, (box, s) in enumerate(zip(boxes, scores, strict=True))]
    selector.offer(frame, tracks)
    assert len(selector) == 3
    assert selector.stats.dropped == 2
    taken = [selector.take() for _ in range(3)]
    assert [crop.track_id for crop in taken if crop] == [1, 2, 4]  # queue order, best three


def test_sharpness_and_overlap_measures() -> None:
    frame = textured_frame()
    crop = frame.image[100:300, 100:160]
    blurred = cv2.GaussianBlur(crop, (0, 0), 3)
    assert sharpness(crop) > 3 * sharpness(blurred)
    fractions = overlap_fractions(np.array([[0, 0, 10, 10], [5, 0, 15, 10], [100, 100, 110, 110]]))
    assert fractions == pytest.approx([0.5, 0.5, 0.0])


def test_remembered_tracks_are_bounded() -> None:
    selector = KeyframeSelector(KeyframesConfig(interval_s=0.0))
    frame = textured_frame()
    for track_id in range(MAX_REMEMBERED_TRACKS + 500):
        selector.offer(frame, [track(track_id, PERSON)])
        assert selector.take() is not None
    assert len(selector._described) == MAX_REMEMBERED_TRACKS
