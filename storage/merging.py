"""Applying a merge record inside the store's write transaction (SQL side of ``record_merge``).

Cluster ids are kept as a flattened union-find: ``cluster_aliases`` maps every absorbed id
directly to its live cluster, so resolving is one lookup and re-pointing happens on merge.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable

from storage import codec
from tdsp_core.types import MergeRecord
from tdsp_core.votes import merge_survivor, merge_votes

_FOLD_COLUMNS = (
    "summary, embedding, embedding_scale, attribute_votes, member_count, first_seen, last_seen, "
    "robots, revision, merge_notes"
)


def resolve_in(conn: sqlite3.Connection, cluster_id: str) -> str:
    """The live cluster ``cluster_id`` stands for, inside an open transaction."""
    row = conn.execute(
        "SELECT cluster_id FROM cluster_aliases WHERE alias = ?", (cluster_id,)
    ).fetchone()
    return row[0] if row else cluster_id


def apply_merge(
    conn: sqlite3.Connection,
    merge: MergeRecord,
    note_origin: Callable[[sqlite3.Connection, str, int], None],
    fold_clusters: bool = True,
) -> bool:
    """Record ``merge`` and fold the absorbed cluster into the survivor; False if already held.

    Args:
        conn: the writer connection, inside a transaction.
        merge: the record (``absorbed`` -> ``into``).
        note_origin: updates the version vector for ``(origin, seq)``.
        fold_clusters: False: only record it (a peer's merge this robot's clustering refused).
    """
    held = conn.execute(
        "SELECT 1 FROM merges WHERE origin = ? AND seq = ?", (merge.origin, merge.seq)
    ).fetchone()
    if held:
        return False
    conn.execute(
        "INSERT INTO merges (origin, seq, absorbed, into_cluster, t) VALUES (?, ?, ?, ?, ?)",
        (merge.origin, int(merge.seq), merge.absorbed, merge.into, float(merge.t)),
    )
    note_origin(conn, merge.origin, int(merge.seq))
    if not fold_clusters:
        return True
    absorbed_root = resolve_in(conn, merge.absorbed)
    into_root = resolve_in(conn, merge.into)
    if absorbed_root == into_root:
        return True
    survivor, victim = merge_survivor(merge.absorbed, absorbed_root, into_root)
    fold(conn, victim, survivor)
    return True


def fold(conn: sqlite3.Connection, victim: str, survivor: str) -> None:
    """Move everything of cluster ``victim`` into ``survivor`` and alias ``victim`` to it."""
    select = f"SELECT {_FOLD_COLUMNS} FROM clusters WHERE cluster_id = ?"
    gone = conn.execute(select, (victim,)).fetchone()
    kept = conn.execute(select, (survivor,)).fetchone()
    if gone is not None and kept is None:  # survivor unknown here: it takes over the record
        conn.execute(
            f"INSERT INTO clusters (cluster_id, {_FOLD_COLUMNS}) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (survivor, *gone[:8], int(gone[8]) + 1, gone[9]),
        )
    elif gone is not None and kept is not None:
        votes = merge_votes(codec.decode_votes(kept[3]), codec.decode_votes(gone[3]))
        robots = codec.decode_robots(kept[7]) | codec.decode_robots(gone[7])
        notes = codec.decode_notes(kept[9]) + codec.decode_notes(gone[9])
        conn.execute(
            "UPDATE clusters SET attribute_votes = ?, member_count = ?, first_seen = ?, "
            "last_seen = ?, robots = ?, revision = ?, merge_notes = ? WHERE cluster_id = ?",
            (
                codec.encode_votes(votes),
                int(kept[4]) + int(gone[4]),
                min(kept[5], gone[5]),
                max(kept[6], gone[6]),
                codec.encode_robots(robots),
                max(int(kept[8]), int(gone[8])) + 1,
                codec.encode_notes(notes),
                survivor,
            ),
        )
    if gone is not None:
        conn.execute(
            "UPDATE observations SET cluster_id = ? WHERE cluster_id = ?", (survivor, victim)
        )
        conn.execute("DELETE FROM clusters WHERE cluster_id = ?", (victim,))
    conn.execute(
        "UPDATE cluster_aliases SET cluster_id = ? WHERE cluster_id = ?", (survivor, victim)
    )
    conn.execute(
        "INSERT OR REPLACE INTO cluster_aliases (alias, cluster_id) VALUES (?, ?)",
        (victim, survivor),
    )
