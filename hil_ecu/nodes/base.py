"""Node framework: periodic transmission from the DBC's cycle times, E2E-checked reception, timeouts.

A node never touches a bus itself: the rig gives it a ``send`` callable and appends received frames to
its ``inbox``; the node drains the inbox at the start of each of its scheduler slots. That keeps one
code path for the simulated clock (frames delivered synchronously within a tick) and the wall clock
(frames appended by a python-can ``Notifier`` thread; ``deque.append`` is thread-safe).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import ClassVar

import can

from hil_ecu.bus.clock import ticks
from hil_ecu.bus.dbc import MessageSpec, RigDbc
from hil_ecu.bus.e2e import E2EReceiver, E2EStatus, e2e_crc, memo_key, note_verified
from hil_ecu.bus.scheduler import Task
from hil_ecu.nodes.faults import FTB_COUNTER, FTB_CRC, FTB_MISSING, FaultSpec
from hil_ecu.nodes.history import History

_USABLE, _SYNC = E2EStatus.USABLE, E2EStatus.SYNC
#: E2E statuses whose frame is dropped as an error: the node counters it adds to and its DTC failure type
_REJECTED = {
    E2EStatus.WRONG_CRC: (("e2e_errors",), FTB_CRC),
    E2EStatus.REPEATED: (("stale_frames",), FTB_COUNTER),
    E2EStatus.WRONG_SEQUENCE: (("e2e_errors", "wrong_sequence"), FTB_COUNTER),
}
TIMEOUT_CYCLES = 3  # a message missing for 3 cycle times is a fault
RECOVERY_FRAMES = 2  # consecutive valid fresh frames that end a timeout
MAX_PHASES = 10_000  # a slot's transmission plan repeats after the LCM of its periods (ticks), when that is small


@dataclass(slots=True)
class TxEntry:
    """One periodic message: its physical values, alive counter and the last encoding of the values."""

    spec: MessageSpec
    period_ticks: int
    values: dict[str, float] = field(default_factory=dict)
    counter: int = 0
    last_payload: bytes | None = None
    frozen_payload: bytes | None = None
    base: int | None = None  # values encoded with counter 0; re-encoded only after ``set``
    # the layout, from the spec (``__post_init__``)
    counter_shift: int = field(init=False)
    counter_mask: int = field(init=False)
    crc_byte: int = field(init=False)  # -1: not protected
    crc_key: int = field(init=False)
    crc_shift: int = field(init=False)
    base_crc: int = field(init=False)  # the CRC of ``base``
    crc_delta: list[int] = field(init=False)  # each counter's share of the CRC

    def __post_init__(self) -> None:
        spec = self.spec
        if spec.counter_signal:
            start, length, _signed = spec.codec.layout[spec.counter_signal]
            self.counter_shift, self.counter_mask = start, (1 << length) - 1
        else:
            self.counter_shift, self.counter_mask = 0, 0
        self.crc_byte = spec.crc_byte if spec.crc_signal else -1
        self.crc_key = memo_key(spec.frame_id, self.crc_byte)
        self.crc_shift = 8 * max(self.crc_byte, 0)
        self.base_crc = 0
        # The CRC is affine in the payload bits it covers: crc(a ^ b) = crc(a) ^ crc(b) ^ crc(0) for payloads of
        # one length. The counter's bits and the values' bits are disjoint (the values are encoded with counter 0),
        # so crc(values | counter) = crc(values) ^ crc_delta[counter]: one CRC per change of the values, not one
        # per frame (a frame at 10 ms repeats its values ten times between plant steps).
        self.crc_delta = [0] * (self.counter_mask + 1)
        if self.crc_byte >= 0:  # the counter lies outside the CRC byte (bus.dbc checks)
            zero = self._crc(0)
            self.crc_delta = [self._crc(c << self.counter_shift) ^ zero for c in range(self.counter_mask + 1)]

    def _crc(self, payload: int) -> int:
        spec = self.spec
        return e2e_crc(spec.frame_id, payload.to_bytes(spec.length, "little"), self.crc_byte)

    def set(self, values: dict[str, float]) -> None:
        self.values.update(values)
        self.base = None

    def next_payload(self) -> bytearray:
        """The frame's data with the next alive counter and its CRC (no fault active)."""
        spec, base = self.spec, self.base
        if base is None:
            if spec.counter_signal:
                self.values[spec.counter_signal] = 0
            base = self.base = int.from_bytes(spec.codec.encode(self.values), "little")
            if self.crc_byte >= 0:
                base &= ~(0xFF << self.crc_shift)  # the CRC signal's own value is no part of the values
                self.base, self.base_crc = base, self._crc(base)
        counter = self.counter
        if self.counter_mask:
            base |= counter << self.counter_shift
            self.counter = (counter + 1) & self.counter_mask
        if self.crc_byte < 0:
            return bytearray(base.to_bytes(spec.length, "little"))
        data = (base | (self.base_crc ^ self.crc_delta[counter]) << self.crc_shift).to_bytes(spec.length, "little")
        note_verified(self.crc_key, data)
        return bytearray(data)


