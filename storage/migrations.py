"""Schema migrations of the cluster store, registered in order and applied at open.

Each :class:`Migration` has a version (1, 2, ...), a name and SQL statements. Applied versions are
recorded in the ``schema_migrations`` table, and ``PRAGMA user_version`` mirrors the latest one so
that other tools can tell the schema without reading tables. A file whose recorded version is
newer than the newest migration known here is refused (it was written by newer software and an
old writer could corrupt it). ``PRAGMA application_id`` marks the file as a TD-SP store, so a
foreign SQLite file is refused instead of being migrated into. Documented in ``docs/store.md``.
"""

from __future__ import annotations

import sqlite3
import time
from dataclasses import dataclass

from tdsp_core.errors import StoreError

#: ``PRAGMA application_id`` of a TD-SP store: the ASCII bytes "TDSP".
APPLICATION_ID = 0x54445350

# Byte estimate of one observation row (payload plus fixed overhead), used by the triggers that
# keep per-cluster totals; the eviction policy only needs relative sizes.
_ROW_BYTES = (
    "(length({r}.embedding) + length({r}.text) + length({r}.attributes)"
    " + ifnull(length({r}.thumbnail), 0) + 96)"
)
_THUMB_BYTES = "ifnull(length({r}.thumbnail), 0)"
_THUMB_COUNT = "({r}.thumbnail IS NOT NULL)"


def _totals(sign: str, row: str) -> str:
    return (
        f"UPDATE clusters SET kept_count = kept_count {sign} 1, "
        f"kept_bytes = kept_bytes {sign} {_ROW_BYTES.format(r=row)}, "
        f"thumbnail_count = thumbnail_count {sign} {_THUMB_COUNT.format(r=row)}, "
        f"thumbnail_bytes = thumbnail_bytes {sign} {_THUMB_BYTES.format(r=row)} "
        f"WHERE cluster_id = {row}.cluster_id;"
    )


@dataclass(frozen=True, slots=True)
class Migration:
    """One schema step; ``statements`` run in order inside the opening transaction."""

    version: int
    name: str
    statements: tuple[str, ...]


MIGRATIONS: tuple[Migration, ...] = (
    Migration(
        1,
        "initial schema: observations, clusters, merges, aliases, origins",
        (
            """CREATE TABLE store_meta (
                key TEXT PRIMARY KEY,
                value TEXT NOT NULL
            )""",
            """CREATE TABLE clusters (
                cluster_id TEXT PRIMARY KEY,
                summary TEXT NOT NULL,
                embedding BLOB NOT NULL,
                embedding_scale REAL,
                attribute_votes TEXT NOT NULL DEFAULT '{}',
                member_count INTEGER NOT NULL DEFAULT 0,
                first_seen REAL NOT NULL,
                last_seen REAL NOT NULL,
                robots TEXT NOT NULL DEFAULT '[]',
                revision INTEGER NOT NULL DEFAULT 0,
                kept_count INTEGER NOT NULL DEFAULT 0,
                kept_bytes INTEGER NOT NULL DEFAULT 0,
                thumbnail_count INTEGER NOT NULL DEFAULT 0,
                thumbnail_bytes INTEGER NOT NULL DEFAULT 0
            )""",
            "CREATE INDEX clusters_by_last_seen ON clusters(last_seen)",
            """CREATE TABLE observations (
                obs_id TEXT PRIMARY KEY,
                origin TEXT NOT NULL,
                seq INTEGER NOT NULL,
                cluster_id TEXT NOT NULL
                    REFERENCES clusters(cluster_id) ON DELETE CASCADE,
                track_id INTEGER NOT NULL,
                t REAL NOT NULL,
                frame INTEGER NOT NULL,
                x1 REAL NOT NULL, y1 REAL NOT NULL, x2 REAL NOT NULL, y2 REAL NOT NULL,
                text TEXT NOT NULL,
                attributes TEXT NOT NULL DEFAULT '{}',
                embedding BLOB NOT NULL,
                embedding_scale REAL,
                confidence REAL NOT NULL DEFAULT 1.0,
                thumbnail BLOB,
                UNIQUE (origin, seq)
            )""",
            "CREATE INDEX observations_by_cluster ON observations(cluster_id)",
            """CREATE TABLE merges (
                origin TEXT NOT NULL,
                seq INTEGER NOT NULL,
                absorbed TEXT NOT NULL,
                into_cluster TEXT NOT NULL,
                t REAL NOT NULL,
                PRIMARY KEY (origin, seq)
            )""",
            """CREATE TABLE cluster_aliases (
                alias TEXT PRIMARY KEY,
                cluster_id TEXT NOT NULL
            )""",
            "CREATE INDEX cluster_aliases_by_target ON cluster_aliases(cluster_id)",
            """CREATE TABLE origins (
                origin TEXT PRIMARY KEY,
                max_seq INTEGER NOT NULL
            )""",
            f"""CREATE TRIGGER observations_added AFTER INSERT ON observations BEGIN
                {_totals("+", "NEW")}
            END""",
            f"""CREATE TRIGGER observations_removed AFTER DELETE ON observations BEGIN
                {_totals("-", "OLD")}
            END""",
            f"""CREATE TRIGGER observations_changed AFTER UPDATE OF cluster_id, thumbnail, text,
                attributes, embedding ON observations BEGIN
                {_totals("-", "OLD")}
                {_totals("+", "NEW")}
            END""",
        ),
    ),
    Migration(
        2,
        "observations: the describer's confidence per stated slot",
        ("ALTER TABLE observations ADD COLUMN slot_confidence TEXT NOT NULL DEFAULT '{}'",),
    ),
    Migration(
        3,
        "clusters: the explanations of the latest merges into each cluster",
        ("ALTER TABLE clusters ADD COLUMN merge_notes TEXT NOT NULL DEFAULT '[]'",),
    ),
    Migration(
        4,
        "core_state: the clustering core's learned state, one blob per name",
        (
            """CREATE TABLE core_state (
                name TEXT PRIMARY KEY,
                saved_at REAL NOT NULL,
                state BLOB NOT NULL
            )""",
        ),
    ),
)

