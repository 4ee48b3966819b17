"""Summarizers: member descriptions -> a representative sentence (port ``Summarizer``).

Chosen from the explicit ``SUMMARIZERS`` table by ``summary.name``; build one with
:func:`build_summarizer`.
"""

from __future__ import annotations

from collections.abc import Callable

from robot_runtime.config.summary import SummaryConfig
from robot_runtime.ports import Summarizer
from robot_runtime.summaries.consensus import ConsensusSummarizer
from robot_runtime.summaries.openai import OpenAISummarizer


def _consensus(config: SummaryConfig) -> Summarizer:
    return ConsensusSummarizer()


def _openai(config: SummaryConfig) -> Summarizer:
    return OpenAISummarizer(config.openai, max_members=config.max_members)


SUMMARIZERS: dict[str, Callable[[SummaryConfig], Summarizer]] = {
    "consensus": _consensus,
    "openai": _openai,
}


def build_summarizer(config: SummaryConfig) -> Summarizer:
    """The summarizer named by ``config.name``."""
    return SUMMARIZERS[config.name](config)


__all__ = ["SUMMARIZERS", "ConsensusSummarizer", "OpenAISummarizer", "build_summarizer"]
