"""Fault injection in a HIL run: break things on purpose and measure what it cost.

:class:`FaultInjector` is called after every round of the world server (simulated time only moves
there), starts each fault of :mod:`hil.runner.fault_spec` when its time comes, ends it, and
records for ``metrics.json``'s ``faults`` section what happened and what it cost:

- ``kill``: the observations committed at the kill (read from the killed daemon's store and its
  WAL) that are missing once the restarted daemon asks for frames again (must be 0), the store's
  integrity after the kill, the seconds from the restart to ready (asking for frames), and the
  milliseconds until the base's watchdog stopped the motors after the heartbeats stopped.
- ``unplug``: motors stopped after the line went [ms], seconds from replug until the firmware
  obeys a velocity command again, and whether the daemon lived through it.
- ``stall``: frames served frozen, and whether the daemon lived through it.
- ``partition``: simulated seconds and radio bytes, from the heal, until each of the two robots
  holds every event the other had originated by the heal.
- ``clock``: once the robot committed an observation of its own after the step, how many
  observations it held at the step are missing (must be 0), how far their stored times moved
  (the daemon moves them onto the new base: the step), and whether its new observations are
  still newer than those it held (``order_kept``, must be true).

Wall-clock figures (ms, s to ready) depend on the machine; simulated ones do not.
"""

from __future__ import annotations

import logging
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.runner.fault_spec import FaultSpec
from hil.wiring.server import WorldServer
from storage.reader import StoreReader

logger = logging.getLogger(__name__)

#: deploy/tdsp.service's ``RestartSec``: systemd restarts a killed daemon this long after [s].
RESTART_S = 2.0
#: A partition's catch-up is checked every this many rounds (each check opens two stores).
CATCH_UP_CHECK_ROUNDS = 5

Restart = Callable[[int], subprocess.Popen[bytes]]


@dataclass
class _Active:
    spec: FaultSpec
    record: dict[str, Any]
    started_wall: float = 0.0
    ended: bool = False  # the fault's own window is over (kill: restarted)
    done: bool = False  # nothing more to measure
    state: dict[str, Any] = field(default_factory=dict)


def _store_ids(path: Path) -> set[str] | None:
    """Observation ids held by a store file (with its WAL), or None when it cannot be read."""
    try:
        reader = StoreReader.open_readonly(path)
    except Exception as error:  # reported as a cost, never fatal to the run
        logger.warning("fault: cannot read %s: %s", path, error)
        return None
    try:
        return {o.obs_id for c in reader.clusters() for o in reader.members(c.cluster_id)}
    finally:
        reader.close()


def _store_times(path: Path, origin: str) -> dict[str, float] | None:
    """``obs_id -> t`` of the observations ``origin`` made that a store holds (None: unreadable)."""
    try:
        reader = StoreReader.open_readonly(path)
    except Exception as error:
        logger.warning("fault: cannot read %s: %s", path, error)
        return None
    try:
        return {o.obs_id: o.t for c in reader.clusters() for o in reader.members(c.cluster_id)
                if o.origin == origin}
    finally:
        reader.close()


def _integrity(path: Path) -> list[str]:
    try:
        reader = StoreReader.open_readonly(path)
    except Exception as error:
        return [f"cannot open: {error}"]
    try:
        return reader.integrity_errors()
    finally:
        reader.close()


def _vector(path: Path) -> dict[str, int]:
    try:
        reader = StoreReader.open_readonly(path)
    except Exception:
        return {}
    try:
        return reader.version_vector()
    finally:
        reader.close()


