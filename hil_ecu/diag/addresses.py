"""Where every ECU of the rig answers: one table, 11-bit and 29-bit.

11-bit pairs follow ISO 15765-4 (request 0x7E0+n, response 0x7E8+n; 0x7E1/0x7E9 left free for a
transmission, as python-OBD maps 0x7E9 to ``ECU.TRANSMISSION``). 29-bit uses normal-fixed
addressing: physical 0x18DA<TA><SA>, functional 0x18DB33F1 (target 0x33 = all OBD ECUs), tester 0xF1.
Every ECU listens to the functional ID; those without OBD data stay silent to OBD requests, because
NRC 0x11 to a functional request is suppressed (ISO 14229-1 §7.5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Addressing = Literal["11bit", "29bit"]

FUNCTIONAL_ID_11BIT = 0x7DF
FUNCTIONAL_ID_29BIT = 0x18DB33F1
TESTER_ADDRESS_29BIT = 0xF1


@dataclass(frozen=True)
class EcuAddress:
    """One ECU's diagnostic identifiers."""

    name: str
    description: str
    request_id: int
    response_id: int
    address_29bit: int
    obd: bool

    def ids(self, addressing: Addressing = "11bit") -> tuple[int, int, int]:
        """``(request_id, response_id, functional_id)`` as CAN arbitration IDs."""
        if addressing == "29bit":
            return (
                0x18DA0000 | (self.address_29bit << 8) | TESTER_ADDRESS_29BIT,
                0x18DA0000 | (TESTER_ADDRESS_29BIT << 8) | self.address_29bit,
                FUNCTIONAL_ID_29BIT,
            )
        return self.request_id, self.response_id, FUNCTIONAL_ID_11BIT


ECM = EcuAddress("ecm", "engine control module (ICE of the genset)", 0x7E0, 0x7E8, 0x10, obd=True)
EMS = EcuAddress("ems", "hybrid controller / energy management", 0x7E2, 0x7EA, 0x12, obd=True)
BMS = EcuAddress("bms", "HV battery management system", 0x7E4, 0x7EC, 0x14, obd=False)
TEM = EcuAddress("tem", "traction electric motor inverter", 0x7E5, 0x7ED, 0x15, obd=False)

ADDRESSES: dict[str, EcuAddress] = {a.name: a for a in (ECM, EMS, BMS, TEM)}


def by_name(name: str) -> EcuAddress:
    from hil_ecu.errors import ConfigError

    try:
        return ADDRESSES[name.lower()]
    except KeyError:
        raise ConfigError(f"unknown ECU {name!r} (known: {', '.join(ADDRESSES)})") from None


def by_request_id(arbitration_id: int) -> EcuAddress | None:
    for entry in ADDRESSES.values():
        if arbitration_id in (entry.request_id, entry.ids("29bit")[0]):
            return entry
    return None


def is_diagnostic_id(arbitration_id: int, addressing: Addressing = "11bit") -> bool:
    """A tester request or ECU answer in one addressing: 11-bit 0x7DF/0x7E0-0x7EF, 29-bit 0x18DA/0x18DB."""
    if addressing == "11bit":
        return arbitration_id == FUNCTIONAL_ID_11BIT or 0x7E0 <= arbitration_id <= 0x7EF
    return arbitration_id >> 16 in (0x18DA, 0x18DB)


def isotp_address(entry: EcuAddress, addressing: Addressing = "11bit", *, server: bool = True):
    """The can-isotp ``Address`` of the server side (``server=True``) or of a tester talking to it."""
    import isotp

    if addressing == "29bit":
        mode = isotp.AddressingMode.NormalFixed_29bits
        if server:
            return isotp.Address(mode, source_address=entry.address_29bit, target_address=TESTER_ADDRESS_29BIT)
        return isotp.Address(mode, source_address=TESTER_ADDRESS_29BIT, target_address=entry.address_29bit)
    mode = isotp.AddressingMode.Normal_11bits
    if server:
        return isotp.Address(mode, rxid=entry.request_id, txid=entry.response_id)
    return isotp.Address(mode, rxid=entry.response_id, txid=entry.request_id)


def markdown_table() -> str:
    rows = ["| ECU | role | request | response | functional | 29-bit request → response | OBD |", "|---|---|---|---|---|---|---|"]
    for e in ADDRESSES.values():
        req, resp, _ = e.ids("29bit")
        rows.append(
            f"| {e.name.upper()} | {e.description} | 0x{e.request_id:03X} | 0x{e.response_id:03X} | 0x7DF / 0x18DB33F1 "
            f"| 0x{req:08X} → 0x{resp:08X} | {'yes' if e.obd else 'no'} |"
        )
    return "\n".join(rows)
