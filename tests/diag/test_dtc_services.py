"""0x19 ReadDTCInformation and 0x14 ClearDiagnosticInformation, fed by the source."""


def test_number_of_dtc_by_status_mask(ecm):
    assert ecm.one("19 01 FF") == "59 01 FF 01 00 02"
    assert ecm.one("19 01 08") == "59 01 FF 01 00 01"


def test_dtc_by_status_mask(ecm):
    assert ecm.one("19 02 08") == "59 02 FF 04 20 11 AF"
    assert ecm.one("19 02 04") == "59 02 FF 04 20 11 AF 03 01 00 04"
    assert ecm.one("19 02 40") == "59 02 FF"


def test_supported_dtcs(ecm):
    assert ecm.one("19 0A") == "59 0A FF 04 20 11 AF 03 01 00 04"


def test_read_dtc_errors(ecm):
    assert ecm.one("19 03") == "7F 19 12"
    assert ecm.one("19 02") == "7F 19 13"
    assert ecm.one("19 0A FF") == "7F 19 13"
    assert ecm.one("19") == "7F 19 13"


def test_clear_all(ecm, source):
    assert ecm.one("14 FF FF FF") == "54"
    assert source.clear_count == 1
    assert ecm.one("19 01 FF") == "59 01 FF 01 00 00"


def test_clear_errors(ecm, source):
    assert ecm.one("14 FF FF") == "7F 14 13"
    assert ecm.one("14 01 02 03") == "7F 14 31"
    assert source.clear_count == 0
