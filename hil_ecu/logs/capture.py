"""VCDS-style capture: poll measuring blocks over UDS and write the ADVMB CSV row by row.

Each block is one multi-DID ReadDataByIdentifier (``hil_ecu.diag.client.poll_block``); its fields get
the time the answer arrived, as VCDS stamps each field. A block that does not answer leaves its cells
empty for that row rather than repeating old values. SIGINT/SIGTERM stop after the current row.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
import time
from collections.abc import Sequence

import can

from hil_ecu.bus.factory import bus_from_args
from hil_ecu.errors import HilEcuError
from hil_ecu.logs.vcds import SLOTS, SlotSpec, VcdsWriter


def slots_for(blocks: Sequence[str]) -> list[tuple[str, str, SlotSpec]]:
    """(block, value name, slot) for every value of the blocks, in order; at most 12 as in VCDS."""
    from hil_ecu.diag import measuring

    slots = []
    for name in blocks:
        blk = measuring.block(name)
        for k, value_name in enumerate(blk.values):
            value = measuring.VALUES[value_name]
            slots.append((name, value_name, SlotSpec(blk.group, k, value.description, value.unit)))
    if len(slots) > SLOTS:
        raise HilEcuError(f"blocks {','.join(blocks)} hold {len(slots)} values; a VCDS log holds {SLOTS}")
    return slots


def capture(
    args: argparse.Namespace,
    *,
    blocks: Sequence[str],
    rate_hz: float,
    out: str,
    duration_s: float | None = None,
    bus: can.BusABC | None = None,
    stop: threading.Event | None = None,
    max_rows: int | None = None,
) -> int:
    """Poll ``blocks`` at ``rate_hz`` into ``out``; returns the number of rows written."""
    from hil_ecu.diag import measuring
    from hil_ecu.diag.client import open_client, poll_block
    from hil_ecu.diag.errors import DiagError

    if rate_hz <= 0:
        raise HilEcuError(f"--rate-hz must be positive, got {rate_hz}")
    blocks = [b.strip() for b in blocks if b.strip()]
    slots = slots_for(blocks)
    stop = stop or threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    own_bus = bus is None
    bus = bus if bus is not None else bus_from_args(args)
    notifier = can.Notifier(bus, [], timeout=0.05)
    try:
        with contextlib.ExitStack() as stack:
            ecus = {measuring.block(b).ecu for b in blocks}
            clients = {e: stack.enter_context(open_client(bus, e, notifier=notifier)) for e in sorted(ecus)}
            writer = stack.enter_context(VcdsWriter(out, [s for _, _, s in slots]))
            start = time.monotonic()
            period = 1.0 / rate_hz
            while not stop.is_set():
                row_start = time.monotonic()
                if duration_s is not None and row_start - start >= duration_s:
                    break
                samples: list[tuple[float | None, float | None]] = []
                for name in blocks:
                    try:
                        values = poll_block(clients[measuring.block(name).ecu], name)
                        stamp: float | None = time.monotonic() - start
                    except DiagError:
                        values, stamp = {}, None
                    samples += [(stamp, values[v][0]) if v in values else (None, None)
                                for b, v, _ in slots if b == name]
                writer.write_row(samples)
                if max_rows is not None and writer.rows >= max_rows:
                    break
                stop.wait(max(0.0, period - (time.monotonic() - row_start)))
            return writer.rows
    finally:
        notifier.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if own_bus:
            bus.shutdown()
