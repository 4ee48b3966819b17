"""The world process: serves every robot's camera, firmware and radio, in lock-step rounds.

A round: (1) wait until every robot asked for its next frame (it finished the previous one and
its commands are acknowledged), (2) step the world for one frame period with the commanded
velocities, (3) deliver the radio messages of the round, (4) publish each robot's odometry and
proximity on its pty, (5) render and send each robot its frame, recording the ground truth
(for the evaluation only; no daemon ever sees it). A frame carries the world time ``t`` (the
robot's monotonic clock) and ``stamp``, the robot's own shared clock (:mod:`hil.wiring.clocks`:
offset, drift, steps). Nothing depends on how fast a robot is, so
the same seed gives the same run on any machine.
"""

from __future__ import annotations

import json
import logging
import math
import os
import selectors
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from hil.render.renderer import Renderer
from hil.wiring.clocks import RobotClock
from hil.wiring.firmware_host import PtyFirmware
from hil.wiring.radio import Radio
from hil.world.simulation import World
from robot_runtime.wire import MessageSocket
from tdsp_core.errors import LinkError, ProtocolError

logger = logging.getLogger(__name__)

LOOP_TICK_S = 0.002  # event-loop wake-up for firmware ticks [s]


@dataclass
class RobotLinks:
    firmware: PtyFirmware
    camera: MessageSocket | None = None
    radio: MessageSocket | None = None
    waiting: bool = False  # asked for the next frame
    dead: bool = False  # its camera link dropped: the world goes on without it
    frames: int = 0
    hellos: int = 0  # camera connections (a restarted daemon connects again)
    requests: int = 0  # frames asked for since its last camera connection
    first_request_at: float = 0.0  # when it first asked since connecting [monotonic s]


@dataclass
class RoundStats:
    rounds: int = 0
    render_s: float = 0.0
    world_s: float = 0.0
    wait_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


