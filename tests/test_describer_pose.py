"""Body parts from keypoints + person mask, the slot decisions on them, and the LiteRT pose model
on real crops (vtest.avi)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.evaluation.real_set import load_real_set
from hil.evaluation.slot_scores import TARGET_SLOTS, SlotScores
from robot_runtime.perception import colors
from robot_runtime.perception.body_parts import (
    LEFT_ANKLE,
    LEFT_HIP,
    LEFT_SHOULDER,
    NOSE,
    RIGHT_ANKLE,
    RIGHT_HIP,
    RIGHT_SHOULDER,
    Pose,
    part_masks,
)
from robot_runtime.perception.describers import AttributeDescriber
from robot_runtime.perception.describers.seen import Crop, measure
from robot_runtime.perception.pose import LiteRtPose
from tests.conftest import TESTDATA

#: A standing person, front view, in a 200 x 80 crop: (x, y) of the 33 BlazePose keypoints.
STANDING = {
    0: (40, 18), 2: (36, 15), 5: (44, 15), 7: (32, 17), 8: (48, 17), 11: (26, 40), 12: (54, 40),
    13: (22, 68), 14: (58, 68), 15: (20, 94), 16: (60, 94), 23: (32, 100), 24: (48, 100),
    25: (31, 142), 26: (49, 142), 27: (31, 182), 28: (49, 182), 31: (29, 192), 32: (51, 192),
}


def standing_pose(height: int = 200, width: int = 80, shift_y: float = 0.0) -> Pose:
    keypoints = np.zeros((33, 2), np.float32)
    for index, (x, y) in STANDING.items():
        keypoints[index] = (x, y + shift_y)
    for index in range(33):  # the remaining face and hand points near their neighbours
        if index not in STANDING:
            keypoints[index] = keypoints[NOSE] if index < 11 else keypoints[15 + index % 2]
    mask = np.zeros((height, width), np.float32)
    mask[5:195, 15:65] = 1.0
    return Pose(keypoints=keypoints, visibility=np.ones(33, np.float32),
                presence=np.ones(33, np.float32), mask=mask, score=0.99)


def test_parts_of_a_standing_person() -> None:
    parts = part_masks(standing_pose(), 200, 80)
    assert all(parts.seen.values()), parts.seen
    rows = {name: np.flatnonzero(mask.any(axis=1)) for name, mask in parts.masks.items()}
    assert rows["head"].mean() < rows["torso"].mean() < rows["hips"].mean()
    assert rows["thighs"].mean() < rows["knees"].mean() < rows["shins"].mean() < rows["feet"].mean()
    assert rows["upper_arms"].mean() < rows["forearms"].mean()
    gap_columns = np.flatnonzero(parts.masks["thigh_gap"].any(axis=0))
    assert gap_columns.size and 32 < gap_columns.min() and gap_columns.max() < 48  # between hips


def test_legs_folded_above_the_hips_are_not_seen() -> None:
    """An upper-body crop's guessed legs (knees above the hips, ankles at hip height, as
    BlazePose gave for real-set crop r061) are no thighs, shins or feet; one leg guessed
    upward leaves the other leg seen."""
    pose = standing_pose()
    folded = pose.keypoints.copy()
    for knee, ankle, foot in ((25, 27, 31), (26, 28, 32)):
        folded[knee, 1], folded[ankle, 1], folded[foot, 1] = 80.0, 104.0, 106.0
    parts = part_masks(Pose(folded, pose.visibility, pose.presence, pose.mask, pose.score),
                       200, 80)
    assert not any(parts.seen[p] for p in ("thighs", "shins", "feet")), parts.seen
    assert parts.seen["torso"] and parts.seen["forearms"]
    one = pose.keypoints.copy()
    one[25, 1], one[27, 1], one[31, 1] = 80.0, 104.0, 106.0  # the left leg only
    parts = part_masks(Pose(one, pose.visibility, pose.presence, pose.mask, pose.score), 200, 80)
    assert all(parts.seen[p] for p in ("thighs", "shins", "feet")), parts.seen
    assert not parts.masks["shins"][:, :40].any()  # only the right shin's pixels


def test_parts_outside_the_crop_are_not_seen() -> None:
    """An upper-body crop: the same person, the crop ends at the waist (legs below it)."""
    pose = standing_pose()
    upper = Pose(keypoints=pose.keypoints, visibility=pose.visibility, presence=pose.presence,
                 mask=pose.mask[:95], score=pose.score)
    parts = part_masks(upper, 95, 80)
    assert parts.seen["torso"] and parts.seen["head"]  # hips below the edge: torso to the edge
    for name in ("thighs", "knees", "shins", "feet", "thigh_gap", "hips"):
        assert not parts.seen[name], name


def test_occluded_keypoints_are_not_seen() -> None:
    pose = standing_pose()
    visibility = pose.visibility.copy()
    visibility[[LEFT_ANKLE, RIGHT_ANKLE]] = 0.1
    parts = part_masks(Pose(pose.keypoints, visibility, pose.presence, pose.mask, 0.99), 200, 80)
    assert not parts.seen["shins"] and not parts.seen["feet"] and parts.seen["thighs"]


def _painted(garments: dict[str, tuple[int, int, int]], skin_parts: set[str]) -> Crop:
    """A crop whose parts are painted in sRGB colours; ``skin_parts`` are painted skin."""
    parts = part_masks(standing_pose(), 200, 80)
    lab = np.full((200, 80, 3), colors.rgb_to_lab((128, 128, 128)), np.float32)
    skin = np.zeros((200, 80), bool)
    order = ("torso", "hips", "thighs", "knees", "shins", "upper_arms", "forearms", "feet")
    for name in order:
        if name in skin_parts:
            lab[parts.masks[name]] = colors.rgb_to_lab((200, 150, 110))
            skin |= parts.masks[name]
        elif name in garments:
            lab[parts.masks[name]] = colors.rgb_to_lab(garments[name])
            skin &= ~parts.masks[name]
    person = np.zeros((200, 80), bool)
    for name in order:
        person |= parts.masks[name]
    person &= ~parts.masks["thigh_gap"]  # background shows between the legs
    return Crop(lab=lab, person=person, skin=skin & person, parts=parts, face_visible=True,
                height_px=200)


RED, BLUE, BLACK = (190, 30, 35), (40, 90, 200), (25, 25, 28)
DENIM = (72, 100, 148)  # a mid-wash indigo: dull blue


@pytest.mark.parametrize(("garments", "skin", "expected"), [
    ({"torso": RED, "upper_arms": RED, "forearms": RED, "hips": DENIM, "thighs": DENIM,
      "knees": DENIM, "shins": DENIM, "feet": BLACK}, set(),
     {"upper_color": "red", "sleeves": "long", "lower_color": "blue", "lower_type": "jeans",
      "shoes_color": "black"}),
    ({"torso": RED, "upper_arms": RED, "forearms": RED, "hips": BLUE, "thighs": BLUE,
      "knees": BLUE, "shins": BLUE}, set(),  # saturated blue cloth: dyed trousers, not denim
     {"lower_color": "blue", "lower_type": "trousers"}),
    ({"torso": RED, "upper_arms": RED, "hips": BLACK, "thighs": BLACK, "feet": BLACK},
     {"forearms", "knees", "shins"},
     {"upper_color": "red", "sleeves": "short", "upper_type": "t-shirt", "lower_color": "black",
      "lower_type": "shorts"}),
    ({"torso": BLACK, "upper_arms": BLACK, "forearms": BLACK, "hips": BLACK, "thighs": BLACK,
      "knees": BLACK, "shins": BLACK}, set(),
     {"upper_color": "black", "lower_color": "black", "lower_type": "trousers"}),
])
def test_slots_from_painted_parts(garments: dict, skin: set, expected: dict) -> None:
    seen = measure(_painted(garments, skin), pose_score=1.0, eyes_row=None)
    stated = seen.attributes(0.5).known()
    for slot, value in expected.items():
        assert stated.get(slot) == value, (slot, stated)
    assert set(seen.confidence) >= set(stated)


def test_short_sleeves_in_the_top_s_colour_are_doubtful() -> None:
    """Skin-coloured forearms under a top of the same colour may be sleeves: less confident."""
    tan = (200, 150, 110)  # the painted skin's colour
    confidence = {}
    for top in (RED, tan):
        garments = {"torso": top, "upper_arms": top, "hips": BLUE, "thighs": BLUE,
                    "knees": BLUE, "shins": BLUE}
        seen = measure(_painted(garments, {"forearms"}), pose_score=1.0, eyes_row=None)
        assert seen.values["sleeves"] == "short"
        confidence[top] = seen.confidence["sleeves"]
    assert confidence[tan] < 0.7 * confidence[RED]


def test_a_torso_without_shoulders_says_no_top() -> None:
    pose = standing_pose()
    presence = pose.presence.copy()
    presence[[LEFT_SHOULDER, RIGHT_SHOULDER, LEFT_HIP, RIGHT_HIP]] = 0.0
    crop = _painted({"torso": RED}, set())
    parts = part_masks(Pose(pose.keypoints, pose.visibility, presence, pose.mask, 0.9), 200, 80)
    seen = measure(Crop(crop.lab, crop.person, crop.skin, parts), 1.0, None)
    assert "upper_color" not in seen.values and "upper_pattern" not in seen.values
    assert seen.values.get("lower_color") == "gray"  # from the shins, which are seen


@pytest.fixture(scope="module")
def real_set() -> list:
    if not (TESTDATA / "real" / ".extracted").exists():
        pytest.fail(f"{TESTDATA}/real is missing: run `make install`")
    return load_real_set(TESTDATA)


@pytest.fixture(scope="module")
def pose_model() -> LiteRtPose:
    return LiteRtPose()


def test_pose_on_real_pedestrians(real_set: list, pose_model: LiteRtPose) -> None:
    standing = [s for s in real_set if s.person.startswith("v")][:12]
    found = 0
    for sample in standing:
        pose = pose_model.estimate(sample.crop)
        if pose is None:
            continue
        found += 1
        y = pose.keypoints[:, 1]
        assert y[NOSE] < y[LEFT_SHOULDER] < y[LEFT_HIP] < y[LEFT_ANKLE]
        h, w = pose.shape
        assert pose.mask.shape == sample.crop.shape[:2]
        assert pose.mask[h // 3 : h // 2, w // 3 : 2 * w // 3].mean() > 0.5
        assert pose.mask[: h // 10, : w // 10].mean() < 0.5  # a corner is background
    assert found >= 10


def test_no_pose_on_a_blank_crop(pose_model: LiteRtPose) -> None:
    assert pose_model.estimate(np.full((160, 64, 3), 128, np.uint8)) is None
    describer = AttributeDescriber(pose=pose_model)
    description = describer.describe(np.full((160, 64, 3), 128, np.uint8))
    assert description.attributes.known() == {} and description.confidence == 0.0


#: Measured on the real set (67 crops, `tdsp eval describer --set real`): pooled precision
#: 0.942, coverage 0.755 over the four target slots (0.922 / 0.810 before the colour
#: confidence cut of issue 12). Floors a few points below; per slot, the issue's goal.
REAL_FLOORS = {"precision": 0.9, "coverage": 0.72}
REAL_SLOT_GOAL = {"precision": 0.85, "coverage": 0.7}


def test_real_set_floors(real_set: list, pose_model: LiteRtPose) -> None:
    describer = AttributeDescriber(pose=pose_model)
    scores = SlotScores()
    for sample in real_set:
        description = describer.describe(sample.crop)
        assert set(description.slot_confidence) == set(description.attributes.known())
        scores.add(sample.labels, description.attributes)
    precision, coverage = scores.pooled(TARGET_SLOTS)
    assert precision >= REAL_FLOORS["precision"], scores.table()
    assert coverage >= REAL_FLOORS["coverage"], scores.table()
    for slot in TARGET_SLOTS:
        assert scores.precision(slot) >= REAL_SLOT_GOAL["precision"], scores.table()
        assert scores.coverage(slot) >= REAL_SLOT_GOAL["coverage"], scores.table()
    for slot in ("sleeves", "lower_type", "lower_color", "shoes_color"):  # not in the picture
        assert scores.outside[slot] == 0, scores.table()
