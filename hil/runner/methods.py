"""The methods compared in HIL experiments, as robot configurations.

- ``td-sp``: the project's default clustering (hybrid similarity, cannot-links, consolidation);
- ``paper``: the published method (cosine threshold on sentence embeddings);
- ``ve-sp``: the visual-embedding baseline (clusters compare visual embeddings of the crops).

Every HIL robot describes with ``phrasing = "varied"``, as a VLM words the same person
differently from view to view (the paraphrase problem the paper reports).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from robot_runtime.config.toml_writer import to_toml
from tdsp_core.errors import ConfigError

METHODS: dict[str, dict[str, dict[str, Any]]] = {
    "td-sp": {"clustering": {"mode": "hybrid"}},
    "paper": {"clustering": {"mode": "paper"}},
    "ve-sp": {"pipeline": {"embedding": "visual"}, "clustering": {"mode": "visual"}},
}


def robot_config(method: str, robot: int, seed: int, data_dir: Path, camera_url: str,
                 base_url: str, transport: str, query_socket: Path, detector: str,
                 input_size: int, fps: float,
                 overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 communication: bool = True, range_m: float = 3.0,
                 hfov_deg: float = 58.0) -> str:
    """The TOML configuration of HIL robot ``robot`` for ``method``, then ``overrides``.

    ``communication`` is the scenario's ``[communication] enabled``: without it the daemon does
    not start the swarm exchange at all (no announces, no sync), rather than talking to a radio
    that drops everything. ``range_m`` is the scenario's radio range: the daemon syncs with the
    peers it hears within it (``exchange.range_m``, as a deployment sets it to its radio's).
    ``hfov_deg`` is the rendered camera's field of view, as a deployment sets its camera's.
    """
    sections: dict[str, dict[str, Any]] = {
        "robot": {"id": f"r{robot}", "data_dir": data_dir},
        "camera": {"url": camera_url, "fps": fps, "hfov_deg": hfov_deg},
        "base": {"url": base_url},
        "detector": {"model": detector, "input_size": input_size},
        # The packaged detector scores rendered figures low (median ~0.36): with BoT-SORT's
        # track_high 0.6 / new_track 0.7, 200 frames of a 4-person room (seed 0, 320 px, fp32)
        # tracked recall 0.44, MOTA 0.41, IDF1 0.50; with 0.3 / 0.3 recall 0.81, MOTA 0.69,
        # IDF1 0.59 (more switches: 4 vs 1; clustering joins the fragments).
        "tracker": {"track_high": 0.3, "new_track": 0.3},
        "describer": {"name": "attributes", "phrasing": "varied", "seed": seed * 1000 + robot},
        "exchange": {"enabled": communication, "transport": transport, "share_images": True,
                     "range_m": range_m},
        "query": {"socket": query_socket},
        "exploration": {"seed": seed * 1000 + robot},
        "pipeline": {"scheduling": "lockstep"},
    }
    for section, values in [*METHODS[method].items(), *(overrides or {}).items()]:
        sections.setdefault(section, {}).update(values)
    return to_toml(sections)


def parse_overrides(assignments: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["clustering.hybrid_threshold=1.0", ...]`` -> ``{"clustering": {...}}`` (TOML values).

    Raises:
        ConfigError: not ``SECTION.KEY=VALUE``, or the value is not a TOML value.
    """
    out: dict[str, dict[str, Any]] = {}
    for assignment in assignments:
        key, sep, raw = assignment.partition("=")
        section, dot, name = key.strip().partition(".")
        if not (sep and dot and section and name and raw.strip()):
            raise ConfigError(f"--set: expected SECTION.KEY=VALUE, got {assignment!r}")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare word: a string
        out.setdefault(section, {})[name] = value
    return out
