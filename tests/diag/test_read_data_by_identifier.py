"""0x22 ReadDataByIdentifier: identification DIDs and measuring values."""

from hil_ecu.diag import measuring


def test_vin(ecm):
    assert ecm.one("22 F1 90") == "62 F1 90 " + " ".join(f"{b:02X}" for b in b"WHL0ECU5SRHYB4789")


def test_measuring_value_engine_speed(ecm):
    # loc 112 → DID 0x2070; 2200 rpm / 0.25 = 8800 = 0x2260
    assert ecm.one("22 20 70") == "62 20 70 22 60"


def test_signed_value(ecm, source):
    source.update(engine_torque_nm=-12.5)
    assert ecm.one("22 20 75") == "62 20 75 FF 83"


def test_several_dids_in_request_order(ecm):
    assert ecm.one("22 20 70 F1 86 20 1B") == "62 20 70 22 60 F1 86 01 20 1B 36 4C"


def test_unsupported_dids_are_skipped_and_all_unsupported_is_out_of_range(ecm):
    assert ecm.one("22 20 70 12 34") == "62 20 70 22 60"
    assert ecm.one("22 12 34") == "7F 22 31"
    # the BMS's DID is not the ECM's
    assert ecm.one("22 22 59") == "7F 22 31"


def test_length_errors(ecm):
    assert ecm.one("22") == "7F 22 13"
    assert ecm.one("22 F1") == "7F 22 13"
    assert ecm.one("22 " + "F1 90 " * 17) == "7F 22 13"


def test_unavailable_value_is_conditions_not_correct(ecm, source):
    source.remove("engine_speed_rpm")
    assert ecm.one("22 20 70") == "7F 22 22"


def test_every_block_is_readable_from_its_ecu(source):
    from tests.diag.conftest import Stepper

    for name in measuring.block_names():
        block = measuring.block(name)
        stepper = Stepper(block.ecu, source)
        request = "22 " + " ".join(f"{d >> 8:02X} {d & 0xFF:02X}" for d in measuring.block_dids(name))
        answer = bytes.fromhex(stepper.one(request))
        assert answer[0] == 0x62
        expected = 1 + sum(2 + measuring.VALUES[v].nbytes for v in block.values)
        assert len(answer) == expected


def test_codec_round_trip():
    for value in measuring.VALUES.values():
        for physical in (0.0, 1.0, 42.5):
            lo, hi = value.raw_range
            if lo * value.scale + value.offset <= physical <= hi * value.scale + value.offset:
                assert abs(value.decode(value.encode(physical)) - physical) <= value.scale / 2 + 1e-9
        assert value.encode(1e12) == value.encode(float("inf"))
