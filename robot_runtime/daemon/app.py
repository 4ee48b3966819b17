"""The robot daemon's lifecycle: ordered start, loops, reverse stop.

``App(config).run()`` starts, in order: the store, the models (warmed up), the clustering
state (rebuilt from the store), the base link and exploration, the camera, the query socket and
the swarm exchange; then tells systemd it is ready and pings its watchdog while frames keep being
processed. SIGTERM and SIGINT set one stop event; stopping undoes the steps in reverse, flushing
pending summaries so the store is consistent.

Two schedulings (``pipeline.scheduling``):

- ``threads`` (a robot): the camera loop (detect, track, key frames) never waits for the
  describer; the identity thread (describe, embed, cluster, store, swarm exchange) takes crops
  from the key-frame selector's bounded, locked queue (waiting on its condition); the
  exploration loop and the link's heartbeat have threads of their own.
- ``lockstep`` (the HIL): one loop handles each frame completely (control, perception, identity,
  exchange) before asking for the next, with time taken from the frames, so a run repeats.

Two clocks (:mod:`robot_runtime.clock`): durations on the monotonic clock; what is stored or sent
on the shared clock through one :class:`~robot_runtime.clock.TimeBase` (``self.time``): the wall
clock in ``threads`` scheduling, the frames' ``stamp`` (each robot's own skewed clock, served by
the HIL world) in ``lockstep``.
"""

from __future__ import annotations

import logging
import random
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robot_runtime.clock import TimeBase, WallClock
from robot_runtime.config import DaemonConfig
from robot_runtime.daemon.memory import TRIM_PERIOD_S, configure_malloc, release_free_memory
from robot_runtime.daemon.notify import SystemdNotifier, watchdog_period_s
from robot_runtime.daemon.perception import FramePerception
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.daemon.steps import Step, started
from tdsp_core.errors import EndOfStream, TdspError

if TYPE_CHECKING:  # the components are imported by the steps that build them
    from firmware_bridge.messages import BaseLink, Odometry
    from robot_runtime.daemon.identity import IdentityStage
    from robot_runtime.exploration_loop import ExplorationLoop
    from robot_runtime.ports import Detector, FrameSource
    from robot_runtime.query.server import QueryServer
    from robot_runtime.query.service import QueryService
    from robot_runtime.swarm.sync import Exchange
    from storage.store import Store
    from tdsp_core.types import Frame

logger = logging.getLogger(__name__)



