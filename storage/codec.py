"""Compact encodings of what the store keeps: embeddings, attributes, votes, robot sets.

Pure: standard library and numpy only. Embeddings are stored as little-endian float16 (2 bytes
per dimension, scale ``None``) or int8 with one float scale per vector (1 byte per dimension,
``x ~= q * scale``); both are re-normalized to unit length on decode, because quantization
shortens vectors slightly and the cosine similarity downstream assumes unit norm. Attributes are
JSON objects holding only the known slots (unknown slots are absent), readable from the
``sqlite3`` shell with ``json_extract``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable, Mapping

import numpy as np

from tdsp_core.attributes import ATTRIBUTE_KEYS, PersonAttributes
from tdsp_core.types import MERGE_NOTE_CHARS, MERGE_NOTES_KEPT

EMBEDDING_DTYPES: tuple[str, ...] = ("float16", "int8")


def encode_embedding(vector: np.ndarray, dtype: str) -> tuple[bytes, float | None]:
    """Encode a ``(D,)`` float vector.

    Args:
        vector: ``(D,)`` floats, normally L2-normalized.
        dtype: ``"float16"`` (scale ``None``) or ``"int8"`` (symmetric, one scale per vector).

    Returns:
        ``(blob, scale)``: ``2*D`` or ``D`` bytes, and the int8 scale or ``None`` for float16.

    Raises:
        ValueError: the vector is not 1-D, not finite, or ``dtype`` is unknown.
    """
    values = np.asarray(vector, dtype=np.float32)
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"embedding: expected a non-empty (D,) vector, got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError("embedding: contains NaN or infinity")
    if dtype == "float16":
        return values.astype("<f2").tobytes(), None
    if dtype == "int8":
        peak = float(np.max(np.abs(values)))
        scale = peak / 127.0 if peak > 0 else 1.0
        quantized = np.clip(np.rint(values / scale), -127, 127).astype(np.int8)
        return quantized.tobytes(), scale
    raise ValueError(
        f"embedding dtype: expected one of {', '.join(EMBEDDING_DTYPES)}, got {dtype!r}"
    )


def decode_embedding(blob: bytes, scale: float | None) -> np.ndarray:
    """Inverse of :func:`encode_embedding`: a ``(D,)`` float32 unit vector (zeros stay zeros).

    ``scale is None`` means float16, otherwise int8 times ``scale``.
    """
    if scale is None:
        values = np.frombuffer(blob, dtype="<f2").astype(np.float32)
    else:
        values = np.frombuffer(blob, dtype=np.int8).astype(np.float32) * np.float32(scale)
    norm = float(np.linalg.norm(values))
    return values / norm if norm > 0 else values


def decode_embeddings(rows: Iterable[tuple[bytes, float | None]]) -> np.ndarray:
    """Decode many ``(blob, scale)`` pairs into an ``(N, D)`` float32 array of unit rows.

    Vectorized (one ``frombuffer`` for all rows) when every row has the same encoding and
    size, which is the normal case; rows of mixed sizes raise ``ValueError``.
    """
    pairs = list(rows)
    if not pairs:
        return np.zeros((0, 0), dtype=np.float32)
    sizes = {len(blob) for blob, _ in pairs}
    kinds = {scale is None for _, scale in pairs}
    if len(sizes) != 1 or len(kinds) != 1:
        vectors = [decode_embedding(blob, scale) for blob, scale in pairs]
        if len({v.shape for v in vectors}) != 1:
            raise ValueError("embeddings of different dimensions cannot be stacked")
        return np.stack(vectors)
    joined = b"".join(blob for blob, _ in pairs)
    if kinds == {True}:
        values = np.frombuffer(joined, dtype="<f2").astype(np.float32).reshape(len(pairs), -1)
    else:
        scales = np.array([scale for _, scale in pairs], dtype=np.float32)[:, None]
        values = np.frombuffer(joined, dtype=np.int8).reshape(len(pairs), -1) * scales
    norms = np.linalg.norm(values, axis=1, keepdims=True)
    return values / np.where(norms > 0, norms, 1.0)


def decode_embedding_list(rows: Iterable[tuple[bytes, float | None]]) -> list[np.ndarray]:
    """Like :func:`decode_embeddings` but rows may differ in size (``(D_i,)`` arrays)."""
    pairs = list(rows)
    try:
        return list(decode_embeddings(pairs))
    except ValueError:
        return [decode_embedding(blob, scale) for blob, scale in pairs]


@functools.lru_cache(maxsize=4_096)  # bounded: attribute combinations repeat a lot
def encode_attributes(attributes: PersonAttributes) -> str:
    """Compact JSON of the known slots only (accessories as a sorted list)."""
    known = {k: v for k, v in attributes.to_dict().items() if v is not None}
    return json.dumps(known, separators=(",", ":"), sort_keys=True)


def decode_attributes(text: str) -> PersonAttributes:
    """Inverse of :func:`encode_attributes`; raises ``ValueError`` on junk."""
    data = json.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"attributes: expected a JSON object, got {type(data).__name__}")
    return PersonAttributes.from_dict(data)


def encode_slot_confidence(confidence: Mapping[str, float]) -> str:
    """Compact JSON of per-slot confidences, rounded to 3 digits.

    Raises:
        ValueError: a slot outside the schema or a confidence outside [0, 1].
    """
    if not confidence:
        return "{}"
    for slot, value in confidence.items():
        if slot not in ATTRIBUTE_KEYS or not 0.0 <= float(value) <= 1.0:
            raise ValueError(f"slot confidence: {slot}={value!r}")
    return json.dumps({k: round(float(v), 3) for k, v in confidence.items()},
                      separators=(",", ":"), sort_keys=True)


def decode_slot_confidence(text: str) -> dict[str, float]:
    """Inverse of :func:`encode_slot_confidence`; raises ``ValueError`` on junk."""
    data = json.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"slot confidence: expected a JSON object, got {type(data).__name__}")
    out = {str(k): float(v) for k, v in data.items()}
    encode_slot_confidence(out)  # validates
    return out


def encode_votes(votes: Mapping[str, Mapping[str, float]]) -> str:
    """JSON of ``{attribute key: {value: weight}}``."""
    clean = {str(k): {str(v): float(w) for v, w in inner.items()} for k, inner in votes.items()}
    return json.dumps(clean, separators=(",", ":"), sort_keys=True)


def decode_votes(text: str) -> dict[str, dict[str, float]]:
    """Inverse of :func:`encode_votes`."""
    data = json.loads(text)
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError("attribute_votes: expected a JSON object of objects")
    return data  # written by encode_votes: str keys, float weights


def encode_robots(robots: Iterable[str]) -> str:
    """Sorted JSON list of robot ids."""
    return json.dumps(sorted(set(robots)), separators=(",", ":"))


def decode_robots(text: str) -> frozenset[str]:
    """Inverse of :func:`encode_robots`."""
    data = json.loads(text)
    if not isinstance(data, list):
        raise ValueError("robots: expected a JSON list")
    return frozenset(str(r) for r in data)


def encode_notes(notes: Iterable[str]) -> str:
    """JSON list of the latest :data:`MERGE_NOTES_KEPT` merge explanations, each cut to
    :data:`MERGE_NOTE_CHARS` characters."""
    kept = [str(note)[:MERGE_NOTE_CHARS] for note in notes][-MERGE_NOTES_KEPT:]
    return json.dumps(kept, separators=(",", ":"), ensure_ascii=False)


def decode_notes(text: str) -> tuple[str, ...]:
    """Inverse of :func:`encode_notes` (bounded the same way); raises ``ValueError`` on junk."""
    data = json.loads(text)
    if not isinstance(data, list) or not all(isinstance(note, str) for note in data):
        raise ValueError("merge_notes: expected a JSON list of strings")
    return tuple(note[:MERGE_NOTE_CHARS] for note in data[-MERGE_NOTES_KEPT:])
