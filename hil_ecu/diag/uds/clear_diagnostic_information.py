"""0x14 ClearDiagnosticInformation: ``14 <group 3 bytes>`` → ``54``.

Groups: 0xFFFFFF (all DTCs) and 0xFFFF33 (emissions-related); the source clears its whole memory.
"""

from __future__ import annotations

from hil_ecu.diag.uds.core import NegativeResponse, Nrc, ServerState, Service

GROUP_ALL = 0xFFFFFF
GROUP_EMISSIONS = 0xFFFF33


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    if len(request) != 4:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    group = int.from_bytes(request[1:4], "big")
    if group not in (GROUP_ALL, GROUP_EMISSIONS):
        raise NegativeResponse(Nrc.REQUEST_OUT_OF_RANGE)
    state.source.clear_dtcs()
    return b"\x54"


SERVICE = Service(
    sid=0x14,
    name="ClearDiagnosticInformation",
    handle=handle,
    nrcs=frozenset({Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT, Nrc.CONDITIONS_NOT_CORRECT, Nrc.REQUEST_OUT_OF_RANGE}),
)
