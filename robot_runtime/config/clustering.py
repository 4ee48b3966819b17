"""``[clustering]``: descriptions -> identities.

Three modes share one engine (``robot_runtime/clustering/engine.py``): ``paper`` is the published
rule (cosine between a new track's description and each cluster representative, one threshold);
``hybrid`` (default) adds slot-wise attribute agreement, cannot-link constraints and a periodic
consolidation pass. The hybrid defaults come from the sweep recorded in ``docs/clustering.md``.
``visual`` is the ``ve-sp`` baseline: the paper's rule on visual crop embeddings, compared with
each cluster's centroid of member embeddings (threshold from the sweep in ``docs/baseline.md``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class ClusteringConfig(Section):
    mode: Literal["hybrid", "paper", "visual"] = Field(
        "hybrid",
        description="'hybrid' (default, TD-SP), 'paper' (cosine threshold only) or 'visual' "
        "(ve-sp: cosine threshold on visual embeddings, needs pipeline.embedding = 'visual')",
    )
    threshold: float = Field(
        0.75,
        ge=-1,
        le=1,
        description="Paper mode: cosine above which a description joins a cluster",
    )
    visual_threshold: float = Field(
        0.65,
        ge=-1,
        le=1,
        description="Visual mode: cosine to a cluster's visual centroid above which a track joins",
    )
    hybrid_threshold: float = Field(
        1.75, ge=-5, le=5, description="Hybrid mode: combined score above which a track joins"
    )
    evidence: Literal["learned", "fixed"] = Field(
        "learned",
        description="Hybrid: 'learned' slot log-likelihood ratios (the robot learns how its "
        "describer confuses values: same-track pairs, co-visible tracks) or the 'fixed' rule",
    )
    evidence_prior: float = Field(
        300.0, gt=0, le=1e6, description="Hybrid, learned evidence: pseudo-pairs of each prior"
    )
    evidence_save_s: float = Field(
        60.0, ge=1, le=86_400,
        description="Hybrid, learned evidence: saved to the store at most this often (and at "
        "shutdown), restored at start [s]",
    )
    attribute_weight: float = Field(
        2.0, ge=0, le=10, description="Hybrid mode: weight of attribute agreement vs cosine"
    )
    conflict_penalty: float = Field(
        4.0, ge=0, le=20, description="Hybrid: agreement of a conflicting colour slot is -this"
    )
    consolidate_threshold: float = Field(
        2.0, ge=-5, le=5, description="Hybrid: score above which consolidation merges clusters"
    )
    attach_threshold: float = Field(
        1.2, ge=-5, le=5,
        description="Hybrid: a fragment of few views joins its best larger cluster above this",
    )
    attach_margin: float = Field(
        0.3, ge=0, le=10,
        description="Hybrid: ... when that cluster beats the next best by at least this",
    )
    attach_max_views: int = Field(
        2, ge=0, le=1000, description="Hybrid: largest fragment attached that way (0: off)"
    )
    attach_max_clash: float = Field(
        1.0, ge=0, le=10,
        description="Hybrid, learned evidence: ... unless one slot of the fragment clashes with "
        "a cluster of that group by more than this many nats (a confident 'red' vs 'green')",
    )
    continue_threshold: float = Field(
        0.0, ge=-5, le=5,
        description="Hybrid: a new track that the tracker says continues a track that ended "
        "moments before (tracker.continue_s) joins that track's cluster above this score, when "
        "no cluster reaches hybrid_threshold",
    )
    remote_threshold: float = Field(
        1.75, ge=-5, le=5,
        description="Hybrid: combined score above which a peer's cluster merges with a local one",
    )
    remote_margin: float = Field(
        0.0, ge=0, le=10,
        description="Hybrid: ... when that local cluster beats the next best by at least this "
        "(a ratio test against the many candidates a swarm brings; 0: off)",
    )
    peer_merge_threshold: float = Field(
        1.5, ge=-1000, le=5,
        description="Hybrid: a peer's merge record is applied only when the two clusters score "
        "at least this here and no cannot-link joins them; else both are kept apart here "
        "(-1000: apply every peer's merge)",
    )
    consolidate_every_s: float = Field(
        30.0, ge=0, le=3600, description="Period of the fragment-merging pass (0: off) [s]"
    )
    track_break_score: float = Field(
        -1.0, ge=-10, le=5, description="Hybrid: a track leaves its cluster below this score"
    )
    max_clusters: int = Field(
        20_000, ge=1, le=1_000_000, description="Clusters held in memory (stalest dropped)"
    )
    max_tracks: int = Field(
        4096, ge=16, le=1_000_000, description="Track -> cluster entries remembered"
    )
    max_links_per_track: int = Field(
        256, ge=1, le=100_000, description="Cannot-link partners remembered per track"
    )
    recent_descriptions: int = Field(
        16, ge=1, le=256, description="Member descriptions kept per cluster for summaries"
    )
