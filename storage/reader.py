"""Read side of the cluster store: :class:`StoreReader`, shared by the writer and by readers.

``StoreReader.open_readonly(path)`` (also reachable as ``Store.open_readonly``) opens the file
with ``file:...?mode=ro``, for the query server and ``tdsp query --db FILE``: in WAL mode it sees
the last committed state and never blocks the writer (perception), nor is blocked by it. Every
SQLite failure surfaces as :class:`~tdsp_core.errors.StoreError`.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import threading
from collections.abc import Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from urllib.parse import quote

from storage import codec
from storage.migrations import LATEST_VERSION, current_version
from tdsp_core.errors import StoreError
from tdsp_core.types import ClusterRecord, MergeRecord, Observation

logger = logging.getLogger(__name__)

_OBS_COLUMNS = (
    "obs_id, origin, seq, track_id, t, frame, x1, y1, x2, y2, text, attributes, embedding, "
    "embedding_scale, confidence, thumbnail, cluster_id, slot_confidence"
)
_CLUSTER_COLUMNS = (
    "cluster_id, summary, embedding, embedding_scale, attribute_votes, member_count, "
    "first_seen, last_seen, robots, revision, merge_notes"
)
#: The same for a file opened read-only before migration 3 (no merge explanations yet).
_CLUSTER_COLUMNS_V2 = _CLUSTER_COLUMNS.replace("merge_notes", "'[]'")
#: The schema versions that added ``clusters.merge_notes`` and ``core_state``.
_MERGE_NOTES_VERSION = 3
_CORE_STATE_VERSION = 4
_BUSY_TIMEOUT_MS = 5_000


def rows_to_observations(rows: list[tuple]) -> list[Observation]:
    """Build :class:`Observation` objects from rows of ``_OBS_COLUMNS`` (embeddings in bulk)."""
    embeddings = codec.decode_embedding_list((row[12], row[13]) for row in rows)
    return [
        Observation(
            obs_id=row[0],
            origin=row[1],
            seq=int(row[2]),
            track_id=int(row[3]),
            t=float(row[4]),
            frame=int(row[5]),
            box=(float(row[6]), float(row[7]), float(row[8]), float(row[9])),
            text=row[10],
            attributes=codec.decode_attributes(row[11]),
            embedding=embedding,
            confidence=float(row[14]),
            thumbnail=row[15],
            slot_confidence=codec.decode_slot_confidence(row[17]),
        )
        for row, embedding in zip(rows, embeddings, strict=True)
    ]


def rows_to_clusters(rows: list[tuple]) -> list[ClusterRecord]:
    """Build :class:`ClusterRecord` objects from rows of ``_CLUSTER_COLUMNS``."""
    embeddings = codec.decode_embedding_list((row[2], row[3]) for row in rows)
    return [
        ClusterRecord(
            cluster_id=row[0],
            summary=row[1],
            embedding=embedding,
            attribute_votes=codec.decode_votes(row[4]),
            member_count=int(row[5]),
            first_seen=float(row[6]),
            last_seen=float(row[7]),
            robots=codec.decode_robots(row[8]),
            revision=int(row[9]),
            merge_notes=codec.decode_notes(row[10]),
        )
        for row, embedding in zip(rows, embeddings, strict=True)
    ]


def _connect_readonly(path: Path) -> sqlite3.Connection:
    """``mode=ro``; for a copy in a read-only directory (no ``-shm`` can be made), ``immutable``.

    ``immutable=1`` skips locking and the WAL index, which is only safe when no WAL with pending
    content sits next to the file and nothing writes it, i.e. for a copy taken off a robot.
    """
    uri = f"file:{quote(str(path.resolve()))}?mode=ro"
    try:
        conn = sqlite3.connect(uri, uri=True, check_same_thread=False, isolation_level=None)
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return conn
    except sqlite3.Error as error:
        first_error = error
    wal = path.with_name(path.name + "-wal")
    writable_dir = os.access(path.parent, os.W_OK)
    if writable_dir or (wal.exists() and wal.stat().st_size > 0):
        hint = (
            "" if writable_dir else " (its -wal has pending content: copy it to a writable place)"
        )
        raise StoreError(f"{path}: cannot open store read-only: {first_error}{hint}") from None
    try:
        conn = sqlite3.connect(
            uri + "&immutable=1", uri=True, check_same_thread=False, isolation_level=None
        )
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
    except sqlite3.Error as error:
        raise StoreError(f"{path}: cannot open store read-only: {error}") from None
    logger.info("%s: read-only directory, opened as immutable", path)
    return conn


class StoreReader:
    """Read methods of the store over one SQLite connection (thread-safe through a lock).

    ``schema_version``: the file's (a read-only file is not migrated: an older one is read
    with the columns it has).
    """

    def __init__(self, conn: sqlite3.Connection, path: Path,
                 schema_version: int = LATEST_VERSION) -> None:
        self._conn = conn
        self._path = path
        self._lock = threading.RLock()
        self._cluster_columns = (_CLUSTER_COLUMNS if schema_version >= _MERGE_NOTES_VERSION
                                 else _CLUSTER_COLUMNS_V2)
        self._has_core_state = schema_version >= _CORE_STATE_VERSION

    @classmethod
    def open_readonly(cls, path: str | Path) -> StoreReader:
        """Open a store read-only (``mode=ro``); never writes, never blocks the writer.

        Raises:
            StoreError: missing, corrupt or foreign file, or a schema newer than supported.
        """
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"{path}: no such store file")
        conn = _connect_readonly(path)
        try:
            conn.execute(f"PRAGMA busy_timeout = {_BUSY_TIMEOUT_MS}")
            version = current_version(conn)
            if version == 0:
                raise StoreError(f"{path}: not a TD-SP store (empty, no schema)")
            if version > LATEST_VERSION:
                raise StoreError(
                    f"{path}: store schema version {version} is newer than supported "
                    f"({LATEST_VERSION})"
                )
        except sqlite3.Error as error:
            conn.close()
            raise StoreError(f"{path}: cannot open store read-only: {error}") from None
        except StoreError:
            conn.close()
            raise
        return StoreReader(conn, path, version)  # never the writer subclass

    @property
    def path(self) -> Path:
        """The store file."""
        return self._path

    def close(self) -> None:
        """Close the connection (idempotent)."""
        with self._lock:
            try:
                self._conn.close()
            except sqlite3.Error as error:  # closing must not raise past the caller
                logger.warning("closing %s: %s", self._path, error)

    def __enter__(self) -> StoreReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def _sql(self, what: str) -> Iterator[sqlite3.Connection]:
        """Hold the lock and turn SQLite failures into :class:`StoreError` naming ``what``."""
        with self._lock:
            try:
                yield self._conn
            except sqlite3.Error as error:
                raise StoreError(f"{self._path}: {what} failed: {error}") from None
            except ValueError as error:  # a row that does not decode: corrupt content
                raise StoreError(f"{self._path}: {what}: corrupt row: {error}") from None

    def reading(self, what: str) -> AbstractContextManager[sqlite3.Connection]:
        """The read-only connection under the reader's lock, failures as :class:`StoreError`
        naming ``what``: for tools that read whole tables (:mod:`storage.export`)."""
        return self._sql(what)

    # ---- clusters -----------------------------------------------------------------------

    def resolve(self, cluster_id: str) -> str:
        """The live cluster ``cluster_id`` now means (follows merges; itself if none)."""
        with self._sql("resolve") as conn:
            row = conn.execute(
                "SELECT cluster_id FROM cluster_aliases WHERE alias = ?", (cluster_id,)
            ).fetchone()
        return row[0] if row else cluster_id

    def get_cluster(self, cluster_id: str) -> ClusterRecord | None:
        """The record of ``cluster_id`` or of the cluster it merged into; ``None`` if unknown."""
        target = self.resolve(cluster_id)
        with self._sql("get_cluster") as conn:
            row = conn.execute(
                f"SELECT {self._cluster_columns} FROM clusters WHERE cluster_id = ?", (target,)
            ).fetchone()
            return rows_to_clusters([row])[0] if row else None

    def clusters(self) -> list[ClusterRecord]:
        """Every live (not absorbed, not evicted) cluster, most recently seen first."""
        with self._sql("clusters") as conn:
            rows = conn.execute(
                f"SELECT {self._cluster_columns} FROM clusters ORDER BY last_seen DESC, cluster_id"
            ).fetchall()
            return rows_to_clusters(rows)

    def members(self, cluster_id: str, limit: int | None = None) -> list[Observation]:
        """Kept observations of a cluster (after merges), newest first; at most ``limit``."""
        target = self.resolve(cluster_id)
        with self._sql("members") as conn:
            rows = conn.execute(
                f"SELECT {_OBS_COLUMNS} FROM observations WHERE cluster_id = ? "
                "ORDER BY t DESC, seq DESC LIMIT ?",
                (target, -1 if limit is None else max(0, int(limit))),
            ).fetchall()
            return rows_to_observations(rows)

    def thumbnail(self, cluster_id: str) -> bytes | None:
        """Best JPEG of a cluster: the kept thumbnail with the highest confidence x box area."""
        target = self.resolve(cluster_id)
        with self._sql("thumbnail") as conn:
            row = conn.execute(
                "SELECT thumbnail FROM observations WHERE cluster_id = ? AND thumbnail IS NOT NULL "
                "ORDER BY confidence * (x2 - x1) * (y2 - y1) DESC, t DESC LIMIT 1",
                (target,),
            ).fetchone()
        return row[0] if row else None

    def saved_state(self, name: str) -> bytes | None:
        """The clustering core's learned state ``name`` (``Store.put_state``), None if none."""
        if not self._has_core_state:
            return None
        with self._sql("saved_state") as conn:
            row = conn.execute("SELECT state FROM core_state WHERE name = ?", (name,)).fetchone()
        return bytes(row[0]) if row else None

    # ---- observations and exchange -----------------------------------------------------

    def has_observation(self, obs_id: str) -> bool:
        """True when the observation is kept (evicted observations are no longer held)."""
        with self._sql("has_observation") as conn:
            row = conn.execute("SELECT 1 FROM observations WHERE obs_id = ?", (obs_id,)).fetchone()
        return row is not None

    def has_merge(self, origin: str, seq: int) -> bool:
        """True when the merge record ``(origin, seq)`` is held (folded or kept apart)."""
        with self._sql("has_merge") as conn:
            row = conn.execute("SELECT 1 FROM merges WHERE origin = ? AND seq = ?",
                               (origin, int(seq))).fetchone()
        return row is not None

    def version_vector(self) -> dict[str, int]:
        """Origin robot -> highest event seq ever stored from it (observations and merges).

        Evicted observations still count: a peer must not send them again.
        """
        with self._sql("version_vector") as conn:
            rows = conn.execute("SELECT origin, max_seq FROM origins").fetchall()
        return {origin: int(seq) for origin, seq in rows}

    def observations_after(
        self, vector: Mapping[str, int], limit: int
    ) -> list[tuple[Observation, str]]:
        """Kept observations with ``seq > vector[origin]`` (all of an origin missing from it).

        Returns ``(observation, current cluster id)`` pairs, by origin then seq, at most ``limit``.
        """
        out: list[tuple[Observation, str]] = []
        with self._sql("observations_after") as conn:
            origins = [r[0] for r in conn.execute("SELECT origin FROM origins ORDER BY origin")]
            for origin in origins:
                if len(out) >= limit:
                    break
                rows = conn.execute(
                    f"SELECT {_OBS_COLUMNS} FROM observations WHERE origin = ? AND seq > ? "
                    "ORDER BY seq LIMIT ?",
                    (origin, int(vector.get(origin, 0)), limit - len(out)),
                ).fetchall()
                out.extend(zip(rows_to_observations(rows), (row[16] for row in rows), strict=True))
        return out

    def merges_after(self, vector: Mapping[str, int], limit: int) -> list[MergeRecord]:
        """Merge records with ``seq > vector[origin]``, by origin then seq, at most ``limit``."""
        out: list[MergeRecord] = []
        with self._sql("merges_after") as conn:
            origins = [
                r[0] for r in conn.execute("SELECT DISTINCT origin FROM merges ORDER BY origin")
            ]
            for origin in origins:
                if len(out) >= limit:
                    break
                rows = conn.execute(
                    "SELECT absorbed, into_cluster, t, origin, seq FROM merges "
                    "WHERE origin = ? AND seq > ? ORDER BY seq LIMIT ?",
                    (origin, int(vector.get(origin, 0)), limit - len(out)),
                ).fetchall()
                out.extend(
                    MergeRecord(absorbed=a, into=b, t=float(t), origin=o, seq=int(s))
                    for a, b, t, o, s in rows
                )
        return out

    # ---- size ----------------------------------------------------------------------------

    def used_bytes(self) -> int:
        """Bytes of database pages in use (file pages minus free pages)."""
        with self._sql("used_bytes") as conn:
            pages = conn.execute("PRAGMA page_count").fetchone()[0]
            free = conn.execute("PRAGMA freelist_count").fetchone()[0]
            size = conn.execute("PRAGMA page_size").fetchone()[0]
        return int((pages - free) * size)

    def stats(self) -> dict[str, int]:
        """Counts and sizes: observations, clusters, merges, aliases, bytes, file_bytes,
        thumbnail_bytes, thumbnails, members (sum of member counts, including evicted)."""
        with self._sql("stats") as conn:
            clusters, kept, thumbs, thumb_bytes, members = conn.execute(
                "SELECT count(*), ifnull(sum(kept_count), 0), ifnull(sum(thumbnail_count), 0), "
                "ifnull(sum(thumbnail_bytes), 0), ifnull(sum(member_count), 0) FROM clusters"
            ).fetchone()
            merges = conn.execute("SELECT count(*) FROM merges").fetchone()[0]
            aliases = conn.execute("SELECT count(*) FROM cluster_aliases").fetchone()[0]
        used = self.used_bytes()
        wal = self._path.with_name(self._path.name + "-wal")
        file_bytes = self._path.stat().st_size + (wal.stat().st_size if wal.exists() else 0)
        return {
            "observations": int(kept),
            "clusters": int(clusters),
            "merges": int(merges),
            "aliases": int(aliases),
            "members": int(members),
            "thumbnails": int(thumbs),
            "thumbnail_bytes": int(thumb_bytes),
            "bytes": used,
            "file_bytes": int(file_bytes),
        }

    def integrity_errors(self) -> list[str]:
        """SQLite's integrity and foreign-key checks plus the store's own invariants.

        The invariants: every cluster's trigger-kept totals match its rows, no alias points to
        another alias or to itself. Empty when healthy. Reads the whole file: for tests and
        maintenance, not for the hot path.
        """
        with self._sql("integrity check") as conn:
            rows = [r[0] for r in conn.execute("PRAGMA integrity_check").fetchall()]
            problems = [] if rows == ["ok"] else rows
            problems += [f"foreign key: {r}" for r in conn.execute("PRAGMA foreign_key_check")]
            drift = conn.execute(
                "SELECT c.cluster_id FROM clusters c LEFT JOIN (SELECT cluster_id, count(*) AS n, "
                "sum(thumbnail IS NOT NULL) AS k, ifnull(sum(length(thumbnail)), 0) AS b "
                "FROM observations GROUP BY cluster_id) o ON o.cluster_id = c.cluster_id "
                "WHERE c.kept_count != ifnull(o.n, 0) OR c.thumbnail_count != ifnull(o.k, 0) "
                "OR c.thumbnail_bytes != ifnull(o.b, 0)"
            ).fetchall()
            problems += [f"cluster {r[0]}: kept totals do not match its rows" for r in drift]
            chained = conn.execute(
                "SELECT alias FROM cluster_aliases a WHERE alias = cluster_id OR EXISTS "
                "(SELECT 1 FROM cluster_aliases b WHERE b.alias = a.cluster_id)"
            ).fetchall()
            problems += [f"alias {r[0]}: points to another alias or itself" for r in chained]
        return problems
