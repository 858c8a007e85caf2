"""python-OBD 0.7.3, unmodified, through the ELM327 emulator on a pty."""

from __future__ import annotations

import obd
import pytest
from obd import OBDCommand, OBDStatus
from obd.protocols import ECU

from hil_ecu.diag.elm327 import Elm327Emulator


def _torque_pct(messages):
    return messages[0].data[2] - 125


def _ref_torque(messages):
    d = messages[0].data[2:]
    return d[0] * 256 + d[1]


ACTUAL_TORQUE = OBDCommand("ACTUAL_TORQUE_PCT", "Actual engine torque", b"0162", 3, _torque_pct, ECU.ENGINE, True)
REFERENCE_TORQUE = OBDCommand("REFERENCE_TORQUE_NM", "Engine reference torque", b"0163", 4, _ref_torque, ECU.ENGINE, True)


@pytest.fixture(scope="module")
def connection():
    import can

    from hil_ecu.diag.server import DiagRig
    from tests.diag.conftest import fresh_source

    source = fresh_source()
    server_bus = can.Bus(interface="virtual", channel="diag-python-obd")
    elm_bus = can.Bus(interface="virtual", channel="diag-python-obd")
    rig = DiagRig(server_bus, source).start()
    emulator = Elm327Emulator(elm_bus, voltage_fn=lambda: source.snapshot()["battery_voltage_v"]).__enter__()
    conn = obd.OBD(emulator.open_pty(), fast=True, timeout=2)
    yield conn, source
    conn.close()
    emulator.stop()
    rig.stop()
    elm_bus.shutdown()
    server_bus.shutdown()


def test_connects(connection):
    conn, _ = connection
    assert conn.status() == OBDStatus.CAR_CONNECTED
    assert conn.protocol_id() == "6"
    assert conn.supports(obd.commands.RPM)


def test_standard_pids(connection):
    conn, source = connection
    assert conn.query(obd.commands.RPM).value.magnitude == 2200.0
    assert conn.query(obd.commands.SPEED).value.magnitude == 50.0
    assert conn.query(obd.commands.ENGINE_LOAD).value.magnitude == pytest.approx(48.0, abs=0.4)
    source.update(engine_speed_rpm=1234.5)
    assert conn.query(obd.commands.RPM).value.magnitude == pytest.approx(1234.5, abs=0.25)
    assert conn.query(obd.commands.ELM_VOLTAGE).value.magnitude == pytest.approx(13.9)


def test_custom_torque_commands(connection):
    conn, source = connection
    source.update(engine_torque_nm=150.0, engine_ref_torque_nm=250.0)
    assert conn.query(ACTUAL_TORQUE, force=True).value == 60
    assert conn.query(REFERENCE_TORQUE, force=True).value == 250


def test_vin_and_dtcs(connection):
    conn, _ = connection
    assert bytes(conn.query(obd.commands.VIN, force=True).value) == b"WHL0ECU5SRHYB4789"
    assert [code for code, _ in conn.query(obd.commands.GET_DTC, force=True).value] == ["P0420"]
