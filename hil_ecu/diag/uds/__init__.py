"""UDS (ISO 14229-1) services, one module each, dispatched through :data:`SERVICES`."""

from __future__ import annotations

from hil_ecu.diag.uds import (
    clear_diagnostic_information,
    ecu_reset,
    read_data_by_identifier,
    read_dtc_information,
    routine_control,
    security_access,
    session_control,
    tester_present,
    write_data_by_identifier,
)
from hil_ecu.diag.uds.core import Service

#: SID → service; a SID not listed gets NRC 0x11 (or silence if functionally addressed).
SERVICES: dict[int, Service] = {
    0x10: session_control.SERVICE,
    0x11: ecu_reset.SERVICE,
    0x14: clear_diagnostic_information.SERVICE,
    0x19: read_dtc_information.SERVICE,
    0x22: read_data_by_identifier.SERVICE,
    0x27: security_access.SERVICE,
    0x2E: write_data_by_identifier.SERVICE,
    0x31: routine_control.SERVICE,
    0x3E: tester_present.SERVICE,
}


def markdown_table() -> str:
    rows = ["| SID | service | sub-functions | sessions | NRCs |", "|---|---|---|---|---|"]
    for sid, s in SERVICES.items():
        subs = ", ".join(f"0x{k:02X}" for k in s.subfunctions) if s.subfunctions else "—"
        sessions = ", ".join(x.name.lower() for x in sorted(s.sessions))
        nrcs = ", ".join(f"0x{n:02X}" for n in sorted(s.nrcs))
        rows.append(f"| 0x{sid:02X} | {s.name} | {subs} | {sessions} | {nrcs} |")
    return "\n".join(rows)
