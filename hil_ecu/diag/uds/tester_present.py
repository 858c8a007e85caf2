"""0x3E TesterPresent: keeps a non-default session alive (restarts S3); ``3E 80`` is answered by silence."""

from __future__ import annotations

from hil_ecu.diag.uds.core import ALL_SESSIONS, NegativeResponse, Nrc, ServerState, Service


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    if len(request) != 2:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    return b"\x7e\x00"


SERVICE = Service(
    sid=0x3E,
    name="TesterPresent",
    handle=handle,
    nrcs=frozenset({Nrc.SUB_FUNCTION_NOT_SUPPORTED, Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT}),
    subfunctions={0x00: ALL_SESSIONS},
)
