"""The robot's SQLite cluster store: observations, clusters, merges, bounded memory.

``Store`` (writer) and ``StoreReader`` (read-only views) live in :mod:`storage.store` and
:mod:`storage.reader`; the retention policy is the pure :mod:`storage.eviction`.
"""