@dataclass
class MonitorEvent:
    time_s: float
    message: str
    sender: str
    kind: str  # "timeout" or "recovered"
    ftb: int


class RxEntry:
    """One subscribed message: E2E state, timeout monitor and the latest valid payload."""

    __slots__ = ("spec", "e2e", "timeout_s", "last_valid_s", "timed_out", "good_run", "last_problem", "payload",
                 "_decoded_for", "_decoded", "_consumed", "counter_byte", "counter_shift", "counter_mask", "monitored", "received",
                 "e2e_errors", "length")

    def __init__(self, spec: MessageSpec, monitored: bool, start_s: float) -> None:
        self.spec = spec
        self.e2e = E2EReceiver(spec.frame_id, spec.crc_byte) if spec.protected else None
        self.monitored = monitored and spec.cycle_time_s is not None
        self.timeout_s = TIMEOUT_CYCLES * (spec.cycle_time_s or 0.0)
        self.last_valid_s = start_s
        self.timed_out = False
        self.good_run = 0
        self.last_problem = FTB_MISSING
        self.payload: bytes | None = None
        self._decoded_for: bytes | None = None
        self._decoded: dict[str, float] | None = None
        self._consumed: bytes | None = None  # the payload ``fresh`` last handed out
        self.received = 0
        self.e2e_errors = 0  # frames of this message that failed the E2E check (bad CRC or repeated counter)
        self.length = spec.length
        # the alive counter as (byte, shift within it, mask): within one byte, as bus.dbc checks
        self.counter_byte, self.counter_shift, self.counter_mask = -1, 0, 0
        if spec.counter_signal:
            start, length, _signed = spec.codec.layout[spec.counter_signal]
            self.counter_byte, self.counter_shift, self.counter_mask = start // 8, start % 8, (1 << length) - 1

    def signals(self) -> dict[str, float] | None:
        """Decoded latest valid payload (decoded once per new payload)."""
        payload = self.payload
        if payload is None:
            return None
        if payload is not self._decoded_for:
            self._decoded = self.spec.codec.decode(payload)
            self._decoded_for = payload
        return self._decoded

    def fresh(self) -> dict[str, float] | None:
        """The latest valid frame's signals if it arrived since the last call, else ``None``: for a node that acts
        once per frame (debouncing counts frames, not ticks). Every frame is a new payload object, so a frame
        repeating its predecessor's bytes still counts."""
        payload = self.payload
        if payload is None or payload is self._consumed:
            return None
        self._consumed = payload
        return self.signals()


