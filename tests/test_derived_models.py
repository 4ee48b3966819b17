"""Derived model files (built once, named by their source) and int8 tables kept int8."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from robot_runtime.perception.dequant_graph import gather_before_dequantize, matmuls_to_nbits
from robot_runtime.perception.derived_models import MAX_FILES, derived_model, derived_path
from robot_runtime.perception.embedder import MiniLmEmbedder
from robot_runtime.perception.models import packaged_model
from tdsp_core.errors import ModelError

ROWS, WIDTH = 50, 8


def table_model(scale_dims: list[int]) -> onnx.ModelProto:
    """``Gather(Cast(q) * scale, ids)`` over an int8 ``(50, 8)`` table, as the MiniLM has it."""
    rng = np.random.default_rng(3)
    table = rng.integers(-128, 128, (ROWS, WIDTH), dtype=np.int8)
    scale = rng.uniform(0.001, 0.02, scale_dims or [1]).astype(np.float32).reshape(scale_dims)
    graph = helper.make_graph(
        [helper.make_node("Cast", ["table_q"], ["table_f"], to=TensorProto.FLOAT),
         helper.make_node("Mul", ["table_f", "scale"], ["table"]),
         helper.make_node("Gather", ["table", "ids"], ["rows"], axis=0)],
        "table", [helper.make_tensor_value_info("ids", TensorProto.INT64, [None, None])],
        [helper.make_tensor_value_info("rows", TensorProto.FLOAT, [None, None, WIDTH])],
        [numpy_helper.from_array(table, "table_q"), numpy_helper.from_array(scale, "scale")])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])


def run(model: onnx.ModelProto, ids: np.ndarray) -> np.ndarray:
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    return session.run(None, {"ids": ids})[0]


@pytest.mark.parametrize("scale_dims", [[ROWS, 1], [], [1]])
def test_gathering_before_dequantizing_gives_the_same_rows(scale_dims: list[int]) -> None:
    model = table_model(scale_dims)
    ids = np.array([[0, 7, 49, 7], [3, 3, 1, 0]], np.int64)
    before = run(model, ids)
    assert gather_before_dequantize(model) == 1
    onnx.checker.check_model(model)
    assert [n.op_type for n in model.graph.node if "table_q" in n.input] == ["Gather"]
    np.testing.assert_array_equal(run(model, ids), before)


def test_a_table_feeding_other_nodes_is_left_alone() -> None:
    model = table_model([ROWS, 1])
    model.graph.node.append(helper.make_node("Identity", ["table"], ["table_copy"]))
    assert gather_before_dequantize(model) == 0


def matmul_model(k: int, n: int) -> onnx.ModelProto:
    """``x @ (Cast(q) * scale)`` with an int8 ``(k, n)`` weight and one scale per column."""
    rng = np.random.default_rng(5)
    weight = rng.integers(-128, 128, (k, n), dtype=np.int8)
    scale = rng.uniform(0.001, 0.02, (1, n)).astype(np.float32)
    graph = helper.make_graph(
        [helper.make_node("Cast", ["w_q"], ["w_f"], to=TensorProto.FLOAT),
         helper.make_node("Mul", ["w_f", "w_scale"], ["w"]),
         helper.make_node("MatMul", ["x", "w"], ["y"])],
        "matmul", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [None, k])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [None, n])],
        [numpy_helper.from_array(weight, "w_q"), numpy_helper.from_array(scale, "w_scale")])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])


@pytest.mark.parametrize(("k", "n"), [(384, 96), (200, 7)])  # K a multiple of the block or not
def test_int8_matmuls_as_nbits_give_the_float_products(k: int, n: int) -> None:
    model = matmul_model(k, n)
    x = np.random.default_rng(6).normal(size=(4, k)).astype(np.float32)
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    before = session.run(None, {"x": x})[0]
    assert matmuls_to_nbits(model) == 1
    assert [n.op_type for n in model.graph.node] == ["MatMulNBits"]
    assert {t.name for t in model.graph.initializer}.isdisjoint({"w_q", "w_scale"})
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    after = session.run(None, {"x": x})[0]  # int8 activations: close, not equal
    norms = np.linalg.norm(after, axis=1) * np.linalg.norm(before, axis=1)
    cosines = (after * before).sum(1) / norms
    assert cosines.min() > 0.999
    np.testing.assert_allclose(after, before, rtol=0.05, atol=0.05 * np.abs(before).max())


def test_the_packaged_minilm_embeds_as_before() -> None:
    original = MiniLmEmbedder(packaged_model("minilm-int8"))  # a path given: not rewritten
    kept_int8 = MiniLmEmbedder()
    texts = ["a man in a blue shirt and black trousers", "woman, red dress, long hair", ""]
    # MatMulNBits multiplies int8 activations: the vectors move a little, never to another text
    cosines = (kept_int8.embed(texts) * original.embed(texts)).sum(axis=1)
    assert cosines[:2].min() > 0.998, cosines  # sentences
    assert cosines[2] >= 0.99, cosines  # "" ([CLS] [SEP]) moves most; the parity bound


def test_a_derived_model_is_built_once_and_follows_its_source(tmp_path: Path) -> None:
    source = tmp_path / "table.onnx"
    onnx.save(table_model([ROWS, 1]), str(source))
    builds = tmp_path / "builds"  # a file: the build runs in a child process

    def build(path: Path) -> onnx.ModelProto:
        with builds.open("a") as log:
            log.write(f"{os.getpid()}\n")
        model = onnx.load(str(path))
        gather_before_dequantize(model)
        return model

    first = derived_model(source, "t", build, tmp_path / "derived")
    assert first == derived_model(source, "t", build, tmp_path / "derived")
    assert builds.read_text().split() != [str(os.getpid())]  # one build, not in this process
    assert len(builds.read_text().split()) == 1
    assert isinstance(first, Path) and first.is_file()
    assert not [p for p in first.parent.iterdir() if p.suffix == ".tmp"]
    onnx.save(table_model([]), str(source))  # a new source: a new file
    assert derived_path(source, "t", tmp_path / "derived") != first
    derived_model(source, "t", build, tmp_path / "derived")
    assert len(builds.read_text().split()) == 2


def test_a_failing_build_raises_its_own_error(tmp_path: Path) -> None:
    source = tmp_path / "table.onnx"
    source.write_bytes(b"not onnx")

    def build(path: Path) -> onnx.ModelProto:
        raise ModelError(f"{path}: not a readable ONNX model")

    with pytest.raises(ModelError, match="not a readable ONNX model"):
        derived_model(source, "t", build, tmp_path / "derived")


def test_an_unwritable_directory_gives_the_model_itself(tmp_path: Path) -> None:
    source = tmp_path / "table.onnx"
    onnx.save(table_model([ROWS, 1]), str(source))
    not_a_directory = tmp_path / "file"
    not_a_directory.write_text("")  # even root cannot make a directory below a file
    result = derived_model(source, "t", lambda p: onnx.load(str(p)), not_a_directory / "derived")
    assert isinstance(result, onnx.ModelProto)


def test_the_directory_keeps_the_most_recently_used_files(tmp_path: Path) -> None:
    directory = tmp_path / "derived"
    source = tmp_path / "table.onnx"
    onnx.save(table_model([ROWS, 1]), str(source))
    paths = [derived_model(source, f"t{i}", lambda p: onnx.load(str(p)), directory)
             for i in range(MAX_FILES)]
    os.utime(paths[0], (1.0, 1.0))  # the oldest ...
    os.utime(paths[1], (2.0, 2.0))
    assert derived_model(source, "t0", lambda p: onnx.load(str(p)), directory) == paths[0]
    derived_model(source, "new", lambda p: onnx.load(str(p)), directory)  # ... used again
    kept = set(directory.glob("*.onnx"))
    assert len(kept) == MAX_FILES and paths[0] in kept and paths[1] not in kept
