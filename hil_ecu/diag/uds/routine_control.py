"""0x31 RoutineControl: startRoutine (0x01), stopRoutine (0x02), requestRoutineResults (0x03).

Routines take time like on a real ECU: a start is acknowledged with NRC 0x78 (response pending)
and the positive ``71 01 <RID> 00`` follows after ``accept_s``; requestResults while the routine
runs is answered with 0x78 and the results once it ends, if that is within P2*, else at once with
status 0x01 (in progress). Results: ``71 03 <RID> <status> <data>`` with status 0x00 done,
0x01 running, 0x02 stopped by the tester.

| RID | ECU | routine | needs | results data |
|---|---|---|---|---|
| 0x0210 | ECM | DPF regeneration | extended session, SecurityAccess, ICE running, coolant ≥ 60 °C | coolant °C + 40 (1 byte) |
| 0x0220 | EMS | ICE test run | extended session, vehicle standing (< 1 km/h) | engine speed rpm (2 bytes), coolant °C + 40 |
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from hil_ecu.diag.uds.core import (
    ALL_SESSIONS,
    NON_DEFAULT,
    NegativeResponse,
    Nrc,
    Pending,
    RoutineRun,
    ServerState,
    Service,
    Session,
)

START, STOP, RESULTS = 0x01, 0x02, 0x03
STATUS_DONE, STATUS_RUNNING, STATUS_STOPPED = 0x00, 0x01, 0x02
#: margin kept below P2* when deciding to hold a results request pending
PENDING_MARGIN_S = 0.5

Values = Mapping[str, float]


def _byte_temp(values: Values) -> bytes:
    return bytes([min(max(round(values.get("coolant_temp_c", 0.0) + 40), 0), 255)])


@dataclass(frozen=True)
class Routine:
    rid: int
    name: str
    ecu: str
    sessions: frozenset[Session]
    needs_security: bool
    accept_s: float
    run_s: float
    precondition: Callable[[Values], bool]
    results: Callable[[Values], bytes]


ROUTINES: dict[int, Routine] = {
    r.rid: r
    for r in (
        Routine(
            0x0210,
            "DPF regeneration",
            "ecm",
            NON_DEFAULT,
            True,
            accept_s=0.25,
            run_s=1.0,
            precondition=lambda v: v.get("ice_on", 0.0) >= 0.5 and v.get("coolant_temp_c", -40.0) >= 60.0,
            results=_byte_temp,
        ),
        Routine(
            0x0220,
            "ICE test run",
            "ems",
            NON_DEFAULT,
            False,
            accept_s=0.3,
            run_s=1.5,
            precondition=lambda v: abs(v.get("vehicle_speed_kmh", 0.0)) < 1.0,
            results=lambda v: min(max(round(v.get("engine_speed_rpm", 0.0)), 0), 0xFFFF).to_bytes(2, "big") + _byte_temp(v),
        ),
    )
}


def _response(sub: int, rid: int, *data: bytes) -> bytes:
    return bytes([0x71, sub]) + rid.to_bytes(2, "big") + b"".join(data)


def handle(state: ServerState, request: bytes, now: float) -> bytes | Pending:
    if len(request) < 4:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    sub = request[1] & 0x7F
    rid = int.from_bytes(request[2:4], "big")
    routine = ROUTINES.get(rid)
    if routine is None or rid not in state.routines or state.session not in routine.sessions:
        raise NegativeResponse(Nrc.REQUEST_OUT_OF_RANGE)
    if routine.needs_security and state.security.unlocked_level is None:
        raise NegativeResponse(Nrc.SECURITY_ACCESS_DENIED)
    scale = state.config.routine_time_scale
    run = state.runs.get(rid)

    if sub == START:
        if run is not None and run.running(now):
            raise NegativeResponse(Nrc.CONDITIONS_NOT_CORRECT)
        if not routine.precondition(state.snapshot(now)):
            raise NegativeResponse(Nrc.CONDITIONS_NOT_CORRECT)

        def started(t: float) -> bytes:
            state.runs[rid] = RoutineRun(started_at=t, duration_s=routine.run_s * scale)
            return _response(START, rid, bytes([STATUS_DONE]))

        return Pending(now + routine.accept_s * scale, started)

    if run is None:
        raise NegativeResponse(Nrc.REQUEST_SEQUENCE_ERROR)

    if sub == STOP:
        if not run.running(now):
            raise NegativeResponse(Nrc.REQUEST_SEQUENCE_ERROR)
        run.stopped_at = now
        return _response(STOP, rid, bytes([STATUS_DONE]))

    def results(t: float) -> bytes:
        status = STATUS_STOPPED if run.stopped_at is not None else STATUS_DONE
        return _response(RESULTS, rid, bytes([status]), routine.results(state.snapshot(t)))

    if run.running(now):
        if run.ends_at - now <= state.config.p2_star_ms / 1000 - PENDING_MARGIN_S:
            return Pending(run.ends_at, results)
        return _response(RESULTS, rid, bytes([STATUS_RUNNING]))
    return results(now)


SERVICE = Service(
    sid=0x31,
    name="RoutineControl",
    handle=handle,
    nrcs=frozenset(
        {
            Nrc.SUB_FUNCTION_NOT_SUPPORTED,
            Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT,
            Nrc.CONDITIONS_NOT_CORRECT,
            Nrc.REQUEST_SEQUENCE_ERROR,
            Nrc.REQUEST_OUT_OF_RANGE,
            Nrc.SECURITY_ACCESS_DENIED,
            Nrc.RESPONSE_PENDING,
        }
    ),
    subfunctions={sub: ALL_SESSIONS for sub in (START, STOP, RESULTS)},
)
