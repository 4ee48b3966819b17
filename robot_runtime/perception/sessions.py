"""onnxruntime sessions for the perception models (detector, sentence embedder, re-id)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import onnxruntime as ort

from tdsp_core.errors import ModelError

if TYPE_CHECKING:  # onnx is imported only where a model is built in memory
    import onnx


def cpu_session(model: onnx.ModelProto | str | Path, threads: int) -> ort.InferenceSession:
    """A CPU session with ``threads`` intra-op threads and no inter-op pool.

    Prefer a path: onnxruntime keeps more resident when given a model's bytes
    (:mod:`robot_runtime.perception.derived_models`). The CPU memory arena stays on: without
    it the detector's activations (16 MiB at 480 x 384) are mapped afresh at every inference,
    measured 13 % slower (docs/results.md, "Daemon memory").

    Raises:
        ModelError: onnxruntime cannot load the model (names the file when given a path).
    """
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    in_memory = not isinstance(model, str | Path)
    source = model.SerializeToString() if in_memory else str(model)  # type: ignore[union-attr]
    try:
        return ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])
    except Exception as error:  # onnxruntime raises its own Fail/InvalidGraph/... types
        where = "" if in_memory else f"{model}: "
        raise ModelError(f"{where}onnxruntime cannot load the model: {error}") from None