class WorldServer:
    """Runs one scenario for ``duration_s`` simulated seconds against connected daemons."""

    def __init__(
        self,
        world: World,
        socket_path: Path,
        gt_log: IO[str] | None,
        duration_s: float,
        baud: int = 115_200,
        on_round: Callable[[WorldServer], None] | None = None,
        clocks: dict[int, RobotClock] | None = None,
    ) -> None:
        self.world = world
        scenario = world.scenario
        self.spec = scenario.camera
        self.period_s = 1.0 / self.spec.fps
        self.substeps = max(1, round(self.period_s / scenario.dt_s))
        self.duration_s = duration_s
        self.over = False  # the duration is reached: radio sends are acknowledged, not sent
        self.renderer = Renderer(self.spec, world.venue, world.obstacles, world.seed)
        comm = scenario.communication
        self.radio = Radio(
            comm.enabled,
            comm.range_m,
            comm.loss,
            comm.bandwidth_bps,
            np.random.default_rng([world.seed, 7]),
        )
        self.robots = {rid: RobotLinks(PtyFirmware(baud=baud)) for rid in world.robot_ids}
        # Each robot's shared clock (frames' ``stamp``); the world time when not given.
        self.clocks = clocks or {rid: RobotClock() for rid in world.robot_ids}
        self.socket_path = Path(socket_path)
        self._gt_log = gt_log
        self._on_round = on_round
        self._selector = selectors.DefaultSelector()
        self._listener = self._listen(self.socket_path)
        self._unassigned: list[MessageSocket] = []
        self.stats = RoundStats()
        self.round = 0
        self.frozen: set[int] = set()  # robots whose camera repeats its last image (stall fault)
        self._last_rendered: dict[int, Any] = {}
        n_beams = scenario.base.proximity_beams
        self._bearings = [
            math.remainder(2 * math.pi * k / n_beams, 2 * math.pi) for k in range(n_beams)
        ]
        for rid, links in self.robots.items():
            self._selector.register(links.firmware.fileno(), selectors.EVENT_READ, ("pty", rid))

    # --- set-up ---------------------------------------------------------------------------

    def _listen(self, path: Path) -> socket.socket:
        if path.exists():
            path.unlink()
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(str(path))
        listener.listen(64)
        listener.setblocking(False)
        self._selector.register(listener, selectors.EVENT_READ, ("listen", None))
        return listener

    def pty_path(self, robot_id: int) -> str:
        return self.robots[robot_id].firmware.slave_path

    # --- event loop -----------------------------------------------------------------------

    def serve(self, ready_timeout_s: float = 120.0) -> None:
        """Wait for every robot to connect, then run rounds until the duration is reached."""
        deadline = time.monotonic() + ready_timeout_s
        while not self._all_connected():
            if time.monotonic() > deadline:
                missing = [r for r, links in self.robots.items() if not self._connected(links)]
                raise LinkError(f"robots {missing} did not connect within {ready_timeout_s} s")
            self._pump(0.05)
        while self.world.t < self.duration_s - 1e-9:
            wait_start = time.perf_counter()
            while not all(links.waiting or links.dead for links in self.robots.values()):
                self._pump(LOOP_TICK_S)
            if all(links.dead for links in self.robots.values()):
                raise LinkError("every robot disconnected")
            self.stats.wait_s += time.perf_counter() - wait_start
            self._run_round()
        self.over = True
        for links in self.robots.values():
            if links.camera is not None:
                self._reply(links.camera, {"op": "end"})

    def serve_stopping(self, running: Callable[[], bool], timeout_s: float) -> None:
        """After :meth:`serve`: go on acknowledging radio sends (without sending them: the world
        has stopped) and serving the bases while ``running()`` and for at most ``timeout_s``, so
        daemons that are stopping do not wait for an acknowledgement that never comes."""
        deadline = time.monotonic() + timeout_s
        while running() and time.monotonic() < deadline:
            self._pump(LOOP_TICK_S)

    def _connected(self, links: RobotLinks) -> bool:
        """Camera and firmware up, and the radio link too unless the scenario has no radio
        (then the daemons do not start the swarm exchange and never open it)."""
        radio = links.radio or not self.world.scenario.communication.enabled
        return bool(links.camera and radio and links.firmware.handshakes)

    def _all_connected(self) -> bool:
        return all(self._connected(links) for links in self.robots.values())

    def _pump(self, timeout_s: float) -> None:
        for key, _ in self._selector.select(timeout_s):
            kind, rid = key.data
            if kind == "listen":
                self._accept()
            elif kind == "pty":
                self.robots[rid].firmware.on_readable()
            else:
                self._on_socket(key.fileobj, kind, rid)
        for links in self.robots.values():
            links.firmware.tick()

    def _accept(self) -> None:
        try:
            sock, _ = self._listener.accept()
        except BlockingIOError:
            return
        conn = MessageSocket(sock, max_bytes=16 * 1024 * 1024)
        self._selector.register(sock, selectors.EVENT_READ, ("hello", conn))

    def _on_socket(self, sock: Any, kind: str, data: Any) -> None:
        conn: MessageSocket = data if kind == "hello" else self._conn_of(kind, data)
        try:
            messages = conn.recv_ready()
        except (LinkError, ProtocolError) as error:
            logger.warning("dropping %s link of robot %s: %s", kind, data, error)
            self._selector.unregister(sock)
            conn.close()
            if kind in ("camera", "radio"):
                links = self.robots[data]
                setattr(links, kind, None)
                links.dead = True
            return
        for message in messages:
            if kind == "hello":
                kind, data = self._hello(sock, conn, message)
            elif kind == "camera" and message.get("op") == "next":
                links = self.robots[data]
                links.waiting = True
                links.requests += 1
                if links.requests == 1:
                    links.first_request_at = time.monotonic()
            elif kind == "radio" and message.get("op") == "send":
                payload = message.get("p")
                if isinstance(payload, bytes) and not self.over:
                    self.radio.send(data, str(message.get("ch")), payload)
                self._reply(conn, {"op": "ack"})

    def _conn_of(self, kind: str, rid: int) -> MessageSocket:
        links = self.robots[rid]
        conn = links.camera if kind == "camera" else links.radio
        assert conn is not None  # registered only once connected
        return conn

    def _hello(self, sock: Any, conn: MessageSocket, message: dict) -> tuple[str, Any]:
        role = message.get("role")
        try:
            rid: int | None = int(str(message.get("robot")).removeprefix("r"))
        except ValueError:
            rid = None
        if rid not in self.robots or role not in ("camera", "radio"):
            logger.warning("bad hello %r", message)
            return "hello", conn
        links = self.robots[rid]
        setattr(links, role, conn)
        self._selector.modify(sock, selectors.EVENT_READ, (role, rid))
        if role == "camera":
            links.dead, links.waiting, links.requests = False, False, 0
            links.hellos += 1
            self._reply(
                conn,
                {
                    "op": "welcome",
                    "fps": self.spec.fps,
                    "width": self.spec.width,
                    "height": self.spec.height,
                },
            )
        return role, rid

    def _reply(self, conn: MessageSocket, message: dict) -> None:
        try:
            conn.send(message)
        except (LinkError, ProtocolError) as error:
            logger.warning("reply failed: %s", error)

    # --- one round ------------------------------------------------------------------------

    def _run_round(self) -> None:
        start = time.perf_counter()
        commands = {rid: links.firmware.command for rid, links in self.robots.items()}
        for _ in range(self.substeps):
            self.world.step(commands)
        positions = {rid: self.world.true_pose(rid)[:2] for rid in self.robots}
        for receiver, channel, payload in self.radio.deliver(positions, self.period_s):
            radio = self.robots[receiver].radio
            if radio is not None:
                self._reply(radio, {"op": "recv", "ch": channel, "p": payload})
        ranges = self.world.proximity_all()
        for index, (rid, links) in enumerate(self.robots.items()):
            links.firmware.publish_round(self.world.odometry(rid), ranges[index], self._bearings)
        self.stats.world_s += time.perf_counter() - start
        snapshot = self.world.snapshot()
        render_start = time.perf_counter()
        for rid, links in self.robots.items():
            if rid in self.frozen and rid in self._last_rendered:
                rendered = self._last_rendered[rid]  # a frozen camera: the same image again
            else:
                rendered = self.renderer.render(snapshot, rid)
                self._last_rendered[rid] = rendered
            links.waiting = False
            if links.camera is None:
                continue
            self._reply(
                links.camera,
                {"op": "frame", "index": self.round, "t": self.world.t,
                 "stamp": self.clocks[rid].read(self.world.t), "jpeg": rendered.jpeg()},
            )
            links.frames += 1
            if self._gt_log is not None:
                self._write_gt(rid, rendered)
        self.stats.render_s += time.perf_counter() - render_start
        self.stats.rounds += 1
        self.round += 1
        if self._on_round is not None:
            self._on_round(self)

    def _write_gt(self, rid: int, rendered: Any) -> None:
        x, y, theta = self.world.true_pose(rid)
        people = [
            {
                "id": p.id,
                "box": list(p.box),
                "visible_box": list(p.visible_box),
                "visible_fraction": p.visible_fraction,
                "distance_m": p.distance_m,
            }
            for p in rendered.people
        ]
        assert self._gt_log is not None
        self._gt_log.write(
            json.dumps(
                {
                    "frame": self.round,
                    "t": round(self.world.t, 6),
                    "robot": rid,
                    "pose": [x, y, theta],
                    "people": people,
                }
            )
            + "\n"
        )

    def close(self) -> None:
        for links in self.robots.values():
            for conn in (links.camera, links.radio):
                if conn is not None:
                    conn.close()
            links.firmware.close()
        self._selector.close()
        self._listener.close()
        try:
            os.unlink(self.socket_path)
        except OSError:
            pass