class Node:
    """Base of every emulated ECU. Subclasses declare slots (scheduler tasks) and fill ``tx`` values."""

    dbc_name: ClassVar[str] = ""
    #: which slot transmits which message; messages not listed go out in the node's last slot
    slot_messages: ClassVar[dict[str, tuple[str, ...]]] = {}

    def __init__(self, dbc: RigDbc, tick_s: float, plant_dt_s: float, faults: Iterable[FaultSpec] = ()) -> None:
        self.dbc = dbc
        self.tick_s = tick_s
        self.plant_dt_s = plant_dt_s
        self.plant_ticks = ticks(plant_dt_s, tick_s)
        self.faults = [f for f in faults if f.node == self.dbc_name]
        self.inbox: deque[can.Message] = deque()
        self.send: Callable[[can.Message], None] = lambda msg: None
        self.tx: dict[str, TxEntry] = {
            spec.name: TxEntry(spec, ticks(spec.cycle_time_s or tick_s, tick_s)) for spec in dbc.sent_by(self.dbc_name)
        }
        self.rx: dict[int, RxEntry] = {}
        self._rx_by_name: dict[str, RxEntry] = {}
        self.events: History[MonitorEvent] = History()
        #: e2e_errors: frames dropped for a wrong CRC or a wrong sequence; stale_frames: repeated counters;
        #: sync_frames: frames dropped while re-synchronising to a new counter sequence
        self.stats = {"frames_rx": 0, "frames_tx": 0, "e2e_errors": 0, "stale_frames": 0, "wrong_sequence": 0,
                      "sync_frames": 0, "bad_dlc": 0, "ignored_frames": 0, "timeouts": 0, "recoveries": 0}
        self.start_s = 0.0
        self.arm_on_first_frame = False
        self._fault_active: list[FaultSpec] = []
        #: no monitored message can time out before this time (the earliest deadline at the last scan; deadlines
        #: only move later as valid frames arrive, so ticks before it skip the scan); -inf forces a scan
        self._timeouts_due_s = -math.inf

    # -- configuration -------------------------------------------------------------------------
    def subscribe(self, name: str, monitored: bool = True) -> RxEntry:
        spec = self.dbc[name]
        entry = RxEntry(spec, monitored, self.start_s)
        self.rx[spec.frame_id] = entry
        self._rx_by_name[name] = entry
        self._timeouts_due_s = -math.inf
        return entry

    def slots(self) -> list[tuple[str, Callable[[float, int], None]]]:
        """(slot name, step function(now_s, tick)) in this node's order; the rig interleaves nodes' slots."""
        return [(f"{self.dbc_name.lower()}.main", self.step)]

    def step(self, now_s: float, tick: int) -> None:
        """Periodic work of the node's default slot (plant or control step)."""

    def tasks(self) -> dict[str, Task]:
        """Scheduler tasks by slot name: drain, check timeouts, the slot's step, then its due frames."""
        slots = self.slots()
        assigned = {m for names in self.slot_messages.values() for m in names}
        out: dict[str, Task] = {}
        for index, (slot_name, fn) in enumerate(slots):
            names = list(self.slot_messages.get(slot_name, ()))
            if index == len(slots) - 1:
                names += [n for n in self.tx if n not in assigned]
            entries = [self.tx[n] for n in names if n in self.tx]
            out[slot_name] = Task(slot_name, self._make_task(fn, entries, check_timeouts=index == 0))
        return out

    def _make_task(self, fn: Callable[[float, int], None], entries: list[TxEntry],
                   check_timeouts: bool) -> Callable[[float], None]:
        tick_s, inbox, transmit = self.tick_s, self.inbox, self._transmit
        cycle = 1
        for entry in entries:
            cycle = cycle * entry.period_ticks // math.gcd(cycle, entry.period_ticks)
        if cycle <= MAX_PHASES:  # the entries due at each phase of the plan's cycle, computed once
            due = [tuple(e for e in entries if phase % e.period_ticks == 0) for phase in range(cycle)]
        else:
            due, cycle = [], 0

        def run(now_s: float) -> None:
            tick = int(now_s / tick_s + 0.5)
            if inbox:
                self.drain(now_s)
            if check_timeouts and now_s > self._timeouts_due_s:
                self.check_timeouts(now_s)
            fn(now_s, tick)
            for entry in due[tick % cycle] if cycle else [e for e in entries if tick % e.period_ticks == 0]:
                transmit(entry, now_s)

        return run

    def is_plant_tick(self, tick: int) -> bool:
        return tick % self.plant_ticks == 0

    # -- reception -------------------------------------------------------------------------------
    def drain(self, now_s: float) -> None:
        inbox, rx, stats = self.inbox, self.rx, self.stats
        frames_rx = 0
        while inbox:
            msg = inbox.popleft()
            entry = rx.get(msg.arbitration_id)
            if entry is None:
                continue
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
                stats["ignored_frames"] += 1
                continue
            data = bytes(msg.data)
            if len(data) != entry.length:
                stats["bad_dlc"] += 1
                continue
            frames_rx += 1
            entry.received += 1
            e2e = entry.e2e
            if e2e is not None:
                status = e2e.check(data, (data[entry.counter_byte] >> entry.counter_shift) & entry.counter_mask
                                   if entry.counter_byte >= 0 else 0)
                if status not in _USABLE:
                    if status == _SYNC:  # in sequence with a re-synchronisation candidate: not trusted yet
                        stats["sync_frames"] += 1
                        continue
                    keys, entry.last_problem = _REJECTED[status]
                    for key in keys:
                        stats[key] += 1
                    entry.e2e_errors += 1
                    entry.good_run = 0
                    continue
            entry.payload = data
            entry.last_valid_s = now_s
            entry.good_run += 1
            if entry.timed_out and entry.good_run >= RECOVERY_FRAMES:
                entry.timed_out = False
                self._timeouts_due_s = -math.inf  # monitored again: its deadline joins the next scan
                stats["recoveries"] += 1
                self.events.append(MonitorEvent(now_s, entry.spec.name, entry.spec.sender, "recovered", 0))
                self.on_monitor_event(self.events[-1])
        stats["frames_rx"] += frames_rx

    def check_timeouts(self, now_s: float) -> None:
        """Time out monitored messages with no valid frame for ``TIMEOUT_CYCLES`` cycle times.

        The scan runs only from the earliest deadline it found last time (``now_s <= last_valid_s + timeout_s``
        cannot time out: the test below allows 1e-9 s more), which skips about two ticks in three on WLTC.
        """
        if now_s <= self._timeouts_due_s:
            return
        due = math.inf
        for entry in self.rx.values():
            if not entry.monitored or entry.timed_out:
                continue
            if self.arm_on_first_frame and not entry.received:
                due = -math.inf  # armed by its first frame, whenever that comes
                continue
            if now_s - entry.last_valid_s <= entry.timeout_s + 1e-9:
                due = min(due, entry.last_valid_s + entry.timeout_s)
            else:
                entry.timed_out = True
                entry.good_run = 0
                if entry.e2e is not None:
                    entry.e2e.no_data()
                self.stats["timeouts"] += 1
                ftb = entry.last_problem if entry.received else FTB_MISSING
                self.events.append(MonitorEvent(now_s, entry.spec.name, entry.spec.sender, "timeout", ftb))
                self.on_monitor_event(self.events[-1])
                entry.last_problem = FTB_MISSING
        self._timeouts_due_s = due

    def on_monitor_event(self, event: MonitorEvent) -> None:
        """Hook for nodes that react to a timeout or recovery (the EMS's safe state)."""

    def signals(self, name: str) -> dict[str, float] | None:
        return self._rx_by_name[name].signals()

    def rx_ok(self, name: str) -> bool:
        entry = self._rx_by_name[name]
        return entry.payload is not None and not entry.timed_out

    # -- transmission ----------------------------------------------------------------------------
    def active_faults(self, now_s: float) -> list[FaultSpec]:
        return [f for f in self.faults if f.active(now_s)] if self.faults else []

    def _transmit(self, entry: TxEntry, now_s: float) -> None:
        if self.faults:
            self._transmit_with_faults(entry, now_s)
            return
        self.stats["frames_tx"] += 1
        # can.Message's positional order: timestamp, arbitration_id, is_extended_id, is_remote_frame,
        # is_error_frame, channel, dlc, data, is_fd, is_rx (half the cost of keywords: 0.3 us of 0.7 a frame)
        self.send(can.Message(now_s, entry.spec.frame_id, False, False, False, None, None, entry.next_payload(),
                              False, False))

    def _transmit_with_faults(self, entry: TxEntry, now_s: float) -> None:
        kinds = {f.kind for f in self.active_faults(now_s)}
        if "silent" in kinds:
            return
        if "freeze" in kinds and entry.last_payload is not None:
            payload = entry.frozen_payload = entry.frozen_payload or entry.last_payload
        else:
            entry.frozen_payload = None
            data = entry.next_payload()
            if "crc" in kinds and entry.crc_byte >= 0:
                data[entry.crc_byte] ^= 0xFF
            payload = entry.last_payload = bytes(data)
        self.stats["frames_tx"] += 1
        self.send(can.Message(arbitration_id=entry.spec.frame_id, data=payload, is_extended_id=False, timestamp=now_s,
                              check=False, is_rx=False))

    # -- results ---------------------------------------------------------------------------------
    def result(self) -> dict[str, float]:
        """Physical results this node owns (merged into the run summary)."""
        return {}
