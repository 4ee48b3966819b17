"""The robot's SQLite cluster store: the one writer of observations, clusters and merges.

``Store.open(path, limits, robot_id)`` opens (creating and migrating) the file in WAL mode with
foreign keys on; ``Store.open_readonly(path)`` gives a :class:`~storage.reader.StoreReader` for
the query server and ``tdsp query --db``, which never blocks the writer. The store persists the
clustering core's decisions; it decides nothing about identity. Its own decisions are only about
memory: :meth:`Store.enforce_bounds` applies the pure policy of :mod:`storage.eviction`
(automatically every ``limits.enforce_every`` added observations). Every multi-statement write is
one transaction, so a process killed mid-write leaves the last committed state. Schema and
semantics are documented in ``docs/store.md``.

Durability: ``synchronous = NORMAL`` in WAL mode, so a killed process loses nothing committed; a
power cut may lose the last transactions but never corrupts the file.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from storage import writes
from storage.checkpointer import Checkpointer
from storage.eviction import EvictionReport
from storage.limits import StoreLimits
from storage.merging import apply_merge
from storage.migrations import migrate
from storage.reader import StoreReader
from storage.recovery import (
    CorruptStoreError,
    check_header,
    corrupt_message,
    is_corruption,
    quarantine,
    quick_check,
)
from storage.retention import apply_bounds
from storage.writer_setup import claim_store, configure_writer, lock_writer, wal_limit_bytes
from tdsp_core.errors import InputError, StoreError
from tdsp_core.types import ClusterRecord, MergeRecord, Observation

logger = logging.getLogger(__name__)

T = TypeVar("T")


class StoreFullError(StoreError):
    """A write did not fit (disk full, or the store's page cap) even after evicting."""


class Store(StoreReader):
    """The single writer of a robot's store; also offers every :class:`StoreReader` method."""

    def __init__(
        self, conn: sqlite3.Connection, path: Path, limits: StoreLimits, robot_id: str,
        clock: Callable[[], float] = time.time,
    ) -> None:
        super().__init__(conn, path)
        self._limits = limits
        self._clock = clock
        self._robot_id = robot_id
        self._next_seq = 1
        self._since_enforce = 0
        self.thumbnails_refused = 0  # thumbnails over ``max_thumbnail_bytes``, not stored
        self._evicted: deque[str] = deque(maxlen=limits.max_clusters)
        self._wal_limit = wal_limit_bytes(limits.max_db_bytes)
        self._checkpointer = Checkpointer(path, self._wal_limit // 2)
        self._lock_fd: int | None = None
        self._closed = False

    # ---- lifecycle -----------------------------------------------------------------------

    @classmethod
    def open(cls, path: str | Path, limits: StoreLimits, robot_id: str,
             clock: Callable[[], float] = time.time) -> Store:
        """Open or create the store as its writer, checking it and applying pending migrations.

        ``clock`` is the shared clock [s since the epoch] that stamps what is stored; retention
        takes its "now" from it (never from the newest ``last_seen``, which may be a peer's).

        A damaged file (see :mod:`storage.recovery`) is refused, or with
        ``limits.on_corrupt = "quarantine"`` renamed aside and replaced by an empty store.

        Raises:
            CorruptStoreError: the file is damaged and ``on_corrupt`` is ``"refuse"``.
            StoreError: foreign file, newer schema, a store of another robot, or SQLite refuses
                WAL mode.
        """
        path = Path(path)
        try:
            return cls._open_checked(path, limits, robot_id, clock)
        except CorruptStoreError:
            if limits.on_corrupt != "quarantine":
                raise
            quarantine(path)
            return cls._open_checked(path, limits, robot_id, clock)

    @classmethod
    def _open_checked(cls, path: Path, limits: StoreLimits, robot_id: str,
                      clock: Callable[[], float]) -> Store:
        if not robot_id:
            raise StoreError("robot_id must not be empty")
        check_header(path)
        existing = path.exists() and path.stat().st_size > 0
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StoreError(f"{path}: cannot create its directory: {error}") from None
        lock_fd = lock_writer(path)
        try:
            conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
        except sqlite3.Error as error:
            os.close(lock_fd)
            raise StoreError(f"{path}: cannot open: {error}") from None
        store = cls(conn, path, limits, robot_id, clock)
        store._lock_fd = lock_fd
        try:
            if existing:  # before any pragma: even setting auto_vacuum writes the header
                quick_check(conn, path)
            configure_writer(conn, path, limits.max_db_bytes, store._wal_limit)
            migrate(conn)
            store._next_seq = claim_store(conn, path, robot_id)
            store._checkpointer.start()
        except sqlite3.Error as error:
            store._release()
            if is_corruption(error):
                raise CorruptStoreError(corrupt_message(path, str(error))) from None
            raise StoreError(f"{path}: cannot open store: {error}") from None
        except StoreError:
            store._release()
            raise
        return store

    def _release(self) -> None:
        """Close the connection and drop the writer lock."""
        super().close()
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # releases the flock
            self._lock_fd = None

    def close(self) -> None:
        """Persist the sequence counter, checkpoint the WAL and close (idempotent)."""
        if self._closed:
            return
        self._closed = True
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
        self._release()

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

    def advance_origin(self, origin: str, seq: int) -> None:
        """Record that every event of ``origin`` up to ``seq`` is held (or was skipped on purpose).

        The swarm exchange calls this after applying a peer's chunk covering ``(from, seq]``,
        since a range may contain events this store does not keep (evicted at the sender,
        duplicates). The version vector never moves back.
        """
        if not origin or seq < 0:
            raise InputError(f"advance_origin: need an origin and seq >= 0, got {origin!r}, {seq}")
        self._write("advance_origin", lambda conn: self._note_origin(conn, origin, int(seq)))

    # ---- writes ----------------------------------------------------------------------------

    def add_observation(self, obs: Observation, cluster_id: str) -> None:
        """Store one observation as a member of ``cluster_id`` (see :meth:`add_observations`)."""
        self.commit(observations=[(obs, cluster_id)])

    def add_observations(self, items: Sequence[tuple[Observation, str]]) -> None:
        """Store observations in one transaction; an ``obs_id`` already held is skipped.

        A cluster id that was merged away lands in the cluster that absorbed it. A cluster the
        store does not know yet is created from the observation (summary = its text) until the
        clustering core puts the real record. Each touched cluster gets ``member_count`` + its
        new members, ``first_seen``/``last_seen`` and ``robots`` widened, ``revision`` + 1.
        Thumbnails over ``max_thumbnail_bytes`` are not stored (``thumbnails_refused`` counts).

        Raises:
            InputError: an observation with a malformed box, time or embedding (nothing stored).
            StoreFullError: the store stayed full after enforcing its bounds.
            StoreError: any other SQLite failure (nothing of the batch is stored).
        """
        self.commit(observations=items)

    def put_cluster(self, record: ClusterRecord) -> None:
        """Insert or replace a cluster record as decided by the clustering core.

        Everything of the record is stored as given, except the revision, which becomes
        ``max(record.revision, stored revision + 1)``. A record for a cluster that was merged
        away is ignored (its members already live in the absorber).
        """
        self.commit(clusters=[record])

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
        self.commit(merges=[merge])

    def commit(
        self,
        observations: Sequence[tuple[Observation, str]] = (),
        clusters: Sequence[ClusterRecord] = (),
        merges: Sequence[MergeRecord] = (),
        kept_apart: Sequence[MergeRecord] = (),
    ) -> None:
        """One clustering step in one transaction: observations, then merges, then records.

        In this order the clustering core's cluster records (with its member counts, summaries
        and votes after the merges) have the last word over the store's own bookkeeping, and a
        record of a cluster merged away in the same step is ignored. Same semantics as
        :meth:`add_observations`, :meth:`record_merge` and :meth:`put_cluster`; all or nothing.
        ``kept_apart``: peers' merge records the clustering refused, held and passed on (peers
        judge them for themselves) but folding nothing here.
        """
        dtype, max_thumb = self._limits.embedding_dtype, self._limits.max_thumbnail_bytes
        rows = [writes.observation_row(obs, cid, dtype, max_thumb) for obs, cid in observations]
        cluster_rows = [writes.cluster_row(record, dtype) for record in clusters]
        for merge in (*merges, *kept_apart):
            if merge.absorbed == merge.into:
                raise InputError(
                    f"merge {merge.origin}:{merge.seq}: a cluster cannot absorb itself"
                )
        if not (rows or cluster_rows or merges or kept_apart):
            return

        def body(conn: sqlite3.Connection) -> None:
            writes.insert_observations(conn, rows, self._note_origin)
            for merge in merges:
                apply_merge(conn, merge, self._note_origin)
            for merge in kept_apart:
                apply_merge(conn, merge, self._note_origin, fold_clusters=False)
            for row in cluster_rows:
                if not writes.upsert_cluster(conn, row):
                    logger.debug("cluster record %s ignored: it was merged away", row[0])

        protect = frozenset(r[3] for r in rows) | frozenset(r[0] for r in cluster_rows)
        self._write("commit", body, protect=protect)
        self.thumbnails_refused += sum(
            writes.thumbnail_refused(obs, row)
            for (obs, _), row in zip(observations, rows, strict=True)
        )
        self._since_enforce += len(rows)
        if self._since_enforce >= self._limits.enforce_every:
            self.enforce_bounds()
        if self._checkpointer.wal_bytes() > self._wal_limit:  # the background one is starved
            with self._sql("checkpoint"):
                self._conn.execute("PRAGMA wal_checkpoint(PASSIVE)").fetchone()

    def put_state(self, name: str, state: bytes) -> None:
        """Keep the clustering core's learned state ``name`` (one row per name, replaced)."""
        self._write("put_state", lambda conn: writes.put_state(conn, name, state, self._clock()))

    # ---- bounds ------------------------------------------------------------------------------

    def enforce_bounds(self, protect: Iterable[str] = ()) -> EvictionReport:
        """Apply the retention policy now (also runs every ``enforce_every`` observations).

        Trims clusters over ``max_observations_per_cluster`` to a diverse subset, keeps the
        best ``thumbnails_per_cluster`` thumbnails, evicts clusters (stalest small first) while
        over ``max_clusters`` or ``max_db_bytes`` (down to 85 % of it), prunes merge history
        beyond ``max_merges``. Clusters in ``protect`` are never evicted. Evicted cluster ids
        are in the report and also queued for :meth:`take_evicted`.
        """
        self._since_enforce = 0
        with self._lock:
            try:
                report = apply_bounds(
                    self._conn, self._limits, self._transaction, self._clock(), frozenset(protect)
                )
            except sqlite3.Error as error:
                raise StoreError(f"{self._path}: enforce_bounds failed: {error}") from None
            self._evicted.extend(report.evicted_ids)
        return report

    def rebase(self, step_s: float) -> None:
        """Move every stored time by ``step_s`` [s] onto a stepped shared clock's new base.

        Called by the writer when :class:`robot_runtime.clock.TimeBase` saw the shared clock
        step (an NTP jump): observation and merge times and clusters' first/last seen all move
        by the same amount in one transaction, so their order and their ages relative to the
        clock are what they were before the step, and the step evicts nothing.
        """
        if step_s == 0.0:
            return

        def body(conn: sqlite3.Connection) -> None:
            conn.execute("UPDATE observations SET t = t + ?", (step_s,))
            conn.execute("UPDATE merges SET t = t + ?", (step_s,))
            conn.execute("UPDATE clusters SET first_seen = first_seen + ?, "
                         "last_seen = last_seen + ?", (step_s, step_s))

        self._write("rebase", body)
        logger.warning("%s: stored times moved by %+.3f s (shared clock step)", self._path, step_s)

    def take_evicted(self) -> list[str]:
        """Cluster ids evicted since the last call (also by automatic passes), oldest first.

        The clustering core calls this to forget them too. Bounded: at most ``max_clusters``
        ids are queued; older ones are dropped.
        """
        with self._lock:
            out = list(self._evicted)
            self._evicted.clear()
        return out
