"""0x2E WriteDataByIdentifier is guarded by session and SecurityAccess."""

from hil_ecu.diag.uds.security_access import compute_key


def unlock(stepper) -> None:
    stepper.ask("10 03")
    seed = bytes.fromhex(stepper.one("27 01"))[2:]
    assert stepper.one("27 02 " + compute_key(seed).hex(" ")) == "67 02"


def test_default_session_is_service_not_supported_in_session(ecm):
    assert ecm.one("2E F1 98 41 42 43 31 32 33") == "7F 2E 7F"


def test_locked_is_security_access_denied(ecm):
    ecm.ask("10 03")
    assert ecm.one("2E F1 98 41 42 43 31 32 33") == "7F 2E 33"


def test_write_then_read_back(ecm):
    unlock(ecm)
    assert ecm.one("2E F1 98 41 42 43 31 32 33") == "6E F1 98"
    assert ecm.one("22 F1 98") == "62 F1 98 41 42 43 31 32 33"


def test_errors_after_unlock(ecm):
    unlock(ecm)
    assert ecm.one("2E F1 98 41") == "7F 2E 13"
    assert ecm.one("2E F1 90 41 42") == "7F 2E 31"  # VIN is read-only
    assert ecm.one("2E 12 34 00") == "7F 2E 31"
    assert ecm.one("2E F1") == "7F 2E 13"
