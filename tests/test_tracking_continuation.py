"""A new track's predecessor hint (tracking.continuation, through the tracker)."""

from __future__ import annotations

from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.tracking import Tracker
from robot_runtime.perception.tracking.continuation import MAX_ENDED, MAX_LINKS
from tdsp_core.types import Detection

FPS = 2.5  # the HIL camera's rate: BoT-SORT's lost buffer is 2 frames here
ON = TrackerConfig(continue_s=3.0)  # off by default


def person(x: float, h: float = 150.0) -> Detection:
    return Detection((x, 100.0, x + 0.4 * h, 100.0 + h), 0.9)


def feed(tracker: Tracker, frames: list[list[Detection]], start: int = 0) -> list[set[int]]:
    """Track ids confirmed in each frame."""
    return [{box.track_id for box in tracker.update(detections, k / FPS)}
            for k, detections in enumerate(frames, start=start)]


def walk_gap_walk(gap: int, step: float = 12.0, after: float = 0.0) -> list[list[Detection]]:
    """One person walking right, unseen for ``gap`` frames, then seen again where the walk
    takes them (plus ``after`` px)."""
    frames = [[person(100 + step * k)] for k in range(6)]
    frames += [[] for _ in range(gap)]
    frames += [[person(100 + step * k + after)] for k in range(6 + gap, 12 + gap)]
    return frames


def test_a_person_missed_beyond_the_lost_buffer_continues_their_track() -> None:
    tracker = Tracker(ON, FPS)
    ids = feed(tracker, walk_gap_walk(gap=4))
    assert ids[0] == {1} and ids[-1] == {2}  # the stock tracker starts a new track ...
    assert tracker.predecessor(2) == 1  # ... and says which one it continues
    assert tracker.predecessor(1) is None and tracker.stats.continued == 1
    (output,) = tracker.update([person(100 + 12.0 * 16)], 16 / FPS)
    assert (output.track_id, output.predecessor) == (2, 1)  # the hint travels on the box


def test_no_hint_when_off_too_late_or_too_far() -> None:
    off = Tracker(TrackerConfig(), FPS)
    feed(off, walk_gap_walk(gap=4))
    assert off.predecessor(2) is None
    late = Tracker(TrackerConfig(continue_s=2.0), FPS)  # 5 frames; the gap is 9
    feed(late, walk_gap_walk(gap=9))
    assert late.predecessor(2) is None
    far = Tracker(ON, FPS)
    feed(far, walk_gap_walk(gap=4, after=300.0))  # two box heights off the walk
    assert far.predecessor(2) is None


def test_no_hint_between_two_equally_near_candidates() -> None:
    tracker = Tracker(ON, FPS)
    frames = [[person(100), person(240)] for _ in range(4)] + [[] for _ in range(4)]
    frames += [[person(170)] for _ in range(4)]  # halfway between where the two were
    feed(tracker, frames)
    assert tracker.predecessor(3) is None


def test_a_track_seen_beside_the_new_one_is_never_its_predecessor() -> None:
    tracker = Tracker(ON, FPS)
    frames = [[person(100)] for _ in range(4)]
    frames += [[person(100), person(130, h=140)]]  # a second person appears next to the first
    frames += [[person(130, h=140)] for _ in range(4)]
    feed(tracker, frames)
    assert tracker.predecessor(2) is None


def test_hints_and_candidates_stay_bounded() -> None:
    tracker = Tracker(TrackerConfig(continue_s=60.0), FPS)
    frame = 0
    for k in range(MAX_LINKS + 200):  # a short track at a new place, again and again
        x = 50.0 + (k % 40) * 15.0
        for _ in range(2):
            tracker.update([person(x)], frame / FPS)
            frame += 1
        tracker.update([], frame / FPS)
        frame += 1
    assert len(tracker.continuations) <= MAX_ENDED
    assert tracker.continuations.hint_count() <= MAX_LINKS
