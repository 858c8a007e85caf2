"""0x19 ReadDTCInformation from the source's fault memory.

Sub-functions: 0x01 reportNumberOfDTCByStatusMask (``59 01 <availability> 01 <count 2 bytes>``,
format 0x01 = ISO 14229-1), 0x02 reportDTCByStatusMask and 0x0A reportSupportedDTC
(``59 <sub> <availability> (<DTC 3 bytes> <status>)…``). A DTC matches when
``status & mask & availability`` is non-zero.
"""

from __future__ import annotations

from hil_ecu.diag.uds.core import ALL_SESSIONS, NegativeResponse, Nrc, ServerState, Service

STATUS_AVAILABILITY_MASK = 0xFF
DTC_FORMAT_ISO14229 = 0x01
NUMBER_BY_STATUS_MASK, BY_STATUS_MASK, SUPPORTED_DTC = 0x01, 0x02, 0x0A


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    sub = request[1] & 0x7F
    dtcs = state.dtcs()
    if sub == SUPPORTED_DTC:
        if len(request) != 2:
            raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
        selected = dtcs
    else:
        if len(request) != 3:
            raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
        mask = request[2] & STATUS_AVAILABILITY_MASK
        selected = [d for d in dtcs if d.status & mask]
    if sub == NUMBER_BY_STATUS_MASK:
        return bytes([0x59, sub, STATUS_AVAILABILITY_MASK, DTC_FORMAT_ISO14229]) + min(len(selected), 0xFFFF).to_bytes(2, "big")
    out = bytearray([0x59, sub, STATUS_AVAILABILITY_MASK])
    for d in selected[:1000]:
        out += d.number.to_bytes(3, "big") + bytes([d.status & STATUS_AVAILABILITY_MASK])
    return bytes(out)


SERVICE = Service(
    sid=0x19,
    name="ReadDTCInformation",
    handle=handle,
    nrcs=frozenset({Nrc.SUB_FUNCTION_NOT_SUPPORTED, Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT, Nrc.REQUEST_OUT_OF_RANGE}),
    subfunctions={sub: ALL_SESSIONS for sub in (NUMBER_BY_STATUS_MASK, BY_STATUS_MASK, SUPPORTED_DTC)},
)
