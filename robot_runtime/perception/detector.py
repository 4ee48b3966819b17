"""The ONNX person detector: an onnxruntime adapter implementing the ``Detector`` port.

Runs any ultralytics YOLOv8/YOLO11 detection export (``[1, 4+nc, N]`` output; float32 or
float16 input, read from the session). A static export whose input shape differs from the one
an image needs is re-shaped (:func:`robot_runtime.perception.yolo_graph.with_input_shape`), once:
the model of each shape is kept as a file (:mod:`robot_runtime.perception.derived_models`).
The math (letterbox geometry, decode, NMS) lives in the pure :mod:`robot_runtime.perception.yolo`.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import onnxruntime as ort

from robot_runtime.config.detector import DetectorConfig
from robot_runtime.perception import yolo
from robot_runtime.perception.derived_models import derived_model
from robot_runtime.perception.models import resolve_detector_model
from robot_runtime.perception.sessions import cpu_session
from tdsp_core.errors import InputError, ModelError
from tdsp_core.types import Detection

if TYPE_CHECKING:  # onnx is imported only when a model is re-shaped
    import onnx

logger = logging.getLogger(__name__)

#: Input shapes whose sessions are kept (a camera needs one; `tdsp detect` on mixed files more).
MAX_SESSIONS = 3


def load_detection_model(path: Path, shape: tuple[int, int]) -> onnx.ModelProto:
    """Read an ultralytics export, re-shaped to ``shape`` (height, width) [px] if it is static
    at another one; a dynamic export is returned as it is.

    Raises:
        ModelError: unreadable file, not a single ``(1, 3, H, W)`` image input, or a static
            model whose head cannot be re-shaped.
    """
    import onnx

    from robot_runtime.perception.yolo_graph import static_input_shape, with_input_shape

    try:
        model = onnx.load(str(path))
    except Exception as error:  # onnx raises protobuf DecodeError, OSError, ValueError ...
        raise ModelError(f"{path}: not a readable ONNX model: {error}") from None
    if len(model.graph.input) != 1:
        raise ModelError(f"{path}: expected one image input, got {len(model.graph.input)}")
    static = static_input_shape(model)
    if static is not None and static != shape:
        logger.info("re-shaping %s from %dx%d to %dx%d px input", path.name, static[1],
                    static[0], shape[1], shape[0])
        model = with_input_shape(model, *shape)
    return model


def check_image(image: object) -> np.ndarray:
    """A ``(H, W, 3)`` uint8 BGR image (``(H, W)`` grey is accepted and expanded).

    Raises:
        InputError: not an array, empty, not uint8, or not 1 or 3 channels.
    """
    if not isinstance(image, np.ndarray):
        raise InputError(f"expected an image array, got {type(image).__name__}")
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) BGR image, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"empty image of shape {image.shape}")
    if image.dtype != np.uint8:
        raise InputError(f"expected a uint8 image, got {image.dtype}")
    return image


def read_image(path: str | Path) -> np.ndarray:
    """Decode an image file to BGR uint8; an empty, corrupt or missing file is an InputError."""
    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error}") from None
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise InputError(f"{path}: not a decodable image ({data.size} bytes)")
    return image


class OnnxDetector:
    """People in BGR images, with an ultralytics ONNX model on onnxruntime.

    Images are letterboxed to a rectangle (ultralytics' rectangular inference): the long side
    scaled to ``input_size``, the short side padded to a multiple of 32, so a 4:3 camera frame
    costs 20 % less than the square. A static export is re-shaped for each input shape met; the
    sessions of the last :data:`MAX_SESSIONS` shapes are kept.
    """

    def __init__(
        self,
        model_path: str | Path,
        input_size: int = 640,
        *,
        threads: int = 1,
        score_threshold: float = 0.2,
        nms_iou: float = 0.6,
        person_class_ids: Sequence[int] = (0, 1),
        max_detections: int = 100,
        max_box_fraction: float = 0.8,
        frame_size: tuple[int, int] = (640, 480),
    ) -> None:
        """Load the model and warm it up (one inference on a grey frame of ``frame_size``).

        Args:
            model_path: ultralytics detection export (.onnx).
            input_size: long side of the letterboxed input [px], a multiple of 32.
            threads: onnxruntime intra-op threads.
            score_threshold: minimum person score kept, before NMS.
            nms_iou: IoU above which NMS suppresses the weaker box.
            person_class_ids: class ids that count as people.
            max_detections: detections kept per image.
            max_box_fraction: boxes covering more of the image area than this are dropped.
            frame_size: ``(width, height)`` [px] of the frames expected (the camera's): their
                session is built before the first frame.

        Raises:
            ModelError: the file cannot be loaded or its output is not ``(1, 4+nc, N)`` with
                the person class ids inside ``[0, nc)``.
        """
        self.model_path = Path(model_path)
        self.input_size = input_size
        self.score_threshold = score_threshold
        self.nms_iou = nms_iou
        self.person_class_ids = tuple(person_class_ids)
        self.max_detections = max_detections
        self.max_box_fraction = max_box_fraction
        self._threads = threads
        self._sessions: OrderedDict[tuple[int, int], _Session] = OrderedDict()
        width, height = frame_size
        self._warm_up(np.full((height, width, 3), yolo.PAD_VALUE, np.uint8))

    @classmethod
    def from_config(cls, config: DetectorConfig) -> OnnxDetector:
        """Build from the ``[detector]`` section (``model`` = "int8", "fp32" or a path)."""
        return cls(
            resolve_detector_model(config.model, config.input_size),
            config.input_size,
            threads=config.threads,
            score_threshold=config.score_threshold,
            nms_iou=config.nms_iou,
            person_class_ids=config.person_class_ids,
            max_detections=config.max_detections,
            max_box_fraction=config.max_box_fraction,
            frame_size=config.frame_size,
        )

    def _warm_up(self, image: np.ndarray) -> None:
        output, _ = self.raw_output(image)
        try:
            yolo.check_output_layout(output, self.person_class_ids)
        except ModelError as error:
            raise ModelError(f"{self.model_path}: {error}") from None

    def _session(self, shape: tuple[int, int]) -> _Session:
        """The session for an input ``(height, width)``, built (and the oldest dropped) if new."""
        session = self._sessions.get(shape)
        if session is not None:
            self._sessions.move_to_end(shape)
            return session
        model = derived_model(self.model_path, f"{shape[0]}x{shape[1]}",
                              lambda path: load_detection_model(path, shape))
        session = _Session(cpu_session(model, self._threads), self.model_path)
        self._sessions[shape] = session
        while len(self._sessions) > MAX_SESSIONS:
            self._sessions.popitem(last=False)
        return session

    def preprocess(self, image: np.ndarray, shape: tuple[int, int] | None = None
                   ) -> tuple[np.ndarray, yolo.Letterbox]:
        """Letterbox a BGR image to the ``(1, 3, H, W)`` RGB input in ``[0, 1]``.

        Args:
            shape: input ``(height, width)`` [px]; default the image's rectangle
                (:func:`robot_runtime.perception.yolo.input_shape`).
        """
        image = check_image(image)
        shape = shape or yolo.input_shape(image.shape[0], image.shape[1], self.input_size)
        geometry = yolo.letterbox_geometry(image.shape[0], image.shape[1], self.input_size, shape)
        if (geometry.new_height, geometry.new_width) != image.shape[:2]:
            image = cv2.resize(image, (geometry.new_width, geometry.new_height),
                               interpolation=cv2.INTER_LINEAR)
        canvas = np.full((*shape, 3), yolo.PAD_VALUE, dtype=np.uint8)
        canvas[geometry.top:geometry.top + geometry.new_height,
               geometry.left:geometry.left + geometry.new_width] = image
        chw = canvas[:, :, ::-1].transpose(2, 0, 1)[None]
        tensor = np.multiply(chw, 1.0 / 255.0, dtype=self._session(shape).input_dtype)
        return np.ascontiguousarray(tensor), geometry

    def raw_output(self, image: np.ndarray) -> tuple[np.ndarray, yolo.Letterbox]:
        """The model's ``(1, 4+nc, N)`` output for an image, and the letterbox used."""
        tensor, geometry = self.preprocess(image)
        return self._session((geometry.input_height, geometry.input_width)).run(tensor), geometry

    def detect(self, image: np.ndarray) -> list[Detection]:
        """People in a BGR image, boxes in its pixels, best score first.

        Raises:
            InputError: not a non-empty ``(H, W, 3)`` uint8 image.
        """
        output, geometry = self.raw_output(image)
        return yolo.postprocess(output, geometry, self.person_class_ids, self.score_threshold,
                                self.nms_iou, self.max_detections, self.max_box_fraction)


class _Session:
    """One onnxruntime session of the detector (one input shape) and its input's name, type."""

    def __init__(self, session: ort.InferenceSession, model_path: Path) -> None:
        self._session = session
        self._model_path = model_path
        model_input = session.get_inputs()[0]
        if model_input.type not in ("tensor(float)", "tensor(float16)"):
            raise ModelError(f"{model_path}: expected a float image input, "
                             f"got {model_input.type}")
        self.input_name: str = model_input.name
        self.input_dtype = np.float16 if model_input.type == "tensor(float16)" else np.float32

    def run(self, tensor: np.ndarray) -> np.ndarray:
        try:
            output = self._session.run(None, {self.input_name: tensor})[0]
        except Exception as error:  # onnxruntime's own exception types
            raise ModelError(f"{self._model_path}: inference failed: {error}") from None
        return np.asarray(output, dtype=np.float32)
