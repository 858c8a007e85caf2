"""udsoncan's Client over can-isotp against the running servers on a virtual bus."""

from __future__ import annotations

import contextlib
import time

import can
import pytest
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection
from udsoncan.exceptions import NegativeResponseException

from hil_ecu.diag import addresses, measuring, transport
from hil_ecu.diag.client import did_codecs, open_client, poll_block, read_obd_pids
from hil_ecu.diag.errors import NoResponseError
from hil_ecu.diag.uds.security_access import udsoncan_security_algo


@contextlib.contextmanager
def uds_client(bus: can.BusABC, ecu: str = "ecm", **config):
    """A plain udsoncan client (stock config apart from codecs and the key algorithm)."""
    notifier = can.Notifier(bus, [], timeout=0.05)
    stack = transport.make_stack(bus, notifier, addresses.by_name(ecu), server=False)
    cfg = dict(udsoncan.configs.default_client_config)
    cfg.update(data_identifiers=did_codecs(), security_algo=udsoncan_security_algo, **config)
    try:
        with Client(PythonIsoTpConnection(stack), config=cfg) as client:
            yield client
    finally:
        notifier.stop()


def test_sessions_and_server_timing(tester_bus):
    with uds_client(tester_bus) as client:
        response = client.change_session(udsoncan.services.DiagnosticSessionControl.Session.extendedDiagnosticSession)
        assert response.service_data.session_echo == 3
        assert response.service_data.p2_server_max == pytest.approx(0.050)
        assert response.service_data.p2_star_server_max == pytest.approx(5.0)
        client.change_session(1)


def test_security_access_good_and_bad_keys(tester_bus):
    with uds_client(tester_bus) as client:
        client.change_session(3)
        assert client.unlock_security_access(1).positive
        client.change_session(3)  # relocks
        codes = []
        for _ in range(3):
            client.request_seed(1)
            with pytest.raises(NegativeResponseException) as info:
                client.send_key(2, b"\x00\x00\x00\x00")
            codes.append(info.value.response.code)
        assert codes == [0x35, 0x35, 0x36]
        with pytest.raises(NegativeResponseException) as info:
            client.request_seed(1)
        assert info.value.response.code == 0x37
        time.sleep(0.55)
        assert client.unlock_security_access(1).positive


def test_read_several_dids_with_codecs(tester_bus, source):
    with uds_client(tester_bus) as client:
        values = client.read_data_by_identifier([0xF190, 0x2070, 0x2075, 0x2042]).service_data.values
        assert values[0xF190] == "WHL0ECU5SRHYB4789"
        assert values[0x2070] == 2200.0
        assert values[0x2075] == 96.0
        assert values[0x2042] == 90.0
        source.update(engine_speed_rpm=812.25)
        assert client.read_data_by_identifier(0x2070).service_data.values[0x2070] == 812.25


def test_write_guarded_by_session_and_security(tester_bus):
    with uds_client(tester_bus) as client:
        with pytest.raises(NegativeResponseException) as info:
            client.write_data_by_identifier(0xF198, "WS0001")
        assert info.value.response.code == 0x7F
        client.change_session(3)
        with pytest.raises(NegativeResponseException) as info:
            client.write_data_by_identifier(0xF198, "WS0001")
        assert info.value.response.code == 0x33
        client.unlock_security_access(1)
        client.write_data_by_identifier(0xF198, "WS0001")
        assert client.read_data_by_identifier(0xF198).service_data.values[0xF198] == "WS0001"


def test_dtc_read_and_clear(tester_bus, source):
    with uds_client(tester_bus) as client:
        assert client.get_number_of_dtc_by_status_mask(0xFF).service_data.dtc_count == 2
        dtcs = client.get_dtc_by_status_mask(0x08).service_data.dtcs
        assert [(d.id, d.status.get_byte_as_int()) for d in dtcs] == [(0x042011, 0xAF)]
        assert len(client.get_supported_dtc().service_data.dtcs) == 2
        client.clear_dtc(0xFFFFFF)
        assert source.dtcs() == ()
        assert client.get_number_of_dtc_by_status_mask(0xFF).service_data.dtc_count == 0


