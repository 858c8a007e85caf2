"""ISO-TP (can-isotp) stacks for servers and testers on any python-can bus.

Parameter choices, for the virtual bus and for real 500 kbit/s adapters alike:

* ``stmin=0``, ``blocksize=0`` in the flow control *we* send: the peer may stream all consecutive
  frames; the peer's own BS/STmin are honoured when we send (``override_receiver_stmin=None``).
* ``tx_padding=0xAA``: every frame is 8 bytes, as OBD (ISO 15765-4) requires.
* ``blocking_send`` on the tester side, so udsoncan starts its P2 timer once the request is out;
  off on the server side, where the worker must not stall behind a long multi-frame answer.
* The stacks read through a ``can.Notifier`` (``NotifierBasedCanStack``), so several ECUs and the
  functional-address listener share one bus object without stealing each other's frames; their
  reads block on a queue, so ``read_timeout`` only bounds shutdown time, not latency.
"""

from __future__ import annotations

import logging
from typing import Any

import can
import isotp

from hil_ecu.diag.addresses import Addressing, EcuAddress, isotp_address

LOG = logging.getLogger(__name__)

COMMON_PARAMS: dict[str, Any] = {
    "stmin": 0,
    "blocksize": 0,
    "tx_padding": 0xAA,
    "tx_data_length": 8,
    "rx_flowcontrol_timeout": 1000,
    "rx_consecutive_frame_timeout": 1000,
    "max_frame_size": 4095,
    "wftmax": 0,
}
SERVER_PARAMS: dict[str, Any] = {**COMMON_PARAMS, "blocking_send": False}
TESTER_PARAMS: dict[str, Any] = {**COMMON_PARAMS, "blocking_send": True}
READ_TIMEOUT_S = 0.05


def make_stack(
    bus: can.BusABC,
    notifier: can.Notifier,
    entry: EcuAddress,
    addressing: Addressing = "11bit",
    *,
    server: bool,
    params: dict[str, Any] | None = None,
    error_handler: Any = None,
) -> isotp.NotifierBasedCanStack:
    merged = {**(SERVER_PARAMS if server else TESTER_PARAMS), **(params or {})}
    return isotp.NotifierBasedCanStack(
        bus,
        notifier,
        address=isotp_address(entry, addressing, server=server),
        params=merged,
        error_handler=error_handler,
        read_timeout=READ_TIMEOUT_S,
    )


def single_frame_payload(data: bytes | bytearray) -> bytes | None:
    """The payload of a classic-CAN ISO-TP single frame, ``None`` for any other frame type."""
    if not data:
        return None
    pci = data[0]
    length = pci & 0x0F
    if pci >> 4 != 0 or length == 0 or length > len(data) - 1:
        return None
    return bytes(data[1 : 1 + length])
