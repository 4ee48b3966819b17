"""Swarm exchange: robots that meet share clusters, with no central coordinator.

Layers, each replaceable: :mod:`.codec` (pure message bodies, schema-checked), :mod:`.auth`
(HMAC-SHA256 envelope, per-sender encryption, replay window), :mod:`.sync` (announce, encounter,
delta sync by version vectors, merge on receipt), :mod:`.transports` (ROS 2 topics, or the HIL's
simulated radio relay), all behind the ``PeerTransport`` port.
"""
