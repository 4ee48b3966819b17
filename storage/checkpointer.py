"""A background WAL checkpointer, so the writer's commits never pay for a checkpoint.

SQLite's automatic checkpoint runs inside the commit that crosses the WAL threshold: that commit
then copies megabytes back into the database and fsyncs it (tens of milliseconds), which would
land in the perception loop. The writer turns ``wal_autocheckpoint`` off and this thread, with its
own connection, runs ``PRAGMA wal_checkpoint(PASSIVE)`` when the WAL has grown past a threshold.
A passive checkpoint never blocks the writer or readers: it copies what it can and leaves the
rest for next time. The WAL restarts from its beginning only once a checkpoint has caught up with
the writer, which happens in the writer's pauses; a writer that never pauses (a bulk load, the
soak test) starves it, so the writer checkpoints itself when the WAL passes its hard limit
(:meth:`storage.store.Store.commit`). Started by ``Store.open``, stopped by ``Store.close``.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
from pathlib import Path

logger = logging.getLogger(__name__)


class Checkpointer:
    """Checkpoint ``path``'s WAL every ``interval_s`` once it exceeds ``threshold_bytes``."""

    def __init__(self, path: Path, threshold_bytes: int, interval_s: float = 0.25) -> None:
        self._path = path
        self._wal = path.with_name(path.name + "-wal")
        self._threshold = threshold_bytes
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.checkpoints = 0
        self.failures = 0

    def start(self) -> None:
        """Start the thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name=f"checkpoint:{self._path.name}", daemon=True
            )
            self._thread.start()

    def stop(self) -> None:
        """Stop and join the thread (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
            self._thread = None

    def wal_bytes(self) -> int:
        """Current size of the WAL file [bytes] (0 when absent)."""
        try:
            return self._wal.stat().st_size
        except FileNotFoundError:
            return 0

    def _run(self) -> None:
        try:
            conn = sqlite3.connect(str(self._path), isolation_level=None, timeout=1.0)
        except sqlite3.Error as error:
            logger.warning("checkpointer for %s cannot connect: %s", self._path, error)
            return
        try:
            while not self._stop.wait(self._interval_s):
                if self.wal_bytes() < self._threshold:
                    continue
                try:
                    conn.execute("PRAGMA wal_checkpoint(PASSIVE)").fetchone()
                    self.checkpoints += 1
                except sqlite3.Error as error:  # busy or I/O: try again next time
                    self.failures += 1
                    if self.failures % 100 == 1:
                        logger.warning("checkpoint of %s failed: %s", self._path, error)
        finally:
            conn.close()
