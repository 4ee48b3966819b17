"""SQL bodies of the writer's operations, run inside its transaction (see :mod:`storage.store`).

Encoding and validation (:func:`observation_row`, :func:`cluster_row`) happen before the
transaction starts, so a bad record never opens one; the ``insert_*``/``upsert_*`` functions take
an open connection and never commit.
"""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Callable, Sequence

from storage import codec
from tdsp_core.errors import InputError
from tdsp_core.types import ClusterRecord, Observation
from tdsp_core.votes import votes_of

NoteOrigin = Callable[[sqlite3.Connection, str, int], None]
#: Row layout of :func:`observation_row` (the ``observations`` columns, in order).
OBSERVATION_COLUMNS = (
    "obs_id, origin, seq, cluster_id, track_id, t, frame, x1, y1, x2, y2, text, attributes, "
    "embedding, embedding_scale, confidence, thumbnail, slot_confidence"
)
_THUMBNAIL = 16
#: Largest blob of :func:`put_state` [bytes], and the longest name [characters].
MAX_STATE_BYTES = 8 << 20
MAX_STATE_NAME = 64
_CHUNK = 500  # ids per "IN (...)" lookup, well under SQLite's variable limit


def observation_row(obs: Observation, cluster_id: str, dtype: str, max_thumbnail: int) -> tuple:
    """Validate and encode one observation; thumbnails over ``max_thumbnail`` bytes are dropped.

    Raises:
        InputError: a box that is not 4 finite numbers, a non-finite time, a bad embedding.
    """
    if len(obs.box) != 4 or not all(math.isfinite(v) for v in obs.box):
        raise InputError(f"observation {obs.obs_id}: box must be 4 finite numbers, got {obs.box}")
    if not math.isfinite(obs.t):
        raise InputError(f"observation {obs.obs_id}: time must be finite, got {obs.t}")
    try:
        blob, scale = codec.encode_embedding(obs.embedding, dtype)
    except ValueError as error:
        raise InputError(f"observation {obs.obs_id}: {error}") from None
    thumbnail = obs.thumbnail if obs.thumbnail and len(obs.thumbnail) <= max_thumbnail else None
    try:
        slot_confidence = codec.encode_slot_confidence(obs.slot_confidence)
    except ValueError as error:
        raise InputError(f"observation {obs.obs_id}: {error}") from None
    x1, y1, x2, y2 = (float(v) for v in obs.box)
    return (
        obs.obs_id, obs.origin, int(obs.seq), cluster_id, int(obs.track_id), float(obs.t),
        int(obs.frame), x1, y1, x2, y2, obs.text, codec.encode_attributes(obs.attributes),
        blob, scale, float(obs.confidence), thumbnail,
        slot_confidence,
    )  # fmt: skip


def thumbnail_refused(obs: Observation, row: tuple) -> bool:
    """True when ``obs`` carried a thumbnail that :func:`observation_row` dropped."""
    return bool(obs.thumbnail) and row[_THUMBNAIL] is None


def cluster_row(record: ClusterRecord, dtype: str) -> tuple:
    """Validate and encode a cluster record (the first 10 ``clusters`` columns and
    ``merge_notes``)."""
    try:
        blob, scale = codec.encode_embedding(record.embedding, dtype)
    except ValueError as error:
        raise InputError(f"cluster {record.cluster_id}: {error}") from None
    if not (math.isfinite(record.first_seen) and math.isfinite(record.last_seen)):
        raise InputError(f"cluster {record.cluster_id}: first/last seen must be finite")
    return (
        record.cluster_id, record.summary, blob, scale,
        codec.encode_votes(record.attribute_votes), int(record.member_count),
        float(record.first_seen), float(record.last_seen), codec.encode_robots(record.robots),
        int(record.revision), codec.encode_notes(record.merge_notes),
    )  # fmt: skip


def resolve_all(conn: sqlite3.Connection, cluster_ids: set[str]) -> dict[str, str]:
    """Map every id to the live cluster it stands for (itself when not merged away)."""
    out = {cid: cid for cid in cluster_ids}
    ids = sorted(cluster_ids)
    for start in range(0, len(ids), _CHUNK):
        chunk = ids[start : start + _CHUNK]
        marks = ", ".join("?" * len(chunk))
        query = f"SELECT alias, cluster_id FROM cluster_aliases WHERE alias IN ({marks})"
        out.update(conn.execute(query, chunk).fetchall())
    return out


def _held_ids(conn: sqlite3.Connection, obs_ids: list[str]) -> set[str]:
    held: set[str] = set()
    for start in range(0, len(obs_ids), _CHUNK):
        chunk = obs_ids[start : start + _CHUNK]
        marks = ", ".join("?" * len(chunk))
        query = f"SELECT obs_id FROM observations WHERE obs_id IN ({marks})"
        held.update(r[0] for r in conn.execute(query, chunk))
    return held


