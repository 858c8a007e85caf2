"""The four diagnosable ECUs of the rig: address, identity, OBD PIDs and routines of each."""

from __future__ import annotations

from dataclasses import dataclass

from hil_ecu.diag import addresses
from hil_ecu.diag.addresses import EcuAddress
from hil_ecu.diag.identification import EcuIdentity
from hil_ecu.diag.obd import ECU_PIDS
from hil_ecu.diag.uds.routine_control import ROUTINES


@dataclass(frozen=True)
class EcuProfile:
    address: EcuAddress
    identity: EcuIdentity
    obd_pids: frozenset[int]
    routines: frozenset[int]

    @property
    def name(self) -> str:
        return self.address.name


def _profile(address: EcuAddress, identity: EcuIdentity) -> EcuProfile:
    return EcuProfile(
        address=address,
        identity=identity,
        obd_pids=ECU_PIDS.get(address.name, frozenset()) if address.obd else frozenset(),
        routines=frozenset(rid for rid, r in ROUTINES.items() if r.ecu == address.name),
    )


PROFILES: dict[str, EcuProfile] = {
    p.name: p
    for p in (
        _profile(addresses.ECM, EcuIdentity("HIL906259A", "0101", "HILECM00000001", "ICE GENSET", "HILECM0101CALA", "ECM-EngineControl")),
        _profile(addresses.EMS, EcuIdentity("HIL907530B", "0102", "HILEMS00000001", "HYBRID EMS", "HILEMS0102CALA", "HCU-HybridControl")),
        _profile(addresses.BMS, EcuIdentity("HIL915105C", "0103", "HILBMS00000001", "HV BMS", "HILBMS0103CALA", "BMS-HVBattery")),
        _profile(addresses.TEM, EcuIdentity("HIL907991D", "0104", "HILTEM00000001", "TEM INV", "HILTEM0104CALA", "TEM-TractionMotor")),
    )
}


def profile(name: str) -> EcuProfile:
    return PROFILES[addresses.by_name(name).name]
