"""The onnxruntime detector on real pedestrian frames (OpenCV's vtest.avi), and its bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from robot_runtime.cli import main
from robot_runtime.config.detector import DetectorConfig
from robot_runtime.perception import models, yolo
from robot_runtime.perception.detector import MAX_SESSIONS, OnnxDetector, check_image, read_image
from robot_runtime.perception.yolo_graph import (
    anchor_grid,
    head_prefix,
    static_input_shape,
    static_input_size,
    to_float32,
    with_input_shape,
    with_input_size,
)
from tdsp_core.errors import InputError, ModelError


@pytest.fixture(scope="module")
def source_model() -> onnx.ModelProto:
    return onnx.load(str(models.packaged_model(models.DEFAULT_DETECTOR)))


@pytest.fixture(scope="module")
def frames(vtest_path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(vtest_path))
    out = []
    for index in (100, 400, 700):
        capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, frame = capture.read()
        assert ok
        out.append(frame)
    return out


@pytest.fixture(scope="module")
def detector640() -> OnnxDetector:
    return OnnxDetector.from_config(DetectorConfig(model="fp32", input_size=640))


def test_finds_people_on_real_frames(detector640: OnnxDetector, frames) -> None:
    counts = []
    for frame in frames:
        detections = detector640.detect(frame)
        counts.append(len(detections))
        for d in detections:
            x1, y1, x2, y2 = d.box
            assert 0 <= x1 < x2 <= frame.shape[1] and 0 <= y1 < y2 <= frame.shape[0]
            assert detector640.score_threshold <= d.score <= 1.0 and d.class_id in (0, 1)
        assert [d.score for d in detections] == sorted((d.score for d in detections), reverse=True)
    # vtest.avi shows groups of pedestrians in every one of these frames
    assert min(counts) >= 3, counts
    upright = [d for f in frames for d in detector640.detect(f) if d.class_id == 0]
    assert np.median([(d.box[3] - d.box[1]) / (d.box[2] - d.box[0]) for d in upright]) > 1.3


def test_packaged_head_is_the_anchor_grid_we_recompute(source_model) -> None:
    assert head_prefix(source_model) == "/model.22/" and static_input_size(source_model) == 640
    constants = {i.name: numpy_helper.to_array(i) for i in source_model.graph.initializer}
    anchors, strides = anchor_grid(640, 640, (8, 16, 32))
    assert any(v.shape == anchors.shape and np.array_equal(v, anchors) for v in constants.values())
    assert any(v.shape == strides.shape and np.array_equal(v, strides) for v in constants.values())
    same = with_input_size(source_model, 640)
    assert same.graph.initializer == source_model.graph.initializer


def test_smaller_input_sizes_find_the_same_people(source_model, detector640, frames) -> None:
    detector480 = OnnxDetector.from_config(DetectorConfig(model="fp32", input_size=480))
    reshaped = with_input_size(source_model, 480)
    assert static_input_size(reshaped) == 480
    for frame in frames:
        big = detector640.detect(frame)
        small = detector480.detect(frame)
        assert small, "480 px input found nobody"
        assert yolo.match_detections(small, big, 0.5) >= 0.6 * len(small)


def test_a_rectangular_input_decodes_like_the_square(source_model, tmp_path: Path, frames
                                                     ) -> None:
    """A 4:3 frame at 480 is a 480x384 input: same scale, so the same people at the same boxes."""
    rect = with_input_shape(source_model, 384, 480)
    assert static_input_shape(rect) == (384, 480)
    path = tmp_path / "square.onnx"
    onnx.save(with_input_size(source_model, 480), str(path))
    detector = OnnxDetector(path, 480, frame_size=(768, 576))
    assert list(detector._sessions) == [(384, 480)]
    for frame in frames:
        assert frame.shape[:2] == (576, 768)  # vtest.avi is 4:3
        tensor, geometry = detector.preprocess(frame)
        assert tensor.shape == (1, 3, 384, 480) and geometry.top == 12
        square, square_geometry = detector.preprocess(frame, (480, 480))
        assert square_geometry.top == 60 and square_geometry.scale == geometry.scale
        found = detector.detect(frame)
        output = detector._session((480, 480)).run(square)
        reference = yolo.postprocess(output, square_geometry, (0, 1), 0.25, 0.6, 100, 0.8)
        assert len(found) >= 3 and len(reference) >= 3
        assert yolo.match_detections(found, reference, 0.7) >= min(len(found), len(reference)) - 1


def test_sessions_are_kept_for_a_bounded_number_of_shapes(tmp_path: Path, source_model) -> None:
    path = tmp_path / "model.onnx"
    onnx.save(with_input_size(source_model, 320), str(path))
    detector = OnnxDetector(path, 320, frame_size=(320, 320))
    for width, height in ((640, 480), (480, 640), (640, 360), (640, 200), (640, 480)):
        detector.detect(np.zeros((height, width, 3), np.uint8))
    assert len(detector._sessions) == MAX_SESSIONS
    assert list(detector._sessions)[-1] == (256, 320)


def test_input_size_must_fit_the_strides(source_model) -> None:
    with pytest.raises(ModelError, match="multiple of 32"):
        with_input_size(source_model, 336)
    with pytest.raises(ModelError, match="multiple of 32, got 200"):
        with_input_shape(source_model, 200, 320)


def half_precision(model: onnx.ModelProto) -> onnx.ModelProto:
    """What an fp16 export looks like: float16 weights, constants, input and output."""
    half = onnx.ModelProto()
    half.CopyFrom(model)
    for i, init in enumerate(half.graph.initializer):
        if init.data_type == TensorProto.FLOAT:
            array = numpy_helper.to_array(init).astype(np.float16)
            half.graph.initializer[i].CopyFrom(numpy_helper.from_array(array, init.name))
    for value in (*half.graph.input, *half.graph.output):
        value.type.tensor_type.elem_type = TensorProto.FLOAT16
    return half


def test_fp16_exports_convert_to_fp32(source_model, tmp_path: Path, frames) -> None:
    small = with_input_size(source_model, 320)
    half = half_precision(small)
    converted = to_float32(half)
    assert all(i.data_type != TensorProto.FLOAT16 for i in converted.graph.initializer)
    path = tmp_path / "converted.onnx"
    onnx.save(converted, str(path))
    reference_path = tmp_path / "reference.onnx"
    onnx.save(small, str(reference_path))
    got, _ = OnnxDetector(path, 320).raw_output(frames[0])
    want, _ = OnnxDetector(reference_path, 320).raw_output(frames[0])
    # only the float16 rounding of the weights differs
    np.testing.assert_allclose(got[0, 4:], want[0, 4:], atol=0.02)


def wrong_layout_model(path: Path) -> Path:
    """A dynamic-size model whose output is ``(1, N, 6)``: the transposed layout."""
    image = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, "h", "w"])
    out = helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, "n", 6])
    shape = numpy_helper.from_array(np.array([1, -1, 6], np.int64), "shape")
    node = helper.make_node("Reshape", ["images", "shape"], ["output0"], name="/model.0/Reshape")
    graph = helper.make_graph([node], "wrong", [image], [out], [shape])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), str(path))
    return path


def test_wrong_layout_and_garbage_files_are_model_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match=r"\(1, 4\+nc, N\)"):
        OnnxDetector(wrong_layout_model(tmp_path / "wrong.onnx"), 320)
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"this is not a protobuf" * 10)
    with pytest.raises(ModelError, match="not a readable ONNX model"):
        OnnxDetector(garbage, 320)
    with pytest.raises(ModelError, match="no such file"):
        OnnxDetector.from_config(DetectorConfig(model=str(tmp_path / "missing.onnx")))


def test_int8_not_prepared_names_the_command(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("TDSP_MODELS_DIR", str(tmp_path))
    with pytest.raises(ModelError, match="tdsp models prepare"):
        OnnxDetector.from_config(DetectorConfig(model="int8"))


@pytest.mark.parametrize(
    "image",
    [np.zeros((0, 10, 3), np.uint8), np.zeros((10, 10, 3), np.float32),
     np.zeros((10, 10, 4), np.uint8), "frame.png", None],
)
def test_bad_images_are_input_errors(detector640: OnnxDetector, image) -> None:
    with pytest.raises(InputError):
        detector640.detect(image)


def test_grey_images_are_accepted() -> None:
    assert check_image(np.zeros((4, 5), np.uint8)).shape == (4, 5, 3)


@pytest.mark.parametrize("content", [b"", b"\x89PNG\r\n\x1a\n broken", b"GIF89a" + bytes(40)])
def test_corrupt_or_empty_files_are_input_errors(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.png"
    path.write_bytes(content)
    with pytest.raises(InputError, match="bad.png"):
        read_image(path)
    with pytest.raises(InputError, match="cannot read"):
        read_image(tmp_path / "missing.png")


def test_detect_command_json(tmp_path: Path, frames, capsys) -> None:
    good = tmp_path / "frame.png"
    cv2.imwrite(str(good), frames[0])
    bad = tmp_path / "empty.jpg"
    bad.write_bytes(b"")
    status = main(["detect", str(good), str(bad), "--model", "fp32", "--input-size", "640",
                   "--json"])
    results = json.loads(capsys.readouterr().out)
    assert status == 1  # one file was bad
    assert [r["file"] for r in results] == [str(good), str(bad)]
    assert len(results[0]["detections"]) >= 3
    assert set(results[0]["detections"][0]) == {"box", "score"}
    assert len(results[0]["detections"][0]["box"]) == 4
    assert "not a decodable image" in results[1]["error"]
