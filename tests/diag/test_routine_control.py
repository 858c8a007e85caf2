"""0x31 RoutineControl with NRC 0x78 while busy."""

from hil_ecu.diag.uds.security_access import compute_key


def extended(stepper, unlock: bool = False) -> None:
    stepper.ask("10 03")
    if unlock:
        seed = bytes.fromhex(stepper.one("27 01"))[2:]
        stepper.ask("27 02 " + compute_key(seed).hex(" "))


def test_ice_test_run_start_is_pending_then_positive(ems, source):
    source.update(vehicle_speed_kmh=0.0)
    extended(ems)
    assert ems.one("31 01 02 20") == "7F 31 78"
    assert ems.advance(0.1) == []
    assert ems.one("3E 00") == "7F 3E 21"  # busy while the answer is pending
    assert ems.advance(0.25) == ["71 01 02 20 00"]


def test_results_wait_for_the_end_of_the_run(ems, source):
    source.update(vehicle_speed_kmh=0.0)
    extended(ems)
    ems.ask("31 01 02 20")
    ems.advance(0.3)
    assert ems.one("31 03 02 20") == "7F 31 78"
    assert ems.advance(1.0) == []
    # 2200 rpm = 0x0898, coolant 90 °C + 40 = 0x82
    assert ems.advance(0.6) == ["71 03 02 20 00 08 98 82"]
    assert ems.one("31 03 02 20") == "71 03 02 20 00 08 98 82"


def test_stop_and_sequence_errors(ems, source):
    source.update(vehicle_speed_kmh=0.0)
    extended(ems)
    assert ems.one("31 02 02 20") == "7F 31 24"
    assert ems.one("31 03 02 20") == "7F 31 24"
    ems.ask("31 01 02 20")
    ems.advance(0.3)
    assert ems.one("31 02 02 20") == "71 02 02 20 00"
    assert ems.one("31 02 02 20") == "7F 31 24"
    assert ems.one("31 03 02 20")[:14] == "71 03 02 20 02"


def test_preconditions(ems, source):
    extended(ems)
    assert ems.one("31 01 02 20") == "7F 31 22"  # vehicle moving (50 km/h)


def test_dpf_regeneration_needs_security(ecm):
    extended(ecm)
    assert ecm.one("31 01 02 10") == "7F 31 33"
    extended(ecm, unlock=True)
    assert ecm.one("31 01 02 10") == "7F 31 78"
    assert ecm.advance(0.3) == ["71 01 02 10 00"]
    assert ecm.one("31 01 02 10") == "7F 31 22"  # already running


def test_out_of_range_and_format(ecm, ems):
    assert ecm.one("31 01 02 10") == "7F 31 31"  # default session
    extended(ecm)
    assert ecm.one("31 01 02 20") == "7F 31 31"  # the EMS's routine
    assert ecm.one("31 01 02") == "7F 31 13"
    assert ecm.one("31 04 02 10") == "7F 31 12"


def test_pending_answer_is_sent_even_if_suppressed(ems, source):
    source.update(vehicle_speed_kmh=0.0)
    extended(ems)
    assert ems.one("31 81 02 20") == "7F 31 78"
    assert ems.advance(0.35) == ["71 01 02 20 00"]


def test_next_deadline_tells_when_to_poll(ems, source):
    source.update(vehicle_speed_kmh=0.0)
    extended(ems)
    ems.ask("31 01 02 20")
    assert abs(ems.logic.next_deadline() - (ems.now + 0.3)) < 1e-9
