"""Property tests: random, truncated and malformed requests never break a server.

Every answer is either silence, a positive response to the request's SID, or ``7F <sid> <nrc>``
with an NRC the service declares (plus the dispatcher's generic ones); afterwards the server still
answers normally. On the bus, random raw frames (bad PCI, stray consecutive frames, absurd
first-frame lengths) are thrown at the physical request ID before a real request.
"""

from __future__ import annotations

import time

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_ecu.diag import addresses, transport
from hil_ecu.diag.logic import OBD_SIDS
from hil_ecu.diag.server import DiagServer
from hil_ecu.diag.uds import SERVICES
from tests.diag.conftest import Stepper, fresh_source

GENERIC_NRCS = {0x11, 0x12, 0x13, 0x21, 0x78, 0x7E, 0x7F}
VALID = [
    "10 03", "10 01", "11 01", "14 FF FF FF", "19 02 FF", "19 0A", "22 F1 90 20 70", "27 01",
    "27 02 00 00 00 00", "2E F1 98 41 42 43 31 32 33", "31 01 02 10", "31 03 02 20", "3E 00",
    "01 00", "01 0C 0D", "03", "04", "07", "09 02", "0A",
]

requests = st.one_of(
    st.binary(min_size=1, max_size=12),
    st.builds(lambda sid, tail: bytes([sid]) + tail, st.sampled_from(sorted(SERVICES) + [1, 3, 9]), st.binary(max_size=8)),
    st.builds(lambda base, cut: bytes.fromhex(base)[: max(1, cut)], st.sampled_from(VALID), st.integers(0, 12)),
)


def check_answer(request: bytes, answers: list[str]) -> None:
    assert len(answers) <= 2, answers
    for text in answers:
        answer = bytes.fromhex(text)
        sid = request[0]
        if answer[0] == 0x7F:
            assert len(answer) == 3
            allowed = GENERIC_NRCS | set(SERVICES[answer[1]].nrcs if answer[1] in SERVICES else ())
            assert answer[2] in allowed, (request.hex(), text)
        else:
            assert answer[0] in (sid + 0x40, 0x71), (request.hex(), text)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=st.lists(st.tuples(requests, st.booleans(), st.floats(0, 0.5)), min_size=1, max_size=40))
def test_random_requests_get_standard_answers(batch):
    stepper = Stepper("ecm", fresh_source())
    for request, functional, dt in batch:
        stepper.advance(dt)
        answers = stepper.ask(request.hex(), functional)
        check_answer(request, answers)
        if functional:
            for text in answers:
                answer = bytes.fromhex(text)
                assert not (answer[0] == 0x7F and answer[2] in {0x11, 0x12, 0x31, 0x7E, 0x7F})
        if request[0] in OBD_SIDS and request[0] not in (1, 3, 4, 7, 9, 10):
            assert answers in ([], [f"7F {request[0]:02X} 11"], [f"7F {request[0]:02X} 21"])
    stepper.advance(10.0)
    assert stepper.ask("3E 00") == ["7E 00"]


frames = st.builds(
    lambda pci, rest: bytes([pci]) + rest,
    st.integers(0, 255),
    st.binary(min_size=0, max_size=7),
)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(junk=st.lists(frames, min_size=1, max_size=12))
def test_malformed_isotp_frames_do_not_break_the_server(buses, junk):
    server_bus, tester_bus = buses
    with DiagServer(server_bus, "ecm", fresh_source(), isotp_params={"rx_consecutive_frame_timeout": 50}) as server:
        for data in junk:
            tester_bus.send(can.Message(arbitration_id=0x7E0, is_extended_id=False, data=data))
            tester_bus.send(can.Message(arbitration_id=0x7DF, is_extended_id=False, data=data))
        time.sleep(0.06)
        notifier = can.Notifier(tester_bus, [], timeout=0.05)
        stack = transport.make_stack(tester_bus, notifier, addresses.ECM, server=False)
        stack.start()
        try:
            answer = None
            for _ in range(3):
                stack.send(bytes.fromhex("22F190"))
                answer = stack.recv(block=True, timeout=1.0)
                while answer is not None and answer[:3] != b"\x62\xf1\x90":
                    answer = stack.recv(block=True, timeout=1.0)
                if answer is not None:
                    break
        finally:
            stack.stop()
            notifier.stop()
        assert answer is not None and answer[3:] == b"WHL0ECU5SRHYB4789"
        assert server._thread is not None and server._thread.is_alive()
