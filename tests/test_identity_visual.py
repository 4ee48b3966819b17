"""The identity stage in ve-sp mode with the real models: a crop's observation carries the
128-D visual embedding (the describer still runs), the store keeps it, a restart reloads it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from robot_runtime.config import DaemonConfig
from robot_runtime.daemon.components import build_identity
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.perception.keyframes import Crop
from robot_runtime.perception.visual import build_visual_embedder
from storage.store import Store

BOX = (300.0, 100.0, 420.0, 400.0)


def ve_sp_config(data_dir: Path) -> DaemonConfig:
    return DaemonConfig.model_validate({
        "robot": {"id": "r1", "data_dir": str(data_dir)},
        "pipeline": {"embedding": "visual"},
        "clustering": {"mode": "visual"},
    })


def person_crops(vtest_path: Path, frames: int = 2) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(vtest_path))
    crops = []
    for _ in range(frames):
        ok, image = capture.read()
        assert ok
        crops.append(np.ascontiguousarray(image[100:400, 300:420]))
    capture.release()
    return crops


def test_visual_observations_are_stored_and_reloaded(tmp_path: Path, vtest_path: Path) -> None:
    config = ve_sp_config(tmp_path)
    first, second = person_crops(vtest_path)
    expected = build_visual_embedder(config.visual).embed([first])[0]
    with Store.open(tmp_path / "store.sqlite", config.store.limits(), "r1") as store:
        stage = build_identity(config, store, DaemonStatus())
        obs = stage.observe(Crop(1, 0, 0.0, BOX, first, 0.9))
        assert obs is not None and obs.text  # described as well
        assert obs.embedding.shape == (128,)
        assert float(obs.embedding @ expected) > 0.999  # the crop's visual embedding
        (cluster,) = store.clusters()
        assert cluster.embedding.shape == (384,)  # the summary's MiniLM embedding (text queries)
    with Store.open(tmp_path / "store.sqlite", config.store.limits(), "r1") as store:
        (member,) = store.members(cluster.cluster_id)
        assert member.embedding.shape == (128,)
        assert float(member.embedding @ expected) > 0.99  # stored at the store's precision
        restarted = build_identity(config, store, DaemonStatus())
        assert restarted.engine.embedding_dims() == (384, 128)
        # a new track of the same person, one frame later, joins the reloaded cluster
        again = restarted.observe(Crop(2, 1, 0.04, BOX, second, 0.9))
        assert again is not None
        assert store.stats()["observations"] == 2
        assert {c.cluster_id for c in store.clusters()} == {cluster.cluster_id}
