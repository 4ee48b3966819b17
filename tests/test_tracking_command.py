"""``tdsp track DIR_OF_FRAMES``: the real detector and tracker over real pedestrian frames."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from robot_runtime.cli import main

# The packaged YOLOv8s person model scores vtest's small pedestrians 0.1-0.7, below BoT-SORT's
# default new_track 0.7: this configuration lowers the thresholds for that footage.
LOW_THRESHOLDS = """
[tracker]
track_high = 0.4
new_track = 0.4
cmc = "sparse"
[detector]
model = "fp32"
input_size = 640
"""


@pytest.fixture(scope="module")
def frames_dir(vtest_path: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("frames")
    capture = cv2.VideoCapture(str(vtest_path))
    for index in range(12):
        ok, image = capture.read()
        assert ok
        cv2.imwrite(str(folder / f"frame_{index:05d}.jpg"), image)
    (folder / "gt.jsonl").write_text("{}\n")  # other files are ignored
    return folder


def test_track_prints_consistent_ids(frames_dir: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "robot.toml"
    config.write_text(LOW_THRESHOLDS)
    assert main(["track", str(frames_dir), "--config", str(config), "--appearance", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [f["file"] for f in result["frames"]] == [f"frame_{i:05d}.jpg" for i in range(12)]
    last = result["frames"][-1]["tracks"]
    assert len(last) >= 3  # vtest shows several walking people
    assert {t["state"] for t in last} == {"confirmed"}
    assert all(t["hits"] >= 2 for t in last)
    # Walking people keep their ids: few tracks over 12 frames compared to boxes seen.
    boxes = sum(len(f["tracks"]) for f in result["frames"])
    assert len(result["track_ids"]) <= boxes / 4


@pytest.mark.parametrize(
    ("setup", "message"),
    [("empty", "no .jpg"), ("corrupt", "not a decodable image"), ("missing", "not a folder")],
)
def test_bad_frame_folders_are_clear_errors(
    setup: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "frames"
    if setup != "missing":
        folder.mkdir()
    if setup == "corrupt":
        (folder / "frame_00000.jpg").write_bytes(b"not a jpeg")
    assert main(["track", str(folder), "--model", "fp32"]) == 1
    assert message in capsys.readouterr().err
