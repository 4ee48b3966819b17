"""The daemon's loops. Each takes the :class:`LoopHost` it runs in (the daemon's ``App``).

Bad input inside a loop (an unusable crop, a peer's junk) is counted and dropped by the stage
that meets it; only a fault of the daemon itself ends a loop (and with it the daemon, which
systemd restarts).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Protocol

from robot_runtime.daemon.steps import started
from tdsp_core.errors import EndOfStream

if TYPE_CHECKING:
    from robot_runtime.config import DaemonConfig
    from robot_runtime.daemon.identity import IdentityStage
    from robot_runtime.daemon.perception import FramePerception
    from robot_runtime.daemon.status import DaemonStatus
    from robot_runtime.exploration_loop import ExplorationLoop
    from robot_runtime.ports import FrameSource
    from robot_runtime.swarm.sync import Exchange
    from tdsp_core.types import Frame

logger = logging.getLogger(__name__)


class LoopHost(Protocol):
    """What the loops use of the daemon (:class:`~robot_runtime.daemon.app.App` has it)."""

    config: DaemonConfig
    status: DaemonStatus
    stop_event: threading.Event
    camera: FrameSource | None
    perception: FramePerception | None
    identity: IdentityStage | None
    exchange: Exchange | None
    exploration: ExplorationLoop | None

    def beat(self, loop: str) -> None: ...

    def note_frame(self, frame: Frame) -> None: ...

CAMERA_TIMEOUT_S = 0.5  # a read waits this long before the loop checks for a stop [s]
IDLE_WAIT_MAX_S = 0.25  # longest the identity thread waits for a crop between checks [s]
LOCKSTEP_FRAME_TIMEOUT_S = 120.0  # a lock-step world may be slow, never silent this long [s]


def camera_loop(app: LoopHost) -> None:
    """Frames in, tracks and key-frame crops out; never waits for the describer."""
    camera, perception = started(app.camera, "camera"), started(app.perception, "perception")
    while not app.stop_event.is_set():
        app.beat("camera")
        start = time.perf_counter()
        frame = camera.read(CAMERA_TIMEOUT_S)
        if frame is None:
            if camera.ended:
                raise EndOfStream(f"camera {app.config.camera.url} ended")
            continue
        app.status.time("camera", time.perf_counter() - start)
        app.status.count("frames")
        app.note_frame(frame)
        perception.process(frame)


def identity_loop(app: LoopHost) -> None:
    """Crops in, observations, clusters and swarm exchange out (the store's one writer)."""
    perception = started(app.perception, "perception")
    identity = started(app.identity, "identity stage")
    next_exchange = 0.0
    while not app.stop_event.is_set():
        app.beat("identity")
        # Wait on the selector's condition (woken by a queued crop, or by App.stop), at most
        # until the next swarm exchange is due.
        wait_s = IDLE_WAIT_MAX_S
        if app.exchange is not None:
            wait_s = min(wait_s, max(0.0, next_exchange - time.monotonic()))
        crop = perception.take_crop(wait_s)
        now = time.monotonic()
        if crop is not None:
            identity.observe(crop)
        identity.tick()
        if app.exchange is not None and now >= next_exchange:
            start = time.perf_counter()
            app.exchange.tick(now)
            app.status.time("exchange", time.perf_counter() - start)
            next_exchange = now + app.config.pipeline.exchange_period_s


def lockstep_round(app: LoopHost) -> None:
    """One frame, handled completely: perception, identity, exchange, then control."""
    perception = started(app.perception, "perception")
    identity = started(app.identity, "identity stage")
    frame = started(app.camera, "camera").read(LOCKSTEP_FRAME_TIMEOUT_S)
    if frame is None:
        return
    app.status.count("frames")
    app.note_frame(frame)
    perception.process(frame)
    while (crop := perception.take_crop()) is not None:
        identity.observe(crop)
    identity.tick()
    if app.exchange is not None:
        start = time.perf_counter()
        app.exchange.tick(frame.t)
        app.status.time("exchange", time.perf_counter() - start)
    if app.exploration is not None:
        # Last, right before the next frame is asked for: the world applies this command in
        # the next round. The base's watchdog runs on the wall clock; on a loaded machine it
        # may stop the motors while this round's perception runs, and sending (every round,
        # ``resend_s = 0``) at the end restores the decided command before the world reads it.
        app.exploration.step(wait_proximity_s=app.config.pipeline.proximity_wait_s)
