"""A rig: some or all nodes on one python-can bus, their slots on one lockstep scheduler.

Frames a local node sends go on the bus (every other party on the channel sees them) and are handed to
the other local nodes directly, as a CAN controller shares a node's bus with its neighbours in the same
ECU; frames from the bus reach local nodes through the same dispatcher, in the rig's own thread: a tick
starts by draining the bus (every ``SIMULATED_POLL_EVERY_S`` on the simulated clock; on the wall clock every
tick, and in a split rig before each slot of a node that reads a peer's messages, so a frame the peer sent
earlier in the same tick is seen, as a notifier thread would have delivered it), and on the wall clock the
loop waits for its next tick *in*
``bus.recv(timeout)``, so a tester's request is dispatched the moment it arrives, with no notifier thread
between the bus and the nodes. On a time-scaled wall clock the frames carry simulated time (UNIX start +
rig time), so a log converts to the trace's own time axis, not the compressed wall one.

Every frame the rig sends or receives is recorded: counted and written to the log a batch at a time (every
``RECORD_EVERY_S`` of rig time, and when the rig stops), so the log holds the full trace in order and its
frame count is ``frames_total``. Frames from other threads (the hosted diagnostics' answers) join the batch
under a lock; the rig thread's own frames need none.

``services`` (the hosted diagnostics, an in-process tester, progress lines) start with the rig and stop when
it closes.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Sequence
from operator import attrgetter
from typing import Any, Protocol

import can

from hil_ecu.bus.clock import SimulatedClock, WallClock
from hil_ecu.bus.dbc import RigDbc
from hil_ecu.bus.pycan import frame_sender
from hil_ecu.bus.scheduler import LockstepScheduler, Task
from hil_ecu.bus.tracelog import write_batch
from hil_ecu.diag.addresses import is_diagnostic_id
from hil_ecu.nodes.base import Node

#: The offline simulator's step order (hil_ecu.sim.series), as slots on the bus.
HYBRID_SLOTS = ("veh.sense", "tem.account", "ems.strategy", "eg.step", "ecm.main", "bms.step", "ems.pedal",
                "tem.apply", "veh.body")
CONVENTIONAL_SLOTS = ("veh.sense", "ecm.main", "veh.body")
#: Recorded frames are counted and written at least this often (rig time).
RECORD_EVERY_S = 0.1
#: The simulated clock drains the bus this often (rig time): only testers and strangers send to a rig
#: that hosts every node, and 0.1 s of simulated time is well under a millisecond of theirs.
SIMULATED_POLL_EVERY_S = 0.1
#: Distinct frame IDs counted one by one in ``frames_by_id``; frames of further IDs are summed as ``other``.
MAX_COUNTED_IDS = 512

_ARBITRATION_ID = attrgetter("arbitration_id")


class Service(Protocol):
    """Something that runs beside the rig's loop in its own threads."""

    def start(self) -> object: ...

    def stop(self) -> None: ...


