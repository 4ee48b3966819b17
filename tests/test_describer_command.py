"""``tdsp describe FILE --box ...``."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot_runtime.cli import main
from tests.support.person_crops import draw_person
from tests.test_describer_attributes import PEOPLE


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    frame = np.full((300, 400, 3), (176, 186, 190), np.uint8)
    person = draw_person(PEOPLE[1], height=180, seed=1)
    frame[60:240, 100 : 100 + person.shape[1]] = person
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), frame)
    return path


def test_describe_json(scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The fixed-band describer (no pose model) on a drawn figure."""
    config = tmp_path / "robot.toml"
    config.write_text('[describer]\npose = "none"\n')
    assert main(["describe", str(scene), "--box", "100,60,181,240", "--json",
                 "--config", str(config)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= {"text", "attributes", "confidence"}
    assert result["attributes"]["upper_color"] == "red"
    assert result["attributes"]["lower_type"] == "skirt"
    assert 0.0 < result["confidence"] <= 1.0


def test_describe_cuts_the_box_as_the_daemon_does(scene: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """By default a tenth of the box height below the box too ([keyframes] bottom_margin), the
    configuration's own margin with --config, the box alone with --bottom-margin 0; the strip
    is clipped at the image's bottom (300 rows)."""
    box = "100,60,181,240"
    runs = {"default": [], "none": ["--bottom-margin", "0"], "bottom": ["--bottom-margin", "0.5"]}
    config = tmp_path / "robot.toml"
    config.write_text("[keyframes]\nbottom_margin = 0.2\n")
    runs["config"] = ["--config", str(config)]
    regions = {}
    for name, extra in runs.items():
        assert main(["describe", str(scene), "--box", box, "--json", *extra]) == 0
        regions[name] = json.loads(capsys.readouterr().out)["region"]
    assert regions == {"default": [100, 60, 181, 258], "none": [100, 60, 181, 240],
                       "bottom": [100, 60, 181, 300], "config": [100, 60, 181, 276]}


@pytest.mark.parametrize("margin", ["-0.1", "0.9", "nan"])
def test_bad_bottom_margin(scene: Path, margin: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(scene), "--box", "100,60,181,240",
                 "--bottom-margin", margin]) == 1
    assert "--bottom-margin" in capsys.readouterr().err


def test_describe_real_photo_says_only_what_is_seen(capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path) -> None:
    """The keypoint + mask describer on an upper-body photo (matplotlib's Grace Hopper, in
    uniform): no trousers, skirt or shoes outside the picture, a confidence per stated slot."""
    import matplotlib

    photo = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    config = tmp_path / "robot.toml"
    config.write_text('[describer]\npose = "blazepose"\n')
    assert main(["describe", str(photo), "--box", "0,0,512,600", "--json",
                 "--config", str(config)]) == 0
    result = json.loads(capsys.readouterr().out)
    attributes = result["attributes"]
    assert attributes["lower_type"] is None and attributes["shoes_color"] is None
    assert attributes["upper_color"] in ("black", "navy")
    assert set(result["slot_confidence"]) == {k for k, v in attributes.items() if v is not None}
    assert all(0.5 <= c <= 1.0 for c in result["slot_confidence"].values())


@pytest.mark.parametrize("box", ["1,2,3", "a,b,c,d", "50,50,50,80", "500,500,600,600"])
def test_bad_boxes(scene: Path, box: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(scene), "--box", box]) == 1
    assert "--box" in capsys.readouterr().err


def test_bad_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    corrupt = tmp_path / "bad.jpg"
    corrupt.write_bytes(b"\xff\xd8 not a jpeg")
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    for path in (corrupt, empty, tmp_path / "missing.jpg"):
        assert main(["describe", str(path), "--box", "0,0,10,10"]) == 1
    assert capsys.readouterr().err.count("tdsp: error:") == 3


def test_unknown_describer(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(scene), "--box", "100,60,181,240", "--describer", "gpt9"]) == 1
    assert "--describer" in capsys.readouterr().err
