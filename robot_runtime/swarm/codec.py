"""Message bodies of the swarm exchange: msgpack maps with short keys, checked on receipt.

Pure (msgpack, numpy, standard library). Every decoder validates types, sizes and vocabularies
and raises :class:`ProtocolError` on anything else, so a malformed or hostile body never reaches
the store. Embeddings travel as float16 bytes; thumbnails only when the sender shares images.

Kinds (the envelope's ``kind`` field, see :mod:`robot_runtime.swarm.auth`):

=========  ==============  ====================================================================
kind       name            body
=========  ==============  ====================================================================
1          announce        ``{"pose": [x, y, theta], "vv": {origin: seq}}``
2          sync_request    ``{"to": robot, "vv": {origin: seq}}``: send me what I lack
3          sync_chunk      ``{"to", "ranges": {origin: [from_excl, to_incl]}, "obs": [...],
                           "clusters": [...], "merges": [...], "last": bool}``
4          query           ``{"qid": str, "text": str, "k": int}``
5          answer          ``{"qid", "to", "results": [{"cluster_id", "summary", "score",
                           "members", "thumbnail"}]}``
=========  ==============  ====================================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

from robot_runtime.attributes import PersonAttributes
from robot_runtime.errors import ProtocolError
from robot_runtime.types import ClusterRecord, MergeRecord, Observation

ANNOUNCE, SYNC_REQUEST, SYNC_CHUNK, QUERY, ANSWER = 1, 2, 3, 4, 5
KINDS = {
    ANNOUNCE: "announce",
    SYNC_REQUEST: "sync_request",
    SYNC_CHUNK: "sync_chunk",
    QUERY: "query",
    ANSWER: "answer",
}

MAX_ID = 80  # characters in a robot, observation or cluster id
MAX_TEXT = 1_000  # characters in a description or summary
MAX_THUMBNAIL = 256 * 1024  # bytes
MAX_ORIGINS = 256  # entries in a version vector
MAX_DIM = 2_048  # embedding dimension


def pack(body: Mapping[str, Any]) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


def unpack(data: bytes, max_items: int = 100_000) -> dict[str, Any]:
    """Decode a msgpack map with bounded container sizes; anything else is a ProtocolError."""
    try:
        body = msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            max_array_len=max_items,
            max_map_len=max_items,
            max_str_len=len(data),
            max_bin_len=len(data),
        )
    except Exception as error:  # msgpack raises several unrelated types
        raise ProtocolError(f"undecodable body: {type(error).__name__}") from None
    if not isinstance(body, dict):
        raise ProtocolError(f"body must be a map, got {type(body).__name__}")
    return body


# --- field checks ---------------------------------------------------------------------------


def _field(body: Mapping[str, Any], key: str, kind: type | tuple[type, ...]) -> Any:
    if key not in body:
        raise ProtocolError(f"missing field {key!r}")
    value = body[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        raise ProtocolError(f"field {key!r}: unexpected {type(value).__name__}")
    return value


def _ident(body: Mapping[str, Any], key: str) -> str:
    value = _field(body, key, str)
    if not 0 < len(value) <= MAX_ID:
        raise ProtocolError(f"field {key!r}: id of {len(value)} characters")
    return value


def _number(body: Mapping[str, Any], key: str) -> float:
    value = float(_field(body, key, (int, float)))
    if not math.isfinite(value):
        raise ProtocolError(f"field {key!r}: not finite")
    return value


def _count(body: Mapping[str, Any], key: str) -> int:
    value = _field(body, key, int)
    if value < 0 or value >= 1 << 62:
        raise ProtocolError(f"field {key!r}: out of range {value}")
    return value


def _text(body: Mapping[str, Any], key: str, limit: int = MAX_TEXT) -> str:
    value = _field(body, key, str)
    if len(value) > limit:
        raise ProtocolError(f"field {key!r}: {len(value)} characters > {limit}")
    return value


def encode_embedding(vector: np.ndarray) -> bytes:
    return np.asarray(vector, dtype="<f2").tobytes()


def decode_embedding(data: Any) -> np.ndarray:
    if not isinstance(data, bytes) or len(data) % 2 or not 0 < len(data) // 2 <= MAX_DIM:
        raise ProtocolError("embedding: expected float16 bytes")
    vector = np.frombuffer(data, dtype="<f2").astype(np.float32)
    if not np.all(np.isfinite(vector)):
        raise ProtocolError("embedding: not finite")
    norm = float(np.linalg.norm(vector))
    return vector / norm if norm > 0 else vector


def decode_version_vector(value: Any) -> dict[str, int]:
    if not isinstance(value, dict) or len(value) > MAX_ORIGINS:
        raise ProtocolError("version vector: expected a bounded map")
    vector = {}
    for origin, seq in value.items():
        if not isinstance(origin, str) or not 0 < len(origin) <= MAX_ID:
            raise ProtocolError("version vector: bad origin id")
        if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
            raise ProtocolError(f"version vector: bad sequence for {origin!r}")
        vector[origin] = seq
    return vector


# --- records --------------------------------------------------------------------------------


def encode_observation(obs: Observation, cluster_id: str, with_thumbnail: bool) -> dict[str, Any]:
    return {
        "id": obs.obs_id,
        "o": obs.origin,
        "s": obs.seq,
        "tr": obs.track_id,
        "t": obs.t,
        "f": obs.frame,
        "b": [float(v) for v in obs.box],
        "x": obs.text,
        "a": obs.attributes.to_dict(),
        "e": encode_embedding(obs.embedding),
        "c": obs.confidence,
        "cl": cluster_id,
        "th": obs.thumbnail if with_thumbnail and obs.thumbnail else None,
    }


def decode_observation(body: Any) -> tuple[Observation, str]:
    if not isinstance(body, dict):
        raise ProtocolError("observation: expected a map")
    origin, seq = _ident(body, "o"), _count(body, "s")
    obs_id = _ident(body, "id")
    if obs_id != f"{origin}:{seq}":
        raise ProtocolError(f"observation id {obs_id!r} does not match origin and sequence")
    box = _field(body, "b", list)
    if len(box) != 4 or not all(isinstance(v, int | float) and math.isfinite(v) for v in box):
        raise ProtocolError("observation: box must be 4 finite numbers")
    try:
        attributes = PersonAttributes.from_dict(_field(body, "a", dict))
    except ValueError as error:
        raise ProtocolError(f"observation attributes: {error}") from None
    thumbnail = body.get("th")
    if thumbnail is not None and (
        not isinstance(thumbnail, bytes) or len(thumbnail) > MAX_THUMBNAIL
    ):
        raise ProtocolError("observation: thumbnail must be JPEG bytes within bounds")
    track_id = _field(body, "tr", int)
    obs = Observation(
        obs_id=obs_id,
        origin=origin,
        seq=seq,
        track_id=track_id,
        t=_number(body, "t"),
        frame=_count(body, "f"),
        box=(box[0], box[1], box[2], box[3]),
        text=_text(body, "x"),
        attributes=attributes,
        embedding=decode_embedding(body.get("e")),
        confidence=_number(body, "c"),
        thumbnail=thumbnail,
    )
    return obs, _ident(body, "cl")


def encode_cluster(record: ClusterRecord) -> dict[str, Any]:
    return {
        "id": record.cluster_id,
        "x": record.summary,
        "e": encode_embedding(record.embedding),
        "v": record.attribute_votes,
        "n": record.member_count,
        "t0": record.first_seen,
        "t1": record.last_seen,
        "r": sorted(record.robots),
        "rev": record.revision,
    }


def decode_cluster(body: Any) -> ClusterRecord:
    if not isinstance(body, dict):
        raise ProtocolError("cluster: expected a map")
    votes = _field(body, "v", dict)
    clean_votes: dict[str, dict[str, float]] = {}
    for key, table in votes.items():
        if not isinstance(key, str) or not isinstance(table, dict) or len(table) > 64:
            raise ProtocolError("cluster: bad attribute votes")
        clean_votes[key] = {}
        for value, weight in table.items():
            if not isinstance(value, str) or not isinstance(weight, int | float):
                raise ProtocolError("cluster: bad attribute vote")
            clean_votes[key][value] = float(weight)
    robots = _field(body, "r", list)
    if len(robots) > MAX_ORIGINS or not all(
        isinstance(r, str) and 0 < len(r) <= MAX_ID for r in robots
    ):
        raise ProtocolError("cluster: bad robot list")
    return ClusterRecord(
        cluster_id=_ident(body, "id"),
        summary=_text(body, "x"),
        embedding=decode_embedding(body.get("e")),
        attribute_votes=clean_votes,
        member_count=_count(body, "n"),
        first_seen=_number(body, "t0"),
        last_seen=_number(body, "t1"),
        robots=frozenset(robots),
        revision=_count(body, "rev"),
    )


def encode_merge(merge: MergeRecord) -> dict[str, Any]:
    return {"a": merge.absorbed, "i": merge.into, "t": merge.t, "o": merge.origin, "s": merge.seq}


def decode_merge(body: Any) -> MergeRecord:
    if not isinstance(body, dict):
        raise ProtocolError("merge: expected a map")
    return MergeRecord(
        absorbed=_ident(body, "a"),
        into=_ident(body, "i"),
        t=_number(body, "t"),
        origin=_ident(body, "o"),
        seq=_count(body, "s"),
    )


# --- message bodies -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Announce:
    pose: tuple[float, float, float]
    vector: dict[str, int]


@dataclass(frozen=True, slots=True)
class SyncRequest:
    to: str
    vector: dict[str, int]


@dataclass(frozen=True, slots=True)
class SyncChunk:
    to: str
    ranges: dict[str, tuple[int, int]]
    observations: list[tuple[Observation, str]]
    clusters: list[ClusterRecord]
    merges: list[MergeRecord]
    last: bool


def encode_announce(message: Announce) -> bytes:
    return pack({"pose": list(message.pose), "vv": message.vector})


def decode_announce(data: bytes) -> Announce:
    body = unpack(data, max_items=MAX_ORIGINS)
    pose = _field(body, "pose", list)
    if len(pose) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) for v in pose):
        raise ProtocolError("announce: pose must be 3 finite numbers")
    return Announce(
        pose=(float(pose[0]), float(pose[1]), float(pose[2])),
        vector=decode_version_vector(body.get("vv")),
    )


def encode_sync_request(message: SyncRequest) -> bytes:
    return pack({"to": message.to, "vv": message.vector})


def decode_sync_request(data: bytes) -> SyncRequest:
    body = unpack(data, max_items=MAX_ORIGINS)
    return SyncRequest(to=_ident(body, "to"), vector=decode_version_vector(body.get("vv")))


def encode_chunk_parts(
    to: str,
    ranges: Mapping[str, tuple[int, int]],
    observations: list[dict],
    clusters: list[dict],
    merges: list[dict],
    last: bool,
) -> bytes:
    return pack(
        {
            "to": to,
            "ranges": {o: list(r) for o, r in ranges.items()},
            "obs": observations,
            "clusters": clusters,
            "merges": merges,
            "last": last,
        }
    )


def chunk_recipient(data: bytes) -> str:
    """The ``to`` of a chunk body, without decoding its events (chunks for others are skipped)."""
    return _ident(unpack(data), "to")


def decode_sync_chunk(data: bytes) -> SyncChunk:
    body = unpack(data)
    ranges_raw = _field(body, "ranges", dict)
    if len(ranges_raw) > MAX_ORIGINS:
        raise ProtocolError("sync chunk: too many ranges")
    ranges: dict[str, tuple[int, int]] = {}
    for origin, span in ranges_raw.items():
        if (
            not isinstance(origin, str)
            or not isinstance(span, list)
            or len(span) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in span)
            or span[0] > span[1]
        ):
            raise ProtocolError("sync chunk: bad range")
        ranges[origin] = (span[0], span[1])
    observations = [decode_observation(item) for item in _field(body, "obs", list)]
    for obs, _ in observations:
        span = ranges.get(obs.origin)
        if span is None or not span[0] < obs.seq <= span[1]:
            raise ProtocolError(f"sync chunk: observation {obs.obs_id} outside its range")
    merges = [decode_merge(item) for item in _field(body, "merges", list)]
    for merge in merges:
        span = ranges.get(merge.origin)
        if span is None or not span[0] < merge.seq <= span[1]:
            raise ProtocolError("sync chunk: merge outside its range")
    return SyncChunk(
        to=_ident(body, "to"),
        ranges=ranges,
        observations=observations,
        clusters=[decode_cluster(item) for item in _field(body, "clusters", list)],
        merges=merges,
        last=bool(_field(body, "last", bool)),
    )


@dataclass(frozen=True, slots=True)
class Query:
    qid: str
    text: str
    k: int


@dataclass(frozen=True, slots=True)
class Answer:
    qid: str
    to: str
    results: list[dict[str, Any]]  # cluster_id, summary, score, members, thumbnail (bytes|None)


def encode_query(message: Query) -> bytes:
    return pack({"qid": message.qid, "text": message.text, "k": message.k})


def decode_query(data: bytes) -> Query:
    body = unpack(data, max_items=16)
    k = _count(body, "k")
    if not 1 <= k <= 50:
        raise ProtocolError(f"query: k must be 1-50, got {k}")
    return Query(qid=_ident(body, "qid"), text=_text(body, "text"), k=k)


def encode_answer(message: Answer) -> bytes:
    return pack({"qid": message.qid, "to": message.to, "results": message.results})


def decode_answer(data: bytes) -> Answer:
    body = unpack(data, max_items=1_000)
    results = []
    for item in _field(body, "results", list)[:50]:
        if not isinstance(item, dict):
            raise ProtocolError("answer: result must be a map")
        thumbnail = item.get("thumbnail")
        if thumbnail is not None and (
            not isinstance(thumbnail, bytes) or len(thumbnail) > MAX_THUMBNAIL
        ):
            raise ProtocolError("answer: bad thumbnail")
        results.append(
            {
                "cluster_id": _ident(item, "cluster_id"),
                "summary": _text(item, "summary"),
                "score": _number(item, "score"),
                "members": _count(item, "members"),
                "thumbnail": thumbnail,
            }
        )
    return Answer(qid=_ident(body, "qid"), to=_ident(body, "to"), results=results)
