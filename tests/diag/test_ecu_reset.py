"""0x11 ECUReset."""


def test_hard_reset_returns_to_default_session(ecm):
    ecm.ask("10 03")
    assert ecm.one("11 01") == "51 01"
    assert ecm.one("22 F1 86") == "62 F1 86 01"


def test_soft_reset_and_suppressed(ecm):
    assert ecm.one("11 03") == "51 03"
    assert ecm.ask("11 81") == []


def test_key_off_on_not_in_default_session(ecm):
    assert ecm.one("11 02") == "7F 11 7E"
    ecm.ask("10 03")
    assert ecm.one("11 02") == "51 02"


def test_unsupported_reset_type_and_length(ecm):
    assert ecm.one("11 04") == "7F 11 12"
    assert ecm.one("11") == "7F 11 13"
    assert ecm.one("11 01 00") == "7F 11 13"