def insert_observations(
    conn: sqlite3.Connection, rows: Sequence[tuple], note_origin: NoteOrigin
) -> int:
    """Insert encoded rows (skipping ids already held), updating their clusters; returns count.

    Rows addressed to a merged-away cluster go to its absorber; unknown clusters are created
    from their first observation. Each touched cluster gets ``member_count`` + new members,
    its time span and robots widened, ``revision`` + 1.
    """
    held = _held_ids(conn, [r[0] for r in rows])
    fresh: dict[str, tuple] = {}
    for row in rows:
        if row[0] not in held:
            fresh.setdefault(row[0], row)
    if not fresh:
        return 0
    targets = resolve_all(conn, {r[3] for r in fresh.values()})
    by_cluster: dict[str, list[tuple]] = {}
    for row in fresh.values():
        by_cluster.setdefault(targets[row[3]], []).append(row)
    for cluster_id, members in by_cluster.items():
        _ensure_cluster(conn, cluster_id, members[0])
    conn.executemany(
        f"INSERT INTO observations ({OBSERVATION_COLUMNS}) VALUES ({', '.join('?' * 18)})",
        [r[:3] + (targets[r[3]],) + r[4:] for r in fresh.values()],
    )
    for cluster_id, members in by_cluster.items():
        _touch_cluster(conn, cluster_id, members)
    top: dict[str, int] = {}
    for row in fresh.values():
        top[row[1]] = max(top.get(row[1], 0), row[2])
    for origin, seq in top.items():
        note_origin(conn, origin, seq)
    return len(fresh)


def _ensure_cluster(conn: sqlite3.Connection, cluster_id: str, row: tuple) -> None:
    """Create a provisional cluster from an observation row when ``cluster_id`` is unknown."""
    attributes = codec.decode_attributes(row[12])
    conn.execute(
        "INSERT OR IGNORE INTO clusters (cluster_id, summary, embedding, embedding_scale, "
        "attribute_votes, member_count, first_seen, last_seen, robots, revision) "
        "VALUES (?, ?, ?, ?, ?, 0, ?, ?, '[]', 0)",
        (
            cluster_id, row[11], row[13], row[14],
            codec.encode_votes(votes_of(attributes)), row[5], row[5],
        ),
    )  # fmt: skip


def _touch_cluster(conn: sqlite3.Connection, cluster_id: str, members: list[tuple]) -> None:
    robots_text = conn.execute(
        "SELECT robots FROM clusters WHERE cluster_id = ?", (cluster_id,)
    ).fetchone()[0]
    robots = codec.decode_robots(robots_text) | {m[1] for m in members}
    conn.execute(
        "UPDATE clusters SET member_count = member_count + ?, first_seen = min(first_seen, ?), "
        "last_seen = max(last_seen, ?), robots = ?, revision = revision + 1 "
        "WHERE cluster_id = ?",
        (
            len(members), min(m[5] for m in members), max(m[5] for m in members),
            codec.encode_robots(robots), cluster_id,
        ),
    )  # fmt: skip


def upsert_cluster(conn: sqlite3.Connection, row: tuple) -> bool:
    """Insert or replace a cluster from :func:`cluster_row`; False if it was merged away.

    The stored revision becomes ``max(record.revision, stored revision + 1)``; the trigger-kept
    totals (kept counts and bytes) are untouched.
    """
    if resolve_all(conn, {row[0]})[row[0]] != row[0]:
        return False
    conn.execute(
        "INSERT INTO clusters (cluster_id, summary, embedding, embedding_scale, "
        "attribute_votes, member_count, first_seen, last_seen, robots, revision, merge_notes) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(cluster_id) DO UPDATE SET "
        "summary = excluded.summary, embedding = excluded.embedding, "
        "embedding_scale = excluded.embedding_scale, "
        "attribute_votes = excluded.attribute_votes, "
        "member_count = excluded.member_count, first_seen = excluded.first_seen, "
        "last_seen = excluded.last_seen, robots = excluded.robots, "
        "revision = max(excluded.revision, clusters.revision + 1), "
        "merge_notes = excluded.merge_notes",
        row,
    )
    return True


def put_state(conn: sqlite3.Connection, name: str, state: bytes, saved_at: float) -> None:
    """Insert or replace the ``core_state`` row ``name`` (one row per name).

    Raises:
        InputError: an empty or overlong name, or a blob over :data:`MAX_STATE_BYTES`.
    """
    if not name or len(name) > MAX_STATE_NAME:
        raise InputError(f"core state: a name of 1..{MAX_STATE_NAME} characters, got {name!r}")
    if len(state) > MAX_STATE_BYTES:
        raise InputError(f"core state {name}: {len(state)} bytes, at most {MAX_STATE_BYTES}")
    conn.execute("INSERT OR REPLACE INTO core_state (name, saved_at, state) VALUES (?, ?, ?)",
                 (name, float(saved_at), bytes(state)))
