"""Raw bus capture through python-can's writers on a ``can.Notifier``.

SIGINT/SIGTERM end the capture like ``--duration``/``--count`` do: the notifier is stopped first so no
frame arrives after the count is taken, then the writer is flushed and closed.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from pathlib import Path

import can

from hil_ecu.bus.factory import bus_from_args
from hil_ecu.errors import HilEcuError
from hil_ecu.logs.formats import writer_for


class _Counter(can.Listener):
    """Counts frames handed to the writer and signals when ``limit`` is reached."""

    def __init__(self, writer: can.Listener, limit: int | None, done: threading.Event) -> None:
        self.writer, self.limit, self.done = writer, limit, done
        self.count = 0
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            if self.done.is_set() and self.limit is not None and self.count >= self.limit:
                return
            self.writer.on_message_received(msg)
            self.count += 1
            if self.limit is not None and self.count >= self.limit:
                self.done.set()

    def on_error(self, exc: Exception) -> None:
        self.error = exc
        self.done.set()


def record(
    args: argparse.Namespace,
    *,
    out: str,
    duration_s: float | None = None,
    max_frames: int | None = None,
    bus: can.BusABC | None = None,
    ready: threading.Event | None = None,
) -> int:
    """Write every frame seen on the bus to ``out``; returns the number written."""
    writer_cls = writer_for(out)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    own_bus = bus is None
    bus = bus if bus is not None else bus_from_args(args)
    done = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: done.set())
    try:
        writer = writer_cls(out)
        counter = _Counter(writer, max_frames, done)
        notifier = can.Notifier(bus, [counter], timeout=0.05)
        if ready is not None:
            ready.set()
        try:
            deadline = None if duration_s is None else time.monotonic() + duration_s
            while not done.is_set():
                wait = 0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic()))
                if deadline is not None and wait == 0.0:
                    break
                done.wait(wait)
        finally:
            notifier.stop()
            writer.stop()
        if getattr(counter, "error", None) is not None:
            raise HilEcuError(f"bus error while recording to {out}: {counter.error}")
        return counter.count
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if own_bus:
            bus.shutdown()
