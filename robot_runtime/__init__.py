"""TD-SP on-robot runtime: perception, clustering, store, swarm exchange and the daemon.

Nothing in this package imports :mod:`hil`: the robot only ever sees pixels, serial frames and
peer messages.
"""

__version__ = "0.1.0"
