"""The daemon's configuration: one TOML file, one strict section per component.

Each component receives only its own section (``config.detector`` for the detector, ...), never
the whole tree and never an argparse namespace.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, model_validator

from robot_runtime.config.base import Section, load_model, parse_model, read_toml
from robot_runtime.config.base_link import BaseLinkConfig
from robot_runtime.config.camera import CameraConfig
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.config.describer import DescriberConfig, OpenAIBackendConfig
from robot_runtime.config.detector import DetectorConfig
from robot_runtime.config.embedder import EmbedderConfig
from robot_runtime.config.exchange import ExchangeConfig
from robot_runtime.config.exploration import ExplorationConfig
from robot_runtime.config.keyframes import KeyframesConfig
from robot_runtime.config.pipeline import PipelineConfig
from robot_runtime.config.query import QueryConfig
from robot_runtime.config.robot import RobotConfig
from robot_runtime.config.store import StoreConfig
from robot_runtime.config.summary import SummaryConfig
from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.config.visual import VisualConfig


class DaemonConfig(Section):
    """The whole robot configuration (``tdsp run --config FILE``)."""

    robot: RobotConfig = Field(default_factory=RobotConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    base: BaseLinkConfig = Field(default_factory=BaseLinkConfig)
    detector: DetectorConfig = Field(default_factory=DetectorConfig)
    tracker: TrackerConfig = Field(default_factory=TrackerConfig)
    keyframes: KeyframesConfig = Field(default_factory=KeyframesConfig)
    describer: DescriberConfig = Field(default_factory=DescriberConfig)
    embedder: EmbedderConfig = Field(default_factory=EmbedderConfig)
    clustering: ClusteringConfig = Field(default_factory=ClusteringConfig)
    summary: SummaryConfig = Field(default_factory=SummaryConfig)
    store: StoreConfig = Field(default_factory=StoreConfig)
    query: QueryConfig = Field(default_factory=QueryConfig)
    exchange: ExchangeConfig = Field(default_factory=ExchangeConfig)
    exploration: ExplorationConfig = Field(default_factory=ExplorationConfig)
    pipeline: PipelineConfig = Field(default_factory=PipelineConfig)
    visual: VisualConfig = Field(default_factory=VisualConfig)

    @model_validator(mode="after")
    def _visual_embeddings_cluster_visually(self) -> DaemonConfig:
        """Visual embeddings and the visual clustering mode go together (ve-sp).

        The text modes compare observations with summary-sentence embeddings, which a visual
        observation embedding cannot be compared with.
        """
        visual_embedding = self.pipeline.embedding == "visual"
        if visual_embedding != (self.clustering.mode == "visual"):
            raise ValueError(
                "pipeline.embedding = 'visual' and clustering.mode = 'visual' go together, got "
                f"pipeline.embedding = {self.pipeline.embedding!r}, "
                f"clustering.mode = {self.clustering.mode!r}"
            )
        return self


def load_config(path: str | Path) -> DaemonConfig:
    """Read and validate a daemon configuration file (raises ``ConfigError``)."""
    return load_model(DaemonConfig, path)


__all__ = [
    "BaseLinkConfig",
    "CameraConfig",
    "ClusteringConfig",
    "DaemonConfig",
    "DescriberConfig",
    "DetectorConfig",
    "EmbedderConfig",
    "ExchangeConfig",
    "ExplorationConfig",
    "KeyframesConfig",
    "OpenAIBackendConfig",
    "PipelineConfig",
    "QueryConfig",
    "RobotConfig",
    "Section",
    "StoreConfig",
    "SummaryConfig",
    "TrackerConfig",
    "VisualConfig",
    "load_config",
    "load_model",
    "parse_model",
    "read_toml",
]
