"""Export the trained re-id network to ONNX (opset 17) and quantize it to int8.

Two int8 variants are made from the fp32 graph and compared on held-out crops by the cosine
between their embeddings and the fp32 ones: static QDQ (per-channel weights, activations
calibrated on training crops) and dynamic (activation ranges measured per inference). Static is
written as the packaged model: with dynamic quantization the activation scale is taken over the
whole batch, so a crop's embedding would depend on which other crops share its batch (measured:
up to 0.02 per component), which breaks determinism of HIL runs.

Run (from the repository root)::

    python -m hil.baseline.export --weights .cache/baseline/reid.pt \
        --calibration .cache/baseline/train.npz --heldout .cache/baseline/test.npz \
        --out robot_runtime/models/reid_int8.onnx
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch
from onnxruntime.quantization import (
    CalibrationDataReader,
    CalibrationMethod,
    QuantFormat,
    QuantType,
    quantize_dynamic,
    quantize_static,
)
from onnxruntime.quantization.shape_inference import quant_pre_process

from hil.baseline.dataset import CropSet
from hil.baseline.network import ReidNet

logger = logging.getLogger(__name__)

OPSET = 17
INPUT_NAME, OUTPUT_NAME = "crops", "embedding"


def export_fp32(model: ReidNet, path: Path) -> None:
    """Write ``model`` (eval mode) as ONNX with a dynamic batch axis."""
    model.eval()
    example = torch.rand(2, 3, 128, 64)
    torch.onnx.export(model, (example,), str(path), opset_version=OPSET, dynamo=False,
                      input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                      dynamic_axes={INPUT_NAME: {0: "n"}, OUTPUT_NAME: {0: "n"}})


def network_input(images: np.ndarray) -> np.ndarray:
    """``(N, H, W, 3)`` uint8 crops (already 128 x 64) -> ``(N, 3, H, W)`` float32 in [0, 1]."""
    return np.ascontiguousarray(images.transpose(0, 3, 1, 2), dtype=np.float32) / 255.0


class CropReader(CalibrationDataReader):
    """Feeds calibration crops to the static quantizer in batches of 16."""

    def __init__(self, images: np.ndarray) -> None:
        self._batches: Iterator[np.ndarray] = iter(
            [network_input(images[i:i + 16]) for i in range(0, len(images), 16)])

    def get_next(self) -> dict[str, np.ndarray] | None:
        batch = next(self._batches, None)
        return None if batch is None else {INPUT_NAME: batch}


def embed(path: Path, images: np.ndarray) -> np.ndarray:
    """Unit-norm embeddings ``(N, D)`` of crops by the ONNX model at ``path`` (1 thread)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    rows = [session.run(None, {INPUT_NAME: network_input(images[i:i + 64])})[0]
            for i in range(0, len(images), 64)]
    out = np.concatenate(rows)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def cosine_to_reference(reference: np.ndarray, candidate: np.ndarray) -> tuple[float, float]:
    """Mean and minimum row cosine between two ``(N, D)`` unit-norm embedding sets."""
    cosines = (reference * candidate).sum(axis=1)
    return float(cosines.mean()), float(cosines.min())


def quantize_both(fp32: Path, work: Path, calibration: np.ndarray) -> dict[str, Path]:
    """Static QDQ and dynamic int8 variants of ``fp32``, written under ``work``."""
    prepared = work / "prepared.onnx"
    quant_pre_process(str(fp32), str(prepared))
    static, dynamic = work / "static.onnx", work / "dynamic.onnx"
    quantize_static(str(prepared), str(static), CropReader(calibration),
                    quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                    calibrate_method=CalibrationMethod.Percentile,
                    extra_options={"CalibPercentile": 99.99})
    quantize_dynamic(str(prepared), str(dynamic), weight_type=QuantType.QUInt8)
    return {"static": static, "dynamic": dynamic}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, required=True)
    parser.add_argument("--calibration", type=Path, required=True, help="training crops .npz")
    parser.add_argument("--heldout", type=Path, required=True, help="held-out crops .npz")
    parser.add_argument("--out", type=Path, required=True, help="int8 model to write")
    parser.add_argument("--fp32-out", type=Path, default=None, help="also keep the fp32 model")
    parser.add_argument("--calibration-crops", type=int, default=512)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    model = ReidNet()
    model.load_state_dict(torch.load(args.weights, weights_only=True))
    calibration = CropSet.load(args.calibration).images
    rng = np.random.default_rng(0)
    calibration = calibration[rng.choice(len(calibration), args.calibration_crops, replace=False)]
    heldout = CropSet.load(args.heldout).images
    with tempfile.TemporaryDirectory() as scratch:
        work = Path(scratch)
        fp32 = args.fp32_out or work / "fp32.onnx"
        export_fp32(model, fp32)
        reference = embed(fp32, heldout)
        scores = {}
        for name, path in quantize_both(fp32, work, calibration).items():
            scores[name] = cosine_to_reference(reference, embed(path, heldout))
            logger.info("%s int8 vs fp32 cosine on %d held-out crops: mean %.4f min %.4f "
                        "(%d bytes)", name, len(heldout), *scores[name], path.stat().st_size)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes((work / "static.onnx").read_bytes())
        logger.info("wrote %s (static QDQ)", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
