"""What the engine's helper modules (:mod:`.remote`, :mod:`.consolidation`) use of it.

They reach :class:`robot_runtime.clustering.engine.ClusterEngine` only through :class:`Host`,
so they do not import the engine. Pure: typing only.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from robot_runtime.clustering.hybrid import HybridPolicy
from robot_runtime.clustering.paper import PaperPolicy
from robot_runtime.clustering.similarity import AttributeSpace
from robot_runtime.clustering.state import ClusterState
from robot_runtime.clustering.table import ClusterTable
from robot_runtime.clustering.visual import VisualPolicy
from robot_runtime.config.clustering import ClusteringConfig
from tdsp_core.types import MergeRecord
from tdsp_core.votes import Votes


class Host(Protocol):
    """The engine's table, policy, configuration, attribute space and merge-record maker."""

    table: ClusterTable
    policy: PaperPolicy | HybridPolicy | VisualPolicy
    config: ClusteringConfig
    space: AttributeSpace
    robot_id: str
    cluster_seq: int

    def absorb(self, survivor: ClusterState, absorbed: ClusterState, now: float,
               note: str = "") -> MergeRecord | None: ...

    def encode_votes(self, votes: Votes) -> np.ndarray: ...