class FaultInjector:
    """Runs the faults of one HIL run from the world server's ``on_round`` hook.

    Args:
        faults: the run's faults.
        processes: robot id -> its daemon process (replaced here on a restart).
        restart: starts robot R's daemon again on its data directory.
        store_path: robot id -> its store file.
    """

    def __init__(self, faults: list[FaultSpec], processes: dict[int, subprocess.Popen[bytes]],
                 restart: Restart, store_path: Callable[[int], Path]) -> None:
        self._active = [_Active(f, {"fault": f.text, "kind": f.kind}) for f in faults]
        self._processes = processes
        self._restart = restart
        self._store_path = store_path

    def on_round(self, server: WorldServer) -> None:
        now = server.world.t
        for fault in self._active:
            if fault.done:
                continue
            handler = getattr(self, f"_{fault.spec.kind}")
            handler(fault, server, now)

    def report(self) -> list[dict[str, Any]]:
        """One record per fault (those that never started say so)."""
        for fault in self._active:
            fault.record.setdefault("happened", False)
            if fault.record["happened"] and not fault.done:
                fault.record["complete"] = False  # the run ended before it was measured
        return [fault.record for fault in self._active]

    # --- kinds ------------------------------------------------------------------------------

    def _kill(self, fault: _Active, server: WorldServer, now: float) -> None:
        rid = fault.spec.robots[0]
        links = server.robots[rid]
        record = fault.record
        if not record.get("happened"):
            if now < fault.spec.at_s:
                return
            process = self._processes[rid]
            trips = len(links.firmware.watchdog_trip_times)
            process.send_signal(signal.SIGKILL)
            process.wait(timeout=30)
            fault.started_wall = time.monotonic()
            fault.state.update(trips=trips, hellos=links.hellos)
            committed = _store_ids(self._store_path(rid))
            fault.state["committed"] = committed or set()
            errors = _integrity(self._store_path(rid))
            record.update(happened=True, sim_t=round(now, 2), exit=process.returncode,
                          committed_before_kill=len(fault.state["committed"]),
                          store_integrity="ok" if not errors else "; ".join(errors[:3]))
            return
        self._note_motor_stop(fault, links, "motors_stopped_after_kill_ms")
        if not fault.ended:
            if time.monotonic() - fault.started_wall >= RESTART_S:
                self._processes[rid] = self._restart(rid)
                fault.state["restarted_wall"] = time.monotonic()
                fault.ended = True
                record["restarted_sim_t"] = round(now, 2)
            return
        if links.hellos > fault.state["hellos"] and links.requests > 0:
            record["ready_after_restart_s"] = round(
                links.first_request_at - fault.state["restarted_wall"], 2)
            after = _store_ids(self._store_path(rid)) or set()
            record["committed_missing_after_restart"] = len(fault.state["committed"] - after)
            fault.done = "motors_stopped_after_kill_ms" in record

    def _unplug(self, fault: _Active, server: WorldServer, now: float) -> None:
        rid = fault.spec.robots[0]
        firmware = server.robots[rid].firmware
        record = fault.record
        if not record.get("happened"):
            if now < fault.spec.at_s:
                return
            fault.state["trips"] = len(firmware.watchdog_trip_times)
            firmware.unplug()
            fault.started_wall = time.monotonic()
            record.update(happened=True, sim_t=round(now, 2))
            return
        self._note_motor_stop(fault, server.robots[rid], "motors_stopped_after_unplug_ms")
        if not fault.ended:
            if now >= fault.spec.at_s + fault.spec.duration_s:
                firmware.replug()
                fault.ended = True
                fault.state["replugged_wall"] = time.monotonic()
                fault.state["commands"] = firmware.core.counters["SetVelocity"]
            return
        if firmware.core.counters["SetVelocity"] > fault.state["commands"]:
            record["commands_again_after_replug_s"] = round(
                time.monotonic() - fault.state["replugged_wall"], 2)
            record["daemon_alive"] = self._processes[rid].poll() is None
            fault.done = True

    def _stall(self, fault: _Active, server: WorldServer, now: float) -> None:
        rid = fault.spec.robots[0]
        record = fault.record
        if not record.get("happened"):
            if now < fault.spec.at_s:
                return
            server.frozen.add(rid)
            fault.state["frames"] = server.robots[rid].frames
            record.update(happened=True, sim_t=round(now, 2))
            return
        if now >= fault.spec.at_s + fault.spec.duration_s:
            server.frozen.discard(rid)
            record["frames_frozen"] = server.robots[rid].frames - fault.state["frames"]
            record["daemon_alive"] = self._processes[rid].poll() is None
            fault.done = True

    def _partition(self, fault: _Active, server: WorldServer, now: float) -> None:
        pair = frozenset(fault.spec.robots)
        record = fault.record
        if not record.get("happened"):
            if now < fault.spec.at_s:
                return
            server.radio.cut.add(pair)
            record.update(happened=True, sim_t=round(now, 2))
            return
        if not fault.ended:
            if now >= fault.spec.at_s + fault.spec.duration_s:
                server.radio.cut.discard(pair)
                fault.ended = True
                fault.state.update(heal_t=now, wall=time.monotonic(), round=server.round,
                                   bytes=self._delivered(server, fault.spec.robots),
                                   targets=self._own_seqs(fault.spec.robots))
            return
        if (server.round - fault.state["round"]) % CATCH_UP_CHECK_ROUNDS:
            return
        if self._caught_up(fault.spec.robots, fault.state["targets"]):
            record.update(
                catch_up_sim_s=round(now - fault.state["heal_t"], 2),
                catch_up_wall_s=round(time.monotonic() - fault.state["wall"], 2),
                catch_up_bytes=self._delivered(server, fault.spec.robots) - fault.state["bytes"],
                events_to_catch_up=fault.state["targets"])
            fault.done = True

    def _clock(self, fault: _Active, server: WorldServer, now: float) -> None:
        rid = fault.spec.robots[0]
        record = fault.record
        if not record.get("happened"):
            if now < fault.spec.at_s:
                return
            fault.state["before"] = _store_times(self._store_path(rid), f"r{rid}") or {}
            server.clocks[rid].step(fault.spec.step_s)
            record.update(happened=True, sim_t=round(now, 2), step_s=fault.spec.step_s,
                          observations_at_step=len(fault.state["before"]))
            return
        if (server.round - fault.state.setdefault("round", server.round)) % CATCH_UP_CHECK_ROUNDS:
            return
        after = _store_times(self._store_path(rid), f"r{rid}")
        before: dict[str, float] = fault.state["before"]
        new = [t for obs_id, t in (after or {}).items() if obs_id not in before]
        if after is None or not new:
            return  # nothing stamped on the stepped clock yet
        kept = [obs_id for obs_id in before if obs_id in after]
        moved = [after[obs_id] - before[obs_id] for obs_id in kept]
        record.update(
            committed_missing_after_step=len(before) - len(kept),
            stored_times_moved_s=round(sum(moved) / len(moved), 3) if moved else None,
            order_kept=not kept or min(new) >= max(after[obs_id] for obs_id in kept),
            checked_sim_t=round(now, 2),
            daemon_alive=self._processes[rid].poll() is None)
        fault.done = True

    # --- helpers ----------------------------------------------------------------------------

    @staticmethod
    def _note_motor_stop(fault: _Active, links: Any, key: str) -> None:
        times = links.firmware.watchdog_trip_times
        if key not in fault.record and len(times) > fault.state["trips"]:
            fault.record[key] = round(1000 * (times[fault.state["trips"]] - fault.started_wall))

    @staticmethod
    def _delivered(server: WorldServer, robots: tuple[int, ...]) -> int:
        return sum(server.radio.stats.delivered_bytes.get(r, 0) for r in robots)

    def _own_seqs(self, robots: tuple[int, ...]) -> dict[str, int]:
        return {f"r{r}": _vector(self._store_path(r)).get(f"r{r}", 0) for r in robots}

    def _caught_up(self, robots: tuple[int, ...], targets: dict[str, int]) -> bool:
        for robot in robots:
            held = _vector(self._store_path(robot))
            for origin, seq in targets.items():
                if origin != f"r{robot}" and held.get(origin, 0) < seq:
                    return False
        return True
