"""0x2E WriteDataByIdentifier: extended/programming session only (NRC 0x7F in default) and
only after SecurityAccess (NRC 0x33). Writable DIDs and their lengths: ``identification.IDENT_DIDS``.
"""

from __future__ import annotations

from hil_ecu.diag.identification import IDENT_DIDS
from hil_ecu.diag.uds.core import NON_DEFAULT, NegativeResponse, Nrc, ServerState, Service


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    if len(request) < 4:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    did = int.from_bytes(request[1:3], "big")
    entry = IDENT_DIDS.get(did)
    if entry is None or not entry.writable or did not in state.data:
        raise NegativeResponse(Nrc.REQUEST_OUT_OF_RANGE)
    if state.security.unlocked_level is None:
        raise NegativeResponse(Nrc.SECURITY_ACCESS_DENIED)
    value = request[3:]
    if len(value) != entry.length:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    if entry.ascii and not all(0x20 <= b < 0x7F for b in value):
        raise NegativeResponse(Nrc.REQUEST_OUT_OF_RANGE)
    state.data[did] = bytes(value)
    return b"\x6e" + request[1:3]


SERVICE = Service(
    sid=0x2E,
    name="WriteDataByIdentifier",
    handle=handle,
    nrcs=frozenset(
        {
            Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT,
            Nrc.CONDITIONS_NOT_CORRECT,
            Nrc.REQUEST_OUT_OF_RANGE,
            Nrc.SECURITY_ACCESS_DENIED,
            Nrc.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION,
        }
    ),
    sessions=NON_DEFAULT,
)
