"""The DBC: strict load, cycle times, E2E on safety messages, and errors that name what is missing."""

from __future__ import annotations

import cantools
import pytest

from hil_ecu.bus.dbc import REQUIRED_SIGNALS, SAFETY_MESSAGES, load_dbc
from hil_ecu.errors import DbcError

from .conftest import DBC


def test_loads_strict_with_every_node() -> None:
    db = cantools.database.load_file(str(DBC), strict=True)
    assert {n.name for n in db.nodes} == {"EMS", "TEM", "EG", "BMS", "ECM", "VEH"}


def test_every_message_is_periodic_within_10_to_100_ms() -> None:
    db = cantools.database.load_file(str(DBC), strict=True)
    for message in db.messages:
        assert message.cycle_time is not None and 10 <= message.cycle_time <= 100, message.name


def test_safety_messages_carry_counter_and_crc() -> None:
    dbc = load_dbc(DBC)
    for name in SAFETY_MESSAGES:
        spec = dbc[name]
        assert spec.protected and spec.crc_byte == 0, name
        start, length, _ = spec.codec.layout[spec.counter_signal]
        assert (start, length) == (8, 4), name


def test_state_signals_have_value_tables() -> None:
    db = cantools.database.load_file(str(DBC), strict=True)
    for message, signal in (("TEM_Status", "TemState"), ("EG_Status", "EgState"), ("ECM_Engine", "IceState"),
                            ("BMS_Status", "BmsState"), ("EMS_GensetCommand", "IceStateRequest"),
                            ("EMS_TemCommand", "HybridMode")):
        assert db.get_message_by_name(message).get_signal_by_name(signal).choices, f"{message}.{signal}"


def test_resolutions_fit_the_physics() -> None:
    db = cantools.database.load_file(str(DBC), strict=True)

    def scale(m: str, s: str) -> float:
        return db.get_message_by_name(m).get_signal_by_name(s).scale

    assert scale("BMS_Status", "HvbSoc") <= 0.01
    assert scale("TEM_Electrical", "TemDcPower") <= 0.1
    assert scale("EG_Status", "EgDcPower") <= 0.1
    assert scale("EMS_GensetCommand", "GensetPowerSetpoint") <= 0.1
    assert scale("EMS_TemCommand", "TemTorqueRequest") <= 0.5
    assert scale("VEH_Status", "VehicleSpeed") <= 0.01


def _without(text: str, needle: str) -> str:
    return "\n".join(line for line in text.splitlines() if needle not in line)


def test_missing_signal_is_named(tmp_path) -> None:
    broken = tmp_path / "broken.dbc"
    broken.write_text(_without(DBC.read_text(), "SG_ HvbSoc "))
    with pytest.raises(DbcError, match=r"BMS_Status\.HvbSoc"):
        load_dbc(broken)


def test_missing_message_is_named(tmp_path) -> None:
    text = DBC.read_text()
    start = text.index("BO_ 592 BMS_Limits")
    end = text.index("\n\n", start)
    broken = tmp_path / "broken.dbc"
    broken.write_text(text[:start] + text[end:].replace('BA_ "GenMsgCycleTime" BO_ 592 50;', "")
                      .replace('BA_ "E2EProfile" BO_ 592 1;', ""))
    with pytest.raises(DbcError, match="BMS_Limits"):
        load_dbc(broken)


def test_unreadable_dbc_is_one_line_error(tmp_path) -> None:
    with pytest.raises(DbcError, match="not found"):
        load_dbc(tmp_path / "nope.dbc")
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ this is not a dbc")
    with pytest.raises(DbcError):
        load_dbc(bad)


def test_required_table_covers_known_messages() -> None:
    db = cantools.database.load_file(str(DBC), strict=True)
    assert set(REQUIRED_SIGNALS) <= {m.name for m in db.messages}
