"""The robot daemon: one process tying camera, perception, store, base, query and swarm together."""
