"""The robot's SQLite cluster store: the one writer of observations, clusters and merges.

``Store.open(path, config, robot_id)`` opens (creating and migrating) the file in WAL mode with
foreign keys on; ``Store.open_readonly(path)`` gives a :class:`~storage.reader.StoreReader` for
the query server and ``tdsp query --db``, which never blocks the writer. The store persists the
clustering core's decisions; it decides nothing about identity. Its own decisions are only about
memory: :meth:`Store.enforce_bounds` applies the pure policy of :mod:`storage.eviction`
(automatically every ``config.enforce_every`` added observations). Every multi-statement write is
one transaction, so a process killed mid-write leaves the last committed state. Schema and
semantics are documented in ``docs/store.md``.

Durability: ``synchronous = NORMAL`` in WAL mode, so a killed process loses nothing committed; a
power cut may lose the last transactions but never corrupts the file.
"""

from __future__ import annotations

import logging
import math
import sqlite3
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from robot_runtime.config.store import StoreConfig
from robot_runtime.errors import InputError, StoreError
from robot_runtime.types import ClusterRecord, MergeRecord, Observation
from storage import codec
from storage.checkpointer import Checkpointer
from storage.eviction import EvictionReport
from storage.merging import apply_merge
from storage.migrations import migrate
from storage.reader import _BUSY_TIMEOUT_MS, StoreReader
from storage.retention import apply_bounds

logger = logging.getLogger(__name__)

_SQLITE_MAGIC = b"SQLite format 3\x00"
#: The file may grow to this multiple of ``max_db_bytes`` before writes fail with "full"
#: (headroom between enforcement passes); enforcement brings it back under ``max_db_bytes``.
_HARD_CAP_FACTOR = 1.5


