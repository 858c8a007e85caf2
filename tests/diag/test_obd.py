"""OBD-II modes 01/03/04/07/09/0A (SAE J1979) on the ECM and the hybrid controller."""

import pytest

from hil_ecu.diag import obd


def test_supported_pid_bitmaps(ecm):
    assert ecm.one("01 00") == "41 00 98 38 80 13"
    assert ecm.one("01 20") == "41 20 00 02 20 01"
    assert ecm.one("01 40") == "41 40 44 80 00 35"
    assert ecm.one("01 60") == "41 60 E0 00 00 00"
    assert ecm.ask("01 80") == []


def test_bitmaps_agree_with_the_pid_table(ecm):
    supported = set()
    for base in (0x00, 0x20, 0x40, 0x60):
        word = int.from_bytes(bytes.fromhex(ecm.one(f"01 {base:02X}"))[2:], "big")
        supported |= {base + 1 + i for i in range(32) if word >> (31 - i) & 1}
    assert supported - {0x20, 0x40, 0x60} == set(obd.ECU_PIDS["ecm"])


@pytest.mark.parametrize(
    ("pid", "answer"),
    [
        ("04", "41 04 7A"),  # 48 % × 255/100 = 122.4
        ("05", "41 05 82"),  # 90 °C + 40
        ("0C", "41 0C 22 60"),  # 2200 rpm × 4
        ("0D", "41 0D 32"),
        ("11", "41 11 59"),
        ("2F", "41 2F 9E"),
        ("42", "41 42 36 4C"),  # 13.9 V
        ("46", "41 46 3D"),
        ("5C", "41 5C 87"),
        ("5E", "41 5E 00 70"),  # 5.6 L/h / 0.05
        ("61", "41 61 A5"),  # 40 % + 125
        ("62", "41 62 AD"),  # 96/200 = 48 % + 125
        ("63", "41 63 00 C8"),
    ],
)
def test_pid_encodings(ecm, pid, answer):
    assert ecm.one(f"01 {pid}") == answer


def test_run_time_counts_from_ice_start(ecm, source):
    ecm.ask("01 0C")
    ecm.advance(7.0)
    assert ecm.one("01 1F") == "41 1F 00 07"
    source.update(ice_on=0.0)
    assert ecm.one("01 1F") == "41 1F 00 00"


def test_multi_pid_request(ecm):
    assert ecm.one("01 0C 0D 05") == "41 0C 22 60 0D 32 05 82"
    assert ecm.one("01 0C 99 0D") == "41 0C 22 60 0D 32"
    assert ecm.ask("01 0C 0D 05 04 11 42 46") == []  # more than six PIDs


def test_unsupported_pid_gets_no_answer(ecm, ems):
    assert ecm.ask("01 99") == []
    assert ems.ask("01 0C") == []
    assert ems.ask("01 0C", functional=True) == []
    assert ems.one("01 5B") == "41 5B 8F"


def test_unknown_mode_is_service_not_supported_physically_only(ecm):
    assert ecm.one("08 00") == "7F 08 11"
    assert ecm.ask("08 00", functional=True) == []


def test_non_obd_ecus_stay_silent_to_functional_obd(source):
    from tests.diag.conftest import Stepper

    bms = Stepper("bms", source)
    assert bms.ask("01 00", functional=True) == []
    assert bms.one("01 00") == "7F 01 11"


def test_dtc_modes(ecm, source):
    assert ecm.one("03") == "43 01 04 20"
    assert ecm.one("07") == "47 02 04 20 03 01"
    assert ecm.one("0A") == "4A 01 04 20"
    assert ecm.one("04") == "44"
    assert source.clear_count == 1
    assert ecm.one("03") == "43 00"


def test_vehicle_information(ecm):
    assert ecm.one("09 00") == "49 00 50 40 00 00"
    vin = bytes.fromhex(ecm.one("09 02"))
    assert vin[:3] == b"\x49\x02\x01" and vin[3:] == b"WHL0ECU5SRHYB4789"
    cal = bytes.fromhex(ecm.one("09 04"))
    assert cal[:3] == b"\x49\x04\x01" and len(cal) == 19
    assert ecm.ask("09 03") == []