class App:
    """One robot's daemon. ``run()`` blocks until stopped (signal, end of stream, fatal error)."""

    def __init__(self, config: DaemonConfig) -> None:
        self.config = config
        self.robot_id = config.robot.id
        self.data_dir = Path(config.robot.data_dir)
        self.status = DaemonStatus()
        self.stop_event = threading.Event()
        self.notifier = SystemdNotifier()
        self._started: list[Step] = []
        self._threads: list[threading.Thread] = []
        self._alive: dict[str, float] = {}  # loop name -> its last iteration [monotonic s]
        self._frame_t = 0.0
        self._frame_stamp: float | None = None
        self.time = self._timebase(config.pipeline.scheduling)
        self.store: Store | None = None
        self.identity: IdentityStage | None = None
        self.perception: FramePerception | None = None
        self._detector: Detector | None = None
        self.camera: FrameSource | None = None
        self.link: BaseLink | None = None
        self.exploration: ExplorationLoop | None = None
        self.exchange: Exchange | None = None
        self.query_server: QueryServer | None = None
        self.query_service: QueryService | None = None
        self.error: BaseException | None = None

    def _timebase(self, scheduling: str) -> TimeBase:
        """The shared clock: the wall clock on a robot; in lock-step runs the frames' stamps
        (their time when a world sends none), with the frames' time as the monotonic clock."""
        if scheduling == "lockstep":
            return TimeBase(
                lambda: self._frame_t if self._frame_stamp is None else self._frame_stamp,
                lambda: self._frame_t)
        return TimeBase(WallClock().now, time.monotonic)

    def note_frame(self, frame: Frame) -> None:
        """The loops report each frame read: its times drive the lock-step clocks."""
        self._frame_t, self._frame_stamp = frame.t, frame.stamp

    # --- lifecycle ------------------------------------------------------------------------

    def steps(self) -> list[Step]:
        steps: list[Step] = [
            ("store", self._open_store, self._close_store),
            ("models", self._load_models, lambda: None),
            ("base", self._open_base, self._close_base),
            ("camera", self._open_camera, self._close_camera),
            ("query socket", self._open_query, self._close_query),
        ]
        if self.config.exchange.enabled:
            steps.append(("swarm exchange", self._open_exchange, self._close_exchange))
        return steps

    def start(self) -> None:
        configure_malloc()
        for name, start, stop in self.steps():
            logger.info("starting %s", name)
            start()
            self._started.append((name, start, stop))
            if name == "models":
                release_free_memory()  # the models' load-time garbage (see memory.py)
        release_free_memory()
        self.notifier.ready()
        logger.info("robot %s ready (%s)", self.robot_id, self.config.pipeline.scheduling)

    def stop(self) -> None:
        self.stop_event.set()
        self.notifier.stopping()
        if self.perception is not None:
            self.perception.keyframes.wake()  # the identity thread may wait for a crop
        for thread in self._threads:
            thread.join(timeout=10.0)
        counters = self.status.snapshot()["counters"]
        logger.info("robot %s stopping after %s", self.robot_id,
                    ", ".join(f"{k}={v}" for k, v in sorted(counters.items())) or "no frames")
        while self._started:
            name, _, stop = self._started.pop()
            logger.info("stopping %s", name)
            try:
                stop()
            except Exception:  # keep undoing the other steps
                logger.exception("stopping %s failed", name)

    def run(self) -> int:
        """Start, loop until stopped, stop. Returns the exit status."""
        self._install_signals()
        try:
            self.start()
            if self.config.pipeline.scheduling == "lockstep":
                self._lockstep_loop()
            else:
                self._threaded_loops()
        except EndOfStream:
            logger.info("camera stream ended")
        except TdspError as error:
            self.error = error
            logger.error("%s", error)
        finally:
            self.stop()
        return 1 if self.error else 0

    def _install_signals(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in (signal.SIGTERM, signal.SIGINT):
            signal.signal(signum, lambda *_: self.stop_event.set())

    # --- steps ----------------------------------------------------------------------------

    def _open_store(self) -> None:
        from storage.store import Store

        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.store = Store.open(self.data_dir / self.config.store.path, self.config.store.limits(),
                                self.robot_id, clock=self.time.last)

    def _close_store(self) -> None:
        if self.identity is not None:
            self.identity.flush()
        started(self.store, "store").close()

    def _load_models(self) -> None:
        from robot_runtime.daemon.components import build_detector, build_identity

        self.identity = build_identity(self.config, started(self.store, "store"), self.status,
                                       self.time)
        self._detector = build_detector(self.config)

    def _open_base(self) -> None:
        from firmware_bridge.link_settings import LinkSettings
        from firmware_bridge.urls import open_base_link
        from robot_runtime.exploration import BallisticWalk, WalkParameters
        from robot_runtime.exploration_loop import ExplorationLoop

        self.link = open_base_link(self.config.base.url, LinkSettings.from_config(self.config.base))
        walk = BallisticWalk(WalkParameters.from_config(self.config.exploration),
                             random.Random(f"{self.config.exploration.seed}:{self.robot_id}"))
        if self.config.exploration.enabled:
            lockstep = self.config.pipeline.scheduling == "lockstep"
            self.exploration = ExplorationLoop(
                self.link, walk, self.config.exploration.control_period_s,
                clock=(lambda: self._frame_t) if lockstep else time.monotonic,
                resend_s=0.0 if lockstep else 1.0)
            if not lockstep:
                self.exploration.start()

    def _close_base(self) -> None:
        if self.exploration is not None:
            self.exploration.stop()
        started(self.link, "base link").close()

    def _open_camera(self) -> None:
        from robot_runtime.camera import open_frame_source

        self.camera = open_frame_source(self.config.camera)
        fps = float(self.camera.fps or self.config.camera.fps)
        self.perception = FramePerception(self.config.tracker, self.config.keyframes,
                                          started(self._detector, "detector"), fps, self.status,
                                          hfov_deg=self.config.camera.hfov_deg, yaw=self._yaw)

    def _close_camera(self) -> None:
        started(self.camera, "camera").close()

    def _open_query(self) -> None:
        from robot_runtime.daemon.components import build_query_server

        self.query_server, self.query_service = build_query_server(
            self.config, self.stats, started(self.identity, "identity stage").embedder)
        self.query_server.start()

    def _close_query(self) -> None:
        started(self.query_server, "query server").stop()

    def _open_exchange(self) -> None:
        from robot_runtime.daemon.components import query_answers
        from robot_runtime.daemon.swarm_link import SwarmSink, build_exchange

        store, identity = started(self.store, "store"), started(self.identity, "identity stage")
        sink = SwarmSink(store, identity.engine, identity.now, self.status)
        self.exchange = build_exchange(
            self.config.exchange, self.robot_id, self.data_dir, store, sink, self._pose,
            query_answers(started(self.query_service, "query service")))

    def _close_exchange(self) -> None:
        started(self.exchange, "swarm exchange").close()

    def _odometry(self) -> Odometry | None:
        """The base's latest odometry, ``None`` with no base link or none received yet."""
        from firmware_bridge.messages import Odometry

        latest = self.link.latest.get(Odometry) if self.link is not None else None
        return latest if isinstance(latest, Odometry) else None

    def _yaw(self) -> float | None:
        """The base's latest odometry heading [rad], for the tracker's motion compensation."""
        odometry = self._odometry()
        return odometry.theta if odometry is not None else None

    def _pose(self) -> tuple[float, float, float]:
        started(self.link, "base link")
        odometry = self._odometry()
        if odometry is not None:
            return (odometry.x, odometry.y, odometry.theta)
        return (0.0, 0.0, 0.0)

    # --- loops ----------------------------------------------------------------------------

    def _lockstep_loop(self) -> None:
        from robot_runtime.daemon.loops import lockstep_round

        while not self.stop_event.is_set():
            lockstep_round(self)

    def _threaded_loops(self) -> None:
        from robot_runtime.daemon.loops import camera_loop, identity_loop

        for name, target in (("camera", camera_loop), ("identity", identity_loop)):
            thread = threading.Thread(target=self._guard(target), name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        period = watchdog_period_s() or 1.0
        next_trim = time.monotonic() + TRIM_PERIOD_S
        while not self.stop_event.wait(period):
            if self.loops_alive():
                self.notifier.watchdog()
            if time.monotonic() >= next_trim:
                release_free_memory()
                next_trim = time.monotonic() + TRIM_PERIOD_S
        if self.error is not None:
            raise self.error

    def _guard(self, target: Callable[[App], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                target(self)
            except EndOfStream:
                logger.info("camera stream ended")
            except BaseException as error:  # a dead loop stops the daemon: systemd restarts it
                logger.exception("%s loop died", threading.current_thread().name)
                self.error = error if isinstance(error, TdspError) else TdspError(repr(error))
            finally:
                self.stop_event.set()
        return run

    def beat(self, loop: str) -> None:
        """A loop says it is alive (once per iteration, whether or not a frame or crop came)."""
        self._alive[loop] = time.monotonic()

    def loops_alive(self) -> bool:
        """Every loop thread iterated within ``pipeline.watchdog_stall_s``: ping the watchdog.

        A stalled camera does not count as dead (the camera loop still iterates, the source
        reopens the device and ``tdsp status`` reports the stall); a loop stuck in a model call
        or dead does, and systemd then restarts the daemon.
        """
        now = time.monotonic()
        stall_s = self.config.pipeline.watchdog_stall_s
        return all(thread.is_alive() and now - self._alive.get(thread.name, 0.0) < stall_s
                   for thread in self._threads)

    # --- status ---------------------------------------------------------------------------

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {"robot": self.robot_id, **self.status.snapshot()}
        if self.perception is not None:
            out["perception"] = self.perception.stats()
        if self.camera is not None:
            out["camera"] = self.camera.stats()
        if self.link is not None:
            out["base"] = self.link.stats()
        if self.exploration is not None:
            out["exploration"] = self.exploration.stats()
        if self.exchange is not None:
            out["exchange"] = self.exchange.stats.as_dict()
        if self.identity is not None:
            out["clustering"] = self.identity.engine.stats()
        return out