def wal_limit_bytes(max_db_bytes: int) -> int:
    """Size the WAL file is truncated to after a checkpoint: an eighth of the store, 1-8 MiB."""
    return min(8 << 20, max(1 << 20, max_db_bytes // 8))


T = TypeVar("T")


class StoreFullError(StoreError):
    """A write did not fit (disk full, or the store's page cap) even after evicting."""


def _check_file(path: Path) -> None:
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open("rb") as handle:
        header = handle.read(len(_SQLITE_MAGIC))
    if header != _SQLITE_MAGIC:
        raise StoreError(f"{path}: not an SQLite database (corrupt or foreign file)")


def _observation_row(obs: Observation, cluster_id: str, dtype: str, max_thumb: int) -> tuple:
    if len(obs.box) != 4 or not all(math.isfinite(v) for v in obs.box):
        raise InputError(f"observation {obs.obs_id}: box must be 4 finite numbers, got {obs.box}")
    if not math.isfinite(obs.t):
        raise InputError(f"observation {obs.obs_id}: time must be finite, got {obs.t}")
    try:
        blob, scale = codec.encode_embedding(obs.embedding, dtype)
    except ValueError as error:
        raise InputError(f"observation {obs.obs_id}: {error}") from None
    thumbnail = obs.thumbnail if obs.thumbnail and len(obs.thumbnail) <= max_thumb else None
    x1, y1, x2, y2 = obs.box
    return (
        obs.obs_id,
        obs.origin,
        int(obs.seq),
        cluster_id,
        int(obs.track_id),
        float(obs.t),
        int(obs.frame),
        x1,
        y1,
        x2,
        y2,
        obs.text,
        codec.encode_attributes(obs.attributes),
        blob,
        scale,
        float(obs.confidence),
        thumbnail,
    )


class Store(StoreReader):
    """The single writer of a robot's store; also offers every :class:`StoreReader` method."""

    def __init__(
        self, conn: sqlite3.Connection, path: Path, config: StoreConfig, robot_id: str
    ) -> None:
        super().__init__(conn, path)
        self._config = config
        self._robot_id = robot_id
        self._next_seq = 1
        self._since_enforce = 0
        self.thumbnails_refused = 0  # thumbnails over ``max_thumbnail_bytes``, not stored
        self._checkpointer = Checkpointer(path, wal_limit_bytes(config.max_db_bytes) // 2)

    # ---- lifecycle -----------------------------------------------------------------------

    @classmethod
    def open(cls, path: str | Path, config: StoreConfig, robot_id: str) -> Store:
        """Open or create the store as its writer, applying pending migrations.

        Raises:
            StoreError: corrupt or foreign file, newer schema, a store of another robot, or
                SQLite refuses WAL mode.
        """
        if not robot_id:
            raise StoreError("robot_id must not be empty")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        _check_file(path)
        try:
            conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
        except sqlite3.Error as error:
            raise StoreError(f"{path}: cannot open: {error}") from None
        store = cls(conn, path, config, robot_id)
        try:
            store._configure()
            migrate(conn)
            store._claim(robot_id)
            store._checkpointer.start()
        except sqlite3.Error as error:
            conn.close()
            raise StoreError(f"{path}: cannot open store: {error}") from None
        except StoreError:
            conn.close()
            raise
        return store

    def _configure(self) -> None:
        conn = self._conn
        conn.execute("PRAGMA auto_vacuum = INCREMENTAL")  # only takes effect on a new file
        mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":
            raise StoreError(f"{self._path}: SQLite refused WAL mode (got {mode!r})")
        page_size = conn.execute("PRAGMA page_size").fetchone()[0]
        cap_pages = int(self._config.max_db_bytes * _HARD_CAP_FACTOR) // page_size
        for pragma in (
            "synchronous = NORMAL",
            "wal_autocheckpoint = 0",  # the Checkpointer thread does it
            "foreign_keys = ON",
            f"busy_timeout = {_BUSY_TIMEOUT_MS}",
            f"journal_size_limit = {wal_limit_bytes(self._config.max_db_bytes)}",
            f"max_page_count = {cap_pages}",
        ):
            conn.execute(f"PRAGMA {pragma}")

    def _claim(self, robot_id: str) -> None:
        """Record (or check) the owning robot and restore the event sequence counter."""
        conn = self._conn
        row = conn.execute("SELECT value FROM store_meta WHERE key = 'robot_id'").fetchone()
        if row is None:
            conn.execute("INSERT INTO store_meta (key, value) VALUES ('robot_id', ?)", (robot_id,))
        elif row[0] != robot_id:
            raise StoreError(
                f"{self._path}: store belongs to robot {row[0]!r}, not {robot_id!r}; "
                "open it read-only or give this robot its own store"
            )
        held = conn.execute("SELECT max_seq FROM origins WHERE origin = ?", (robot_id,)).fetchone()
        saved = conn.execute("SELECT value FROM store_meta WHERE key = 'next_seq'").fetchone()
        self._next_seq = max(int(held[0]) + 1 if held else 1, int(saved[0]) if saved else 1)

    def close(self) -> None:
        """Persist the sequence counter, checkpoint the WAL and close (idempotent)."""
        self._checkpointer.stop()
        with self._lock:
            try:
                self._conn.execute(
                    "INSERT OR REPLACE INTO store_meta (key, value) VALUES ('next_seq', ?)",
                    (str(self._next_seq),),
                )
                self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            except sqlite3.Error as error:
                logger.warning("closing %s: %s", self._path, error)
        super().close()

    def __enter__(self) -> Store:
        return self

    # ---- transactions --------------------------------------------------------------------

    @contextmanager
    def _transaction(self, what: str) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT``; on failure roll back, raise :class:`StoreError`."""
        with self._lock:
            conn = self._conn
            try:
                conn.execute("BEGIN IMMEDIATE")
            except sqlite3.Error as error:
                raise StoreError(f"{self._path}: {what}: cannot begin: {error}") from None
            try:
                yield conn
                conn.execute("COMMIT")
            except BaseException as error:
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
                if isinstance(error, sqlite3.Error):
                    full = getattr(error, "sqlite_errorcode", 0) == sqlite3.SQLITE_FULL
                    kind = StoreFullError if full else StoreError
                    raise kind(f"{self._path}: {what} failed: {error}") from None
                raise

    def _write(
        self,
        what: str,
        body: Callable[[sqlite3.Connection], T],
        protect: frozenset[str] = frozenset(),
    ) -> T:
        """Run ``body`` in a transaction; when the store is full, enforce bounds and retry once.

        The retry only helps when the store hit its own page cap (``1.5 * max_db_bytes``): then
        enforcement evicts down to the low-water mark, sparing ``protect`` (the clusters being
        written). A disk that is full below the store's bound raises :class:`StoreFullError`.
        """
        try:
            with self._transaction(what) as conn:
                return body(conn)
        except StoreFullError:
            logger.warning("%s: store full during %s, enforcing bounds, retrying", self._path, what)
            self.enforce_bounds(protect={self.resolve(c) for c in protect})
            with self._transaction(what) as conn:
                return body(conn)

    # ---- sequence ------------------------------------------------------------------------

    @property
    def robot_id(self) -> str:
        """The robot owning (writing) this store."""
        return self._robot_id

    def next_seq(self) -> int:
        """The next event sequence number of this robot (observations and merges it originates).

        Not written by itself: a number is only "used" once an event carrying it is stored, so
        a crash may hand the same number out again, but never for two stored events.
        """
        with self._lock:
            seq = self._next_seq
            self._next_seq += 1
            return seq

    def _note_origin(self, conn: sqlite3.Connection, origin: str, seq: int) -> None:
        conn.execute(
            "INSERT INTO origins (origin, max_seq) VALUES (?, ?) "
            "ON CONFLICT(origin) DO UPDATE SET max_seq = max(max_seq, excluded.max_seq)",
            (origin, seq),
        )
        if origin == self._robot_id and seq >= self._next_seq:
            self._next_seq = seq + 1

    # ---- observations --------------------------------------------------------------------

    def add_observation(self, obs: Observation, cluster_id: str) -> None:
        """Store one observation as a member of ``cluster_id`` (see :meth:`add_observations`)."""
        self.add_observations([(obs, cluster_id)])

    def add_observations(self, items: Sequence[tuple[Observation, str]]) -> None:
        """Store observations in one transaction; an already stored ``obs_id`` is ignored.

        A cluster id that was merged away lands in the cluster that absorbed it. A cluster the
        store does not know yet is created from the observation (summary = its text) until the
        clustering core puts the real record. Per cluster the store keeps ``first_seen``,
        ``last_seen``, ``robots`` and ``member_count >= kept observations`` up to date, bumping
        ``revision``. Thumbnails over ``max_thumbnail_bytes`` are not stored.

        Raises:
            InputError: an observation with a malformed box, time or embedding.
            StoreFullError: the store stayed full after evicting.
            StoreError: any other SQLite failure (nothing of the batch is stored).
        """
        if not items:
            return
        dtype, max_thumb = self._config.embedding_dtype, self._config.max_thumbnail_bytes
        prepared = [(obs, _observation_row(obs, cid, dtype, max_thumb)) for obs, cid in items]
        self.thumbnails_refused += sum(
            1 for obs, row in prepared if obs.thumbnail and row[16] is None
        )
        self._write(
            "add_observations",
            lambda conn: self._insert(conn, prepared),
            protect=frozenset(cid for _, cid in items),
        )
        self._since_enforce += len(items)
        if self._since_enforce >= self._config.enforce_every:
            self.enforce_bounds()

    def _insert(self, conn: sqlite3.Connection, prepared: list[tuple[Observation, tuple]]) -> None:
        aliases: dict[str, str] = {}
        by_cluster: dict[str, list[Observation]] = {}
        rows = []
        for obs, row in prepared:
            original = row[3]
            if original not in aliases:
                hit = conn.execute(
                    "SELECT cluster_id FROM cluster_aliases WHERE alias = ?", (original,)
                ).fetchone()
                aliases[original] = hit[0] if hit else original
            target = aliases[original]
            by_cluster.setdefault(target, []).append(obs)
            rows.append(row[:3] + (target,) + row[4:])
        for cluster_id, members in by_cluster.items():
            self._ensure_cluster(conn, cluster_id, members[0])
        conn.executemany(
            "INSERT OR IGNORE INTO observations (obs_id, origin, seq, cluster_id, track_id, t, "
            "frame, x1, y1, x2, y2, text, attributes, embedding, embedding_scale, confidence, "
            "thumbnail) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            rows,
        )
        for cluster_id, members in by_cluster.items():
            self._touch_cluster(conn, cluster_id, members)
        top: dict[str, int] = {}
        for obs, _ in prepared:
            top[obs.origin] = max(top.get(obs.origin, 0), int(obs.seq))
        for origin, seq in top.items():
            self._note_origin(conn, origin, seq)

    def _ensure_cluster(self, conn: sqlite3.Connection, cluster_id: str, obs: Observation) -> None:
        blob, scale = codec.encode_embedding(obs.embedding, self._config.embedding_dtype)
        conn.execute(
            "INSERT OR IGNORE INTO clusters (cluster_id, summary, embedding, embedding_scale, "
            "attribute_votes, member_count, first_seen, last_seen, robots, revision) "
            "VALUES (?, ?, ?, ?, ?, 0, ?, ?, '[]', 0)",
            (
                cluster_id,
                obs.text,
                blob,
                scale,
                codec.encode_votes(codec.votes_from_attributes(obs.attributes)),
                obs.t,
                obs.t,
            ),
        )

    def _touch_cluster(
        self, conn: sqlite3.Connection, cluster_id: str, members: list[Observation]
    ) -> None:
        robots_text = conn.execute(
            "SELECT robots FROM clusters WHERE cluster_id = ?", (cluster_id,)
        ).fetchone()[0]
        robots = codec.decode_robots(robots_text) | {m.origin for m in members}
        conn.execute(
            "UPDATE clusters SET member_count = max(member_count, kept_count), "
            "first_seen = min(first_seen, ?), last_seen = max(last_seen, ?), robots = ?, "
            "revision = revision + 1 WHERE cluster_id = ?",
            (
                min(m.t for m in members),
                max(m.t for m in members),
                codec.encode_robots(robots),
                cluster_id,
            ),
        )

    # ---- clusters and merges ----------------------------------------------------------------

    def put_cluster(self, record: ClusterRecord) -> None:
        """Insert or replace a cluster record as decided by the clustering core.

        The stored revision becomes ``max(record.revision, stored revision + 1)``. A record for
        a cluster that was merged away is ignored (its members already live in the absorber);
        the store's member bookkeeping (kept counts, bytes) is untouched.
        """
        if self.resolve(record.cluster_id) != record.cluster_id:
            logger.debug("put_cluster %s ignored: it was merged away", record.cluster_id)
            return
        try:
            blob, scale = codec.encode_embedding(record.embedding, self._config.embedding_dtype)
        except ValueError as error:
            raise InputError(f"cluster {record.cluster_id}: {error}") from None
        values = (
            record.cluster_id,
            record.summary,
            blob,
            scale,
            codec.encode_votes(record.attribute_votes),
            int(record.member_count),
            float(record.first_seen),
            float(record.last_seen),
            codec.encode_robots(record.robots),
            int(record.revision),
        )

        def body(conn: sqlite3.Connection) -> None:
            conn.execute(
                "INSERT INTO clusters (cluster_id, summary, embedding, embedding_scale, "
                "attribute_votes, member_count, first_seen, last_seen, robots, revision) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(cluster_id) DO UPDATE SET "
                "summary = excluded.summary, embedding = excluded.embedding, "
                "embedding_scale = excluded.embedding_scale, "
                "attribute_votes = excluded.attribute_votes, "
                "member_count = excluded.member_count, first_seen = excluded.first_seen, "
                "last_seen = excluded.last_seen, robots = excluded.robots, "
                "revision = max(excluded.revision, clusters.revision + 1)",
                values,
            )

        self._write("put_cluster", body)

    def record_merge(self, merge: MergeRecord) -> None:
        """Apply "``merge.absorbed`` was merged into ``merge.into``"; idempotent.

        Members, counts, votes, robots and time span of the absorbed cluster move into the
        surviving one and an alias makes every later reference to the absorbed id land there.
        A record already held (same ``origin``/``seq``) changes nothing. When the absorbed
        cluster had already been merged elsewhere (two robots decided differently), the two
        survivors are merged and the lexicographically smaller id survives, so every robot
        converges on the same id whatever order the records arrive in.

        Raises:
            InputError: ``absorbed == into``.
        """
        if merge.absorbed == merge.into:
            raise InputError(f"merge {merge.origin}:{merge.seq}: a cluster cannot absorb itself")
        self._write("record_merge", lambda conn: apply_merge(conn, merge, self._note_origin))

    # ---- bounds ------------------------------------------------------------------------------

    def enforce_bounds(self, protect: Iterable[str] = ()) -> EvictionReport:
        """Apply the retention policy now (also runs every ``enforce_every`` observations).

        Trims clusters over ``max_observations_per_cluster`` to a diverse subset, keeps the
        best ``thumbnails_per_cluster`` thumbnails, evicts clusters (stalest small first) while
        over ``max_clusters`` or ``max_db_bytes`` (down to 85 % of it), prunes merge history
        beyond ``max_merges``. Clusters in ``protect`` are never evicted.
        """
        self._since_enforce = 0
        with self._lock:
            try:
                return apply_bounds(self._conn, self._config, self._transaction, frozenset(protect))
            except sqlite3.Error as error:
                raise StoreError(f"{self._path}: enforce_bounds failed: {error}") from None
