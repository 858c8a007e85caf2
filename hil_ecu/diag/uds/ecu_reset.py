"""0x11 ECUReset: hard (0x01), key-off-on (0x02, non-default sessions only) and soft (0x03).

The emulated ECU "reboots" instantly: default session, security locked, routines stopped.
"""

from __future__ import annotations

from hil_ecu.diag.uds.core import ALL_SESSIONS, NON_DEFAULT, NegativeResponse, Nrc, ServerState, Service

HARD_RESET, KEY_OFF_ON_RESET, SOFT_RESET = 0x01, 0x02, 0x03


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    if len(request) != 2:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    state.reset()
    state.boot_at = now
    return bytes([0x51, request[1] & 0x7F])


SERVICE = Service(
    sid=0x11,
    name="ECUReset",
    handle=handle,
    nrcs=frozenset(
        {
            Nrc.SUB_FUNCTION_NOT_SUPPORTED,
            Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT,
            Nrc.CONDITIONS_NOT_CORRECT,
            Nrc.SUB_FUNCTION_NOT_SUPPORTED_IN_ACTIVE_SESSION,
        }
    ),
    subfunctions={HARD_RESET: ALL_SESSIONS, KEY_OFF_ON_RESET: NON_DEFAULT, SOFT_RESET: ALL_SESSIONS},
)
