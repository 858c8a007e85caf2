"""The ELM327 command line, byte for byte, against the servers on a virtual bus."""

from __future__ import annotations

import can
import pytest

from hil_ecu.diag.elm327 import CanBridge, ElmInterpreter


@pytest.fixture
def elm(tester_bus, source):
    bridge = CanBridge(tester_bus)
    bridge.start()
    interpreter = ElmInterpreter(bridge, voltage_fn=lambda: source.snapshot()["battery_voltage_v"])
    yield lambda text: interpreter.feed(text.encode() + b"\r").decode()
    bridge.stop()


def test_connect_sequence_of_python_obd(elm):
    assert elm("\x7f\x7f").endswith(">")
    assert elm("ATZ").endswith("ELM327 v1.5\r\r>")
    assert elm("ATE0") == "ATE0\rOK\r\r>"
    assert elm("ATH1") == "OK\r\r>"
    assert elm("ATL0") == "OK\r\r>"
    assert elm("AT RV") == "13.9V\r\r>"
    assert elm("ATSP0") == "OK\r\r>"
    answer = elm("0100")
    assert "UNABLE TO CONNECT" not in answer
    assert "7E8 06 41 00 98 38 80 13" in answer.split("\r")
    assert elm("ATDPN") == "A6\r\r>"


def test_headers_spaces_and_repeat(elm):
    elm("ATE0")
    assert elm("010C") == "41 0C 22 60\r\r>"
    elm("ATH1")
    assert elm("010C1") == "7E8 04 41 0C 22 60\r\r>"
    assert elm("") == "7E8 04 41 0C 22 60\r\r>"  # bare CR repeats
    elm("ATS0")
    assert elm("010D1") == "7E803410D32\r\r>"


def test_multi_frame_formats(elm):
    elm("ATE0")
    elm("AT SH 7E0")
    lines = elm("0902").split("\r")
    assert lines[:4] == ["014", "0: 49 02 01 57 48 4C", "1: 30 45 43 55 35 53 52", "2: 48 59 42 34 37 38 39"]
    elm("ATH1")
    lines = elm("0902").split("\r")
    assert lines[0] == "7E8 10 14 49 02 01 57 48 4C"
    assert lines[1].startswith("7E8 21 ")


def test_physical_header_and_uds_through_the_elm(elm):
    elm("ATE0")
    elm("ATSH7E4")
    assert elm("22F186") == "62 F1 86 01\r\r>"
    assert elm("0100") == "7F 01 11\r\r>"


def test_no_data_and_unknown(elm):
    elm("ATE0")
    assert elm("01FF") == "NO DATA\r\r>"
    assert elm("ATXYZ") == "?\r\r>"
    assert elm("01G0") == "?\r\r>"


def test_identify_commands(elm):
    elm("ATE0")
    assert elm("ATI") == "ELM327 v1.5\r\r>"
    assert elm("AT@1") == "OBDII to RS232 Interpreter\r\r>"
    assert elm("ATDP") == "AUTO, ISO 15765-4 (CAN 11/500)\r\r>"
    for cmd in ("ATAT1", "ATST32", "ATCAF1", "ATD", "ATSP6", "ATL1"):
        assert elm(cmd).startswith("OK")
    assert elm("ATI") == "ELM327 v1.5\r\n\r\n>"


def test_functional_request_reaches_both_obd_ecus(elm):
    elm("ATE0")
    elm("ATH1")
    lines = [line for line in elm("0100").split("\r") if line and line != ">"]
    assert sorted(line.split()[0] for line in lines) == ["7E8", "7EA"]


def test_29bit(buses, source):
    from hil_ecu.diag.server import DiagServer

    server_bus, tester_bus = buses
    with DiagServer(server_bus, "ecm", source, addressing="29bit"):
        bridge = CanBridge(tester_bus)
        bridge.start()
        try:
            elm = ElmInterpreter(bridge)
            elm.feed(b"ATE0\r")
            elm.feed(b"ATH1\r")
            assert elm.feed(b"010C\r") == b"18 DA F1 10 04 41 0C 22 60\r\r>"
            assert elm.feed(b"ATDPN\r") == b"A7\r\r>"
        finally:
            bridge.stop()


def test_no_ecu_is_unable_to_connect(channel):
    bus = can.Bus(interface="virtual", channel=channel + "-empty")
    bridge = CanBridge(bus)
    bridge.start()
    try:
        elm = ElmInterpreter(bridge)
        elm.feed(b"ATE0\r")
        elm.feed(b"ATST0A\r")
        assert elm.feed(b"0100\r") == b"UNABLE TO CONNECT\r\r>"
    finally:
        bridge.stop()
        bus.shutdown()
