"""A query engine over a store file in this process (``tdsp query --db FILE``).

Loads the sentence embedder (``[embedder]`` of ``--config``, else its defaults) and the text
parser; used where no daemon is running, e.g. on a store copied off a robot.
"""

from __future__ import annotations

import importlib

from robot_runtime.config import DaemonConfig, EmbedderConfig, load_config
from robot_runtime.ports import Embedder
from robot_runtime.query.engine import ClusterSource, QueryEngine
from tdsp_core.errors import ModelError


def load_embedder(config: EmbedderConfig) -> Embedder:
    """The project's MiniLM embedder for ``config``."""
    try:  # onnxruntime and tokenizers load only here, not for `tdsp query --socket`
        module = importlib.import_module("robot_runtime.perception.embedder")
    except ImportError as error:
        raise ModelError(f"sentence embedder unavailable: {error}") from None
    return module.MiniLmEmbedder.from_config(config)


def local_engine(source: ClusterSource, config_path: str | None = None) -> QueryEngine:
    """A :class:`QueryEngine` over ``source`` with the configured embedder and parser."""
    return local_engine_for(source, load_config(config_path) if config_path else DaemonConfig())


def local_engine_for(source: ClusterSource, config: DaemonConfig,
                     embedder: Embedder | None = None) -> QueryEngine:
    """A :class:`QueryEngine` over ``source`` for a loaded configuration.

    ``embedder``: share one already loaded (onnxruntime sessions are thread-safe).
    """
    from robot_runtime.perception.textparse import parse_attributes

    embedder = embedder or load_embedder(config.embedder)
    return QueryEngine(
        source,
        embed=lambda texts: embedder.embed(texts),
        parse=parse_attributes,
        attribute_weight=config.query.attribute_weight,
        conflict_penalty=config.query.conflict_penalty,
        refresh_s=config.query.refresh_s,
    )
