"""Dispatcher rules of ISO 14229-1 §7.5: NRC order, functional suppression."""

import pytest


def test_unknown_service(ecm):
    assert ecm.one("85 01") == "7F 85 11"
    assert ecm.ask("85 01", functional=True) == []


@pytest.mark.parametrize("request_hex", ["10 05", "22 12 34", "2E F1 98 00", "31 01 02 10", "11 02"])
def test_functional_suppresses_11_12_31_7e_7f(ecm, request_hex):
    assert ecm.ask(request_hex, functional=True) == []
    assert len(ecm.ask(request_hex)) == 1


def test_functional_keeps_other_nrcs(ecm):
    assert ecm.ask("10", functional=True) == ["7F 10 13"]


def test_functional_positive_answer(ecm):
    assert ecm.ask("22 F1 86", functional=True) == ["62 F1 86 01"]


def test_empty_request_is_ignored(ecm):
    assert ecm.ask("") == []


def test_session_check_comes_before_length(ecm):
    assert ecm.one("2E") == "7F 2E 7F"
    assert ecm.one("27") == "7F 27 7F"
