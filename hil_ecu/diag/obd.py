"""OBD-II services (SAE J1979 / ISO 15031-5) answered by the OBD-capable ECUs.

PIDs are data: ``PIDS[pid] = (name, encoder)`` where the encoder turns a snapshot into the value
bytes (or ``None`` when a needed value is unavailable: that PID is then left out of the answer).
Supported-PID bitmaps are computed from the PIDs an ECU implements. As J1979 requires, an ECU
stays silent for a mode-01/09 request in which it supports none of the PIDs, and for a malformed
OBD request; an unknown mode gets NRC 0x11 (physical requests only, see ``logic``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from hil_ecu.diag.source import Dtc

Values = Mapping[str, float]
Encoder = Callable[[Values, Sequence[Dtc]], "bytes | None"]

MAX_PIDS_PER_REQUEST = 6
BITMAP_PIDS = (0x00, 0x20, 0x40, 0x60, 0x80, 0xA0, 0xC0, 0xE0)


def _get(values: Values, name: str) -> float | None:
    v = values.get(name)
    return None if v is None or math.isnan(v) else float(v)


def _scaled(name: str, nbytes: int, factor: float, offset: float = 0.0) -> Encoder:
    """``raw = (value + offset) * factor``, saturated to ``nbytes`` unsigned."""

    def encode(values: Values, _dtcs: Sequence[Dtc]) -> bytes | None:
        v = _get(values, name)
        if v is None:
            return None
        raw = round((v + offset) * factor)
        return min(max(raw, 0), (1 << (8 * nbytes)) - 1).to_bytes(nbytes, "big")

    return encode


def _percent(name: str) -> Encoder:
    return _scaled(name, 1, 255 / 100)


def _monitor_status(_values: Values, dtcs: Sequence[Dtc]) -> bytes:
    confirmed = [d for d in dtcs if d.status & Dtc.CONFIRMED]
    mil = any(d.status & Dtc.WARNING_INDICATOR for d in dtcs)
    # B: spark ignition, misfire/fuel/components monitors supported and complete; C, D: none.
    return bytes([(0x80 if mil else 0) | min(len(confirmed), 0x7F), 0x07, 0x00, 0x00])


def _actual_torque(values: Values, _dtcs: Sequence[Dtc]) -> bytes | None:
    torque, ref = _get(values, "engine_torque_nm"), _get(values, "engine_ref_torque_nm")
    if torque is None or not ref:
        return None
    return bytes([min(max(round(torque / ref * 100 + 125), 0), 255)])


def _const(*data: int) -> Encoder:
    return lambda _values, _dtcs: bytes(data)


#: Mode 01 PIDs: pid → (python-OBD-like name, encoder). Encodings as in protocols.md.
PIDS: dict[int, tuple[str, Encoder]] = {
    0x01: ("STATUS", _monitor_status),
    0x04: ("ENGINE_LOAD", _percent("engine_load_pct")),
    0x05: ("COOLANT_TEMP", _scaled("coolant_temp_c", 1, 1, 40)),
    0x0B: ("INTAKE_PRESSURE", _scaled("boost_pressure_kpa", 1, 1)),
    0x0C: ("RPM", _scaled("engine_speed_rpm", 2, 4)),
    0x0D: ("SPEED", _scaled("vehicle_speed_kmh", 1, 1)),
    0x11: ("THROTTLE_POS", _percent("throttle_pct")),
    0x1C: ("OBD_COMPLIANCE", _const(0x06)),  # 6 = EOBD
    0x1F: ("RUN_TIME", _scaled("engine_run_time_s", 2, 1)),
    0x2F: ("FUEL_LEVEL", _percent("fuel_level_pct")),
    0x33: ("BAROMETRIC_PRESSURE", _scaled("ambient_pressure_kpa", 1, 1)),
    0x42: ("CONTROL_MODULE_VOLTAGE", _scaled("battery_voltage_v", 2, 1000)),
    0x46: ("AMBIANT_AIR_TEMP", _scaled("ambient_temp_c", 1, 1, 40)),
    0x49: ("ACCELERATOR_POS_D", _percent("accel_pedal_pct")),
    0x5B: ("HYBRID_BATTERY_REMAINING", _percent("hv_soc_pct")),
    0x5C: ("OIL_TEMP", _scaled("oil_temp_c", 1, 1, 40)),
    0x5E: ("FUEL_RATE", _scaled("fuel_rate_lph", 2, 20)),
    0x61: ("DRIVER_DEMAND_TORQUE", _scaled("driver_demand_torque_pct", 1, 1, 125)),
    0x62: ("ACTUAL_TORQUE", _actual_torque),
    0x63: ("REFERENCE_TORQUE", _scaled("engine_ref_torque_nm", 2, 1)),
}

#: Mode 09 info types with their data-item count byte.
INFOTYPES: dict[int, str] = {0x02: "VIN", 0x04: "CALIBRATION_ID", 0x0A: "ECU_NAME"}

#: Which PIDs each OBD-capable ECU implements.
ECU_PIDS: dict[str, frozenset[int]] = {
    "ecm": frozenset(PIDS),
    "ems": frozenset({0x5B}),
}


def bitmap(supported: Iterable[int], base: int) -> bytes:
    """The 4-byte supported-PID bitmap for PIDs ``base+1 … base+0x20``."""
    supported = set(supported)
    word = 0
    for i in range(32):
        pid = base + 1 + i
        if pid in supported or (i == 31 and any(p > pid for p in supported)):
            word |= 1 << (31 - i)
    return word.to_bytes(4, "big")


def bitmap_supported(supported: Iterable[int], base: int) -> bool:
    supported = set(supported)
    return base == 0 or any(p > base for p in supported)


@dataclass
class ObdContext:
    """What the OBD handlers read: the ECU's PID set, identity strings and fault memory."""

    pids: frozenset[int]
    vin: str
    calibration_id: str
    ecu_name: str


