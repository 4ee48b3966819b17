"""The robot's SQLite cluster store: observations, clusters, merges, bounded memory."""