def test_routine_pending_then_final_within_p2_star(tester_bus, source):
    source.update(vehicle_speed_kmh=0.0)
    pending_seen = []
    with uds_client(tester_bus, "ems", nrc78_callback=lambda: pending_seen.append(time.monotonic())) as client:
        client.change_session(3)
        t0 = time.monotonic()
        response = client.start_routine(0x0220)
        elapsed = time.monotonic() - t0
        assert response.service_data.routine_id_echo == 0x0220
        assert pending_seen, "the server did not send NRC 0x78"
        assert 0.3 * 0.4 - 0.02 <= elapsed < 5.0
        t0 = time.monotonic()
        result = client.get_routine_result(0x0220)
        assert result.service_data.routine_status_record[0] == 0x00
        assert 0.4 < time.monotonic() - t0 < 5.0


def test_tester_present_suppressed_and_s3(tester_bus, rig):
    with uds_client(tester_bus) as client:
        client.change_session(3)
        with client.suppress_positive_response:
            assert client.tester_present() is None
        for _ in range(3):
            time.sleep(0.3)
            with client.suppress_positive_response:
                client.tester_present()
        assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == b"\x03"
        time.sleep(0.9)  # S3 is 0.6 s in the test config
        assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == b"\x01"


def test_helpers_poll_blocks_and_obd(tester_bus):
    with open_client(tester_bus, "ecm") as client:
        engine = poll_block(client, "engine")
        assert list(engine) == list(measuring.block("engine").values)
        assert engine["engine_speed"] == (2200.0, "/min")
        assert read_obd_pids(client, [0x0C, 0x0D]) == {0x0C: (2200.0, "rpm"), 0x0D: (50, "km/h")}
    for name in ("hybrid", "battery", "traction"):
        with open_client(tester_bus, measuring.block(name).ecu) as client:
            assert len(poll_block(client, name)) == len(measuring.block(name).values)


def test_no_response_is_a_one_line_error(channel):
    bus = can.Bus(interface="virtual", channel=channel + "-empty")
    try:
        with open_client(bus, "ecm", timeout_s=0.2) as client, pytest.raises(NoResponseError, match="no response from ECM at 0x7E0 within 0.2 s"):
            poll_block(client, "engine")
    finally:
        bus.shutdown()


def test_29bit_addressing(buses, source):
    from hil_ecu.diag.server import DiagServer

    server_bus, tester_bus = buses
    with DiagServer(server_bus, "ecm", source, addressing="29bit"), open_client(tester_bus, "ecm", addressing="29bit") as client:
        assert poll_block(client, "engine")["engine_speed"] == (2200.0, "/min")


def test_multi_frame_honours_tester_block_size_and_stmin(buses, source):
    """The tester asks for BS=2, STmin=5 ms: the 20-byte VIN answer must respect both."""
    server_bus, tester_bus = buses
    from hil_ecu.diag.server import DiagServer

    with DiagServer(server_bus, "ecm", source):
        notifier = can.Notifier(tester_bus, [], timeout=0.05)
        frames: list[can.Message] = []
        notifier.add_listener(lambda m: frames.append(m) if m.arbitration_id == 0x7E8 else None)
        stack = transport.make_stack(tester_bus, notifier, addresses.ECM, server=False, params={"blocksize": 2, "stmin": 5})
        stack.start()
        try:
            stack.send(bytes.fromhex("22F190F187"))
            answer = stack.recv(block=True, timeout=2.0)
        finally:
            stack.stop()
            notifier.stop()
    assert answer is not None and answer[:3] == b"\x62\xf1\x90"
    consecutive = [f for f in frames if f.data[0] >> 4 == 2]
    assert len(consecutive) == 4 and all(len(f.data) == 8 for f in frames)
    gaps = [b.timestamp - a.timestamp for a, b in zip(consecutive, consecutive[1:], strict=False)]
    assert min(gaps) >= 0.004