def mode01(ctx: ObdContext, request: bytes, values: Values, dtcs: Sequence[Dtc]) -> bytes | None:
    """Current data, up to six PIDs per request; bitmap PIDs answered like data PIDs."""
    pids = request[1:]
    if not 1 <= len(pids) <= MAX_PIDS_PER_REQUEST:
        return None
    out = bytearray([0x41])
    for pid in pids:
        if pid in BITMAP_PIDS:
            if bitmap_supported(ctx.pids, pid):
                out += bytes([pid]) + bitmap(ctx.pids, pid)
        elif pid in ctx.pids:
            data = PIDS[pid][1](values, dtcs)
            if data is not None:
                out += bytes([pid]) + data
    return bytes(out) if len(out) > 1 else None


def _dtc_list(sid: int, codes: Sequence[Dtc]) -> bytes:
    codes = codes[:126]
    out = bytearray([sid, len(codes)])
    for d in codes:
        out += int(d.obd_code or 0).to_bytes(2, "big")
    return bytes(out)


def mode03(_ctx: ObdContext, request: bytes, _values: Values, dtcs: Sequence[Dtc]) -> bytes | None:
    """Confirmed (stored) DTCs: status bit confirmedDTC."""
    return _dtc_list(0x43, [d for d in dtcs if d.status & Dtc.CONFIRMED]) if len(request) == 1 else None


def mode07(_ctx: ObdContext, request: bytes, _values: Values, dtcs: Sequence[Dtc]) -> bytes | None:
    """Pending DTCs: status bit pendingDTC."""
    return _dtc_list(0x47, [d for d in dtcs if d.status & Dtc.PENDING]) if len(request) == 1 else None


def mode0a(_ctx: ObdContext, request: bytes, _values: Values, dtcs: Sequence[Dtc]) -> bytes | None:
    """Permanent DTCs: confirmed DTCs that request the MIL (warningIndicatorRequested)."""
    permanent = [d for d in dtcs if d.status & Dtc.CONFIRMED and d.status & Dtc.WARNING_INDICATOR]
    return _dtc_list(0x4A, permanent) if len(request) == 1 else None


