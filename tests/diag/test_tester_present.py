"""0x3E TesterPresent."""


def test_positive_and_suppressed(ecm):
    assert ecm.one("3E 00") == "7E 00"
    assert ecm.ask("3E 80") == []


def test_bad_sub_function_and_length(ecm):
    assert ecm.one("3E 01") == "7F 3E 12"
    assert ecm.one("3E") == "7F 3E 13"
    assert ecm.one("3E 00 00") == "7F 3E 13"


def test_functional_tester_present_is_answered_by_every_ecu(ecm, ems):
    assert ecm.ask("3E 00", functional=True) == ["7E 00"]
    assert ems.ask("3E 80", functional=True) == []
