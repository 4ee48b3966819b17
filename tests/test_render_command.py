"""``tdsp hil render``: frames, gt.jsonl, people.json and a contact sheet for a scenario."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from robot_runtime.cli import main


def test_render_writes_frames_and_ground_truth(tmp_path: Path) -> None:
    out = tmp_path / "render"
    assert main(["hil", "render", "smoke", "--robot", "1", "--frames", "4", "--seed", "3",
                 "--out", str(out)]) == 0
    frames = sorted(out.glob("frame_*.jpg"))
    assert [f.name for f in frames] == [f"frame_{i:05d}.jpg" for i in range(4)]
    assert cv2.imread(str(frames[0])).shape == (480, 640, 3)
    records = [json.loads(line) for line in (out / "gt.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in records] == [0, 1, 2, 3]
    assert all(r["robot"] == 1 and len(r["pose"]) == 3 for r in records)
    assert records[1]["t"] > records[0]["t"]
    for record in records:
        for person in record["people"]:
            assert set(person) == {"id", "box", "visible_box", "visible_fraction", "distance_m"}
            assert 0 < person["visible_fraction"] <= 1
    people = json.loads((out / "people.json").read_text())
    assert len(people) == 4 and all(set(p) == {"id", "attributes", "description"} for p in people)
    assert cv2.imread(str(out / "contact.jpg")) is not None


def test_same_seed_same_files(tmp_path: Path) -> None:
    for name in ("a", "b"):
        assert main(["hil", "render", "smoke", "--frames", "2", "--seed", "5",
                     "--out", str(tmp_path / name)]) == 0
    for file in ("frame_00001.jpg", "gt.jsonl", "people.json"):
        assert (tmp_path / "a" / file).read_bytes() == (tmp_path / "b" / file).read_bytes()


@pytest.mark.parametrize("argv", [["--robot", "7"], ["--frames", "0"]])
def test_bad_arguments_are_reported(tmp_path: Path, argv: list[str],
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", "render", "smoke", "--out", str(tmp_path), *argv]) == 1
    assert "error" in capsys.readouterr().err