class Rig:
    def __init__(self, dbc: RigDbc, nodes: Sequence[Node], bus: can.BusABC, clock: SimulatedClock | WallClock,
                 slot_order: Iterable[str] = HYBRID_SLOTS, writer: can.Listener | None = None,
                 extra_listeners: Iterable[can.Listener] = ()) -> None:
        self.dbc = dbc
        self.nodes = list(nodes)
        self.bus = bus
        self.clock = clock
        self.writer = writer
        self.extra_listeners = list(extra_listeners)
        self.scheduler = LockstepScheduler(clock)
        self.frames_total = 0
        self.frames_by_id: Counter[int] = Counter()
        self.frames_other_ids = 0  # frames of IDs beyond MAX_COUNTED_IDS distinct ones
        self.unknown_ids = 0
        self.diag_frames = 0  # requests to and answers of the hosted diagnostics (11-bit; not in the DBC)
        self.bus_errors = 0
        self.writer_error: BaseException | None = None
        self._lock = threading.Lock()  # guards _pending against the diagnostics servers' threads
        self._pending: list[can.Message] = []
        self.diag_sinks: list[Callable[[can.Message], None]] = []  # hosted diagnostics (hil_ecu.rig.diag)
        self.id_sinks: dict[int, Callable[[can.Message], None]] = {}  # hosted services by CAN ID (XCP)
        self.service_frames = 0  # frames to and from id_sinks
        self.services: list[Service] = []
        self._started_services: list[Service] = []
        self._wall = clock.kind == "wall"
        self._scaled = self._wall and getattr(clock, "time_scale", 1.0) != 1.0
        self._unix0 = time.time()
        self._counted_ids = {spec.frame_id for spec in dbc.messages.values()}
        self._subscribers: dict[int, list[deque[can.Message]]] = {}
        for node in self.nodes:
            for frame_id in node.rx:
                self._subscribers.setdefault(frame_id, []).append(node.inbox)
        self._own = {spec.frame_id: [n.inbox for n in self.nodes if spec.frame_id in n.rx]
                     for n in self.nodes for spec in (e.spec for e in n.tx.values())}
        self._bus_send = frame_sender(bus)
        for node in self.nodes:
            node.send = self.send
        poll_ticks = 1 if self._wall else max(1, int(round(SIMULATED_POLL_EVERY_S / clock.tick_s)))
        self.scheduler.add(Task("bus.poll", self._poll, period_ticks=poll_ticks))
        tasks = {}
        for node in self.nodes:
            tasks.update(node.tasks())
        ordered = [tasks.pop(name) for name in slot_order if name in tasks]
        ordered += tasks.values()  # slots outside the known order run last, in node order
        fed = self._remote_fed_slots()
        for index, task in enumerate(ordered):
            if self._wall and index and task.name in fed:  # a peer's frame of this tick reaches the slot
                self.scheduler.add(Task("bus.poll", self._poll))
            self.scheduler.add(task)
        self.scheduler.add(Task("rig.record", self.flush_record,
                                period_ticks=max(1, int(round(RECORD_EVERY_S / clock.tick_s)))))
        if isinstance(clock, WallClock) and clock.real_time:
            clock.wait_with(self._wait_receiving)

    def _remote_fed_slots(self) -> set[str]:
        """Slots of nodes that read a message no local node sends: only they wait on a peer process."""
        local = {spec.frame_id for n in self.nodes for spec in (e.spec for e in n.tx.values())}
        return {name for n in self.nodes if set(n.rx) - local for name, _fn in n.slots()}

    # -- traffic ---------------------------------------------------------------------------------
    def _wall_stamp(self) -> float:
        """A wall-clock frame's timestamp: UNIX time, or the scaled simulated time when K != 1."""
        return self._unix0 + self.clock.now() if self._scaled else time.time()

    def send(self, msg: can.Message) -> None:
        """A local node's frame (rig thread): on the bus, to the local subscribers, into the record."""
        if self._wall:
            msg.timestamp = self._wall_stamp()
        try:
            self._bus_send(msg)
        except can.CanError:
            self.bus_errors += 1
            return
        own = self._own.get(msg.arbitration_id)
        if own:
            for inbox in own:
                inbox.append(msg)
        self._pending.append(msg)

    def send_external(self, msg: can.Message) -> None:
        """A frame of a hosted service (diagnostics answer), from its thread: on the bus and into the log."""
        msg.timestamp = self.clock.now() if not self._wall else self._wall_stamp()
        msg.is_rx = False
        try:
            self.bus.send(msg)
        except can.CanError:
            self.bus_errors += 1
            return
        with self._lock:
            self.diag_frames += 1
            self._pending.append(msg)

    def receive(self, msg: can.Message) -> None:
        """A frame from the bus (another process, a tester, real hardware), in the rig thread.

        It is stamped with the rig's time base: simulated time on the simulated clock, scaled time on a scaled
        wall clock, so one log never mixes two time axes (python-can's writers floor later stamps at the first).
        """
        if not self._wall:
            msg.timestamp = self.clock.now()
        elif self._scaled:
            msg.timestamp = self._unix0 + self.clock.now()
        subscribers = self._subscribers.get(msg.arbitration_id)
        if subscribers is None and msg.arbitration_id not in self.dbc.by_id:
            sink = self.id_sinks.get(msg.arbitration_id)
            if sink is not None:
                self.service_frames += 1
                sink(msg)
            elif self.diag_sinks and not msg.is_extended_id and is_diagnostic_id(msg.arbitration_id):
                self.diag_frames += 1
                for sink in self.diag_sinks:
                    sink(msg)
            else:
                self.unknown_ids += 1
        for inbox in subscribers or ():
            inbox.append(msg)
        for listener in self.extra_listeners:
            listener.on_message_received(msg)
        self._pending.append(msg)

    def _poll(self, now_s: float) -> None:
        recv, receive = self.bus.recv, self.receive
        while True:
            try:
                msg = recv(0.0)
            except can.CanError:
                self.bus_errors += 1
                return
            if msg is None:
                return
            receive(msg)

    def _wait_receiving(self, seconds: float) -> None:
        """The wall clock's sleep: wait in ``bus.recv`` and dispatch whatever arrives meanwhile."""
        timer = time.perf_counter
        deadline = timer() + seconds
        recv, receive = self.bus.recv, self.receive
        while True:
            remaining = deadline - timer()
            if remaining <= 0:
                return
            try:
                msg = recv(remaining)
            except can.CanError:
                self.bus_errors += 1
                time.sleep(max(deadline - timer(), 0.0))
                return
            if msg is not None:
                receive(msg)

    # -- record ----------------------------------------------------------------------------------
    def flush_record(self, now_s: float = 0.0) -> None:
        """Count the frames recorded since the last call and write them to the log, in order."""
        with self._lock:
            batch, self._pending = self._pending, []
        if not batch:
            return
        self.frames_total += len(batch)
        counts = self.frames_by_id
        counts.update(map(_ARBITRATION_ID, batch))
        if len(counts) > MAX_COUNTED_IDS:
            self._fold_ids()
        if self.writer is not None and self.writer_error is None:
            try:
                write_batch(self.writer, batch)
            except BaseException as exc:
                self.writer_error = exc
                raise

    def _fold_ids(self) -> None:
        """Keep the DBC's IDs and the busiest others; sum the rest into ``frames_other_ids``."""
        counts = self.frames_by_id
        keep = set(self._counted_ids)
        keep.update(k for k, _n in counts.most_common(MAX_COUNTED_IDS // 2))
        for key in [k for k in counts if k not in keep]:
            self.frames_other_ids += counts.pop(key)

    # -- running ---------------------------------------------------------------------------------
    def start(self) -> None:
        self.start_services()
        self.start_clock()

    def start_services(self) -> None:
        for service in self.services:
            if service not in self._started_services:
                service.start()
                self._started_services.append(service)

    def start_clock(self) -> None:
        """Tick 0 of the wall clock is now (or at its ``start_at``); the simulated clock needs no start."""
        if isinstance(self.clock, WallClock) and not self.clock.started:
            self.clock.start()
            self._unix0 = self.clock.start_at_unix or time.time()

    def run(self, n_ticks: int | None = None) -> int:
        self.start()
        return self.scheduler.run(n_ticks)

    def stop(self) -> None:
        self.scheduler.stop()

    def close(self) -> None:
        """Stop the services, write what is still recorded, close the log, shut the bus down; safe to call twice.

        A log that cannot be written raises its one-line ``OutputError`` here, after the bus is shut down.
        """
        error: BaseException | None = None
        try:
            while self._started_services:
                self._started_services.pop().stop()
            if self.writer_error is None:
                self.flush_record()
        except BaseException as exc:  # noqa: BLE001 - re-raised below, after the clean-up
            error = exc
        finally:
            writer, self.writer = self.writer, None
            if writer is not None:
                try:
                    writer.stop()
                except BaseException as exc:  # noqa: BLE001
                    error = error or _as_output_error(exc, writer)
            self.bus.shutdown()
        if error is not None and error is not self.writer_error:
            raise error

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _as_output_error(exc: BaseException, writer: Any) -> BaseException:
    if isinstance(exc, OSError):
        from hil_ecu.outputs import describe_os_error

        return describe_os_error(exc, getattr(getattr(writer, "file", None), "name", "the log"))
    return exc