def mode09(ctx: ObdContext, request: bytes, _values: Values, _dtcs: Sequence[Dtc]) -> bytes | None:
    """Vehicle information: one info type per request (bitmaps may be combined, J1979 §8.9)."""
    if len(request) < 2:
        return None
    infos = request[1:]
    if all(i in BITMAP_PIDS for i in infos) and len(infos) <= MAX_PIDS_PER_REQUEST:
        out = bytearray([0x49])
        for i in infos:
            if bitmap_supported(INFOTYPES, i):
                out += bytes([i]) + bitmap(INFOTYPES, i)
        return bytes(out) if len(out) > 1 else None
    if len(infos) != 1 or infos[0] not in INFOTYPES:
        return None
    info = infos[0]
    text = {0x02: (ctx.vin, 17), 0x04: (ctx.calibration_id, 16), 0x0A: (ctx.ecu_name, 20)}[info]
    payload = text[0].encode("ascii")[: text[1]].ljust(text[1], b"\x00")
    return bytes([0x49, info, 0x01]) + payload


def mode04(_ctx: ObdContext, request: bytes, _values: Values, _dtcs: Sequence[Dtc]) -> bytes | None:
    """Clear DTCs; the caller clears the source when this returns a response."""
    return b"\x44" if len(request) == 1 else None


#: OBD mode → handler; modes not listed are "unknown" (NRC 0x11 to physical requests).
MODES: dict[int, Callable[[ObdContext, bytes, Values, Sequence[Dtc]], bytes | None]] = {
    0x01: mode01,
    0x03: mode03,
    0x04: mode04,
    0x07: mode07,
    0x09: mode09,
    0x0A: mode0a,
}


def markdown_table() -> str:
    rows = ["| PID | name | ECU |", "|---|---|---|"]
    for pid, (name, _enc) in PIDS.items():
        owners = ", ".join(e.upper() for e, pids in ECU_PIDS.items() if pid in pids)
        rows.append(f"| 0x{pid:02X} | {name} | {owners} |")
    return "\n".join(rows)


#: Mode 01 decoders for testers: pid → (value bytes, decode(bytes) -> value, unit).
DECODERS: dict[int, tuple[int, Callable[[bytes], float], str]] = {
    0x04: (1, lambda b: b[0] * 100 / 255, "%"),
    0x05: (1, lambda b: b[0] - 40, "°C"),
    0x0B: (1, lambda b: b[0], "kPa"),
    0x0C: (2, lambda b: int.from_bytes(b[:2], "big") / 4, "rpm"),
    0x0D: (1, lambda b: b[0], "km/h"),
    0x11: (1, lambda b: b[0] * 100 / 255, "%"),
    0x1C: (1, lambda b: b[0], ""),
    0x1F: (2, lambda b: int.from_bytes(b[:2], "big"), "s"),
    0x2F: (1, lambda b: b[0] * 100 / 255, "%"),
    0x33: (1, lambda b: b[0], "kPa"),
    0x42: (2, lambda b: int.from_bytes(b[:2], "big") / 1000, "V"),
    0x46: (1, lambda b: b[0] - 40, "°C"),
    0x49: (1, lambda b: b[0] * 100 / 255, "%"),
    0x5B: (1, lambda b: b[0] * 100 / 255, "%"),
    0x5C: (1, lambda b: b[0] - 40, "°C"),
    0x5E: (2, lambda b: int.from_bytes(b[:2], "big") * 0.05, "L/h"),
    0x61: (1, lambda b: b[0] - 125, "%"),
    0x62: (1, lambda b: b[0] - 125, "%"),
    0x63: (2, lambda b: int.from_bytes(b[:2], "big"), "Nm"),
    0x01: (4, lambda b: b[0] & 0x7F, "DTCs"),
}


def parse_mode01(response: bytes, requested: Iterable[int]) -> dict[int, bytes]:
    """Split a ``41 …`` answer into PID → value bytes, using the requested PIDs' known lengths."""
    out: dict[int, bytes] = {}
    if not response or response[0] != 0x41:
        return out
    i = 1
    wanted = set(requested)
    while i < len(response):
        pid = response[i]
        size = 4 if pid in BITMAP_PIDS else DECODERS.get(pid, (0,))[0]
        if pid not in wanted or size == 0 or i + 1 + size > len(response):
            break
        out[pid] = bytes(response[i + 1 : i + 1 + size])
        i += 1 + size
    return out
