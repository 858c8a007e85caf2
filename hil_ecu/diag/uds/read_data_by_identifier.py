"""0x22 ReadDataByIdentifier, several DIDs per request.

Request ``22 <DID>{1..n}``; response ``62 (<DID> <data>)…`` in request order. As ISO 14229-1
§10.2 says, unsupported DIDs in a multi-DID request are skipped; NRC 0x31 only if none is
supported. A measuring value the source cannot deliver right now gives NRC 0x22.
"""

from __future__ import annotations

from collections.abc import Mapping

from hil_ecu.diag.measuring import encode_from_snapshot
from hil_ecu.diag.uds.core import NegativeResponse, Nrc, ServerState, Service

ACTIVE_SESSION_DID = 0xF186
MAX_RESPONSE_LENGTH = 4095


def read_did(state: ServerState, did: int, values: Mapping[str, float]) -> bytes | None:
    """The DID's payload, ``None`` if this ECU does not have it."""
    if did == ACTIVE_SESSION_DID:
        return bytes([state.session])
    if did in state.data:
        return state.data[did]
    entry = state.measuring.get(did)
    if entry is None:
        return None
    try:
        return encode_from_snapshot(entry, values)
    except ValueError:
        raise NegativeResponse(Nrc.CONDITIONS_NOT_CORRECT) from None


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    body = request[1:]
    if not body or len(body) % 2:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    dids = [int.from_bytes(body[i : i + 2], "big") for i in range(0, len(body), 2)]
    if len(dids) > state.config.max_dids_per_read:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    values = state.snapshot(now)
    out = bytearray([0x62])
    for did in dids:
        data = read_did(state, did, values)
        if data is not None:
            out += did.to_bytes(2, "big") + data
    if len(out) == 1:
        raise NegativeResponse(Nrc.REQUEST_OUT_OF_RANGE)
    if len(out) > MAX_RESPONSE_LENGTH:
        raise NegativeResponse(Nrc.RESPONSE_TOO_LONG)
    return bytes(out)


SERVICE = Service(
    sid=0x22,
    name="ReadDataByIdentifier",
    handle=handle,
    nrcs=frozenset(
        {Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT, Nrc.RESPONSE_TOO_LONG, Nrc.CONDITIONS_NOT_CORRECT, Nrc.REQUEST_OUT_OF_RANGE}
    ),
)