LATEST_VERSION = MIGRATIONS[-1].version


def _check_registry() -> None:
    versions = [m.version for m in MIGRATIONS]
    if versions != list(range(1, len(versions) + 1)):
        raise StoreError(f"migrations must be numbered 1..n in order, got {versions}")


def current_version(conn: sqlite3.Connection) -> int:
    """Highest applied migration, 0 for an empty file; refuses foreign SQLite files.

    Raises:
        StoreError: the file is not a TD-SP store (other application id, or tables but no
            migration record).
    """
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if app_id not in (0, APPLICATION_ID):
        raise StoreError(
            f"not a TD-SP store: application_id is {app_id:#x}, expected {APPLICATION_ID:#x}"
        )
    if "schema_migrations" not in tables:
        if tables:
            raise StoreError(
                "not a TD-SP store: it has tables "
                f"({', '.join(sorted(tables)[:5])}) but no schema_migrations table"
            )
        return 0
    row = conn.execute("SELECT max(version) FROM schema_migrations").fetchone()
    return int(row[0] or 0)


def migrate(conn: sqlite3.Connection) -> list[int]:
    """Apply every pending migration in one transaction; returns the versions applied.

    Raises:
        StoreError: foreign file, or a schema newer than :data:`LATEST_VERSION`.
    """
    _check_registry()
    conn.execute("BEGIN IMMEDIATE")
    try:
        version = current_version(conn)
        if version > LATEST_VERSION:
            raise StoreError(
                f"store schema version {version} is newer than this software supports "
                f"({LATEST_VERSION}); upgrade tdsp to open it"
            )
        applied = []
        if version == 0:
            conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            conn.execute(
                "CREATE TABLE schema_migrations (version INTEGER PRIMARY KEY, "
                "name TEXT NOT NULL, applied_at REAL NOT NULL)"
            )
        for migration in MIGRATIONS:
            if migration.version <= version:
                continue
            for statement in migration.statements:
                conn.execute(statement)
            conn.execute(
                "INSERT INTO schema_migrations (version, name, applied_at) VALUES (?, ?, ?)",
                (migration.version, migration.name, time.time()),
            )
            applied.append(migration.version)
        conn.execute(f"PRAGMA user_version = {LATEST_VERSION}")
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    return applied
