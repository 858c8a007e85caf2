"""The rig's view of the DBC: messages, cycle times, E2E layout and the signals each node needs.

Everything timed on the bus (periodic transmission, timeouts) comes from the DBC's ``GenMsgCycleTime``;
E2E protection from the ``E2EProfile`` attribute and the ``<Message>_CRC`` / ``<Message>_Counter`` signals.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools
from cantools.database.can import Database, Message

from hil_ecu.bus.codec import FastCodec
from hil_ecu.errors import DbcError

E2E_PROFILE = "J1850_CNT4"

#: Messages and signals the rig reads or writes; a DBC lacking any of them is rejected by name.
REQUIRED_SIGNALS: dict[str, tuple[str, ...]] = {
    "EMS_TemCommand": ("TemTorqueRequest", "TemMotorPowerLimit", "TemGenPowerLimit", "HybridMode", "EmsSafeState"),
    "EMS_GensetCommand": ("IceStateRequest", "GensetPowerSetpoint", "IceSpeedRequest"),
    "EMS_Status": ("EmsHybridMode", "EmsActiveDtc", "EmsElapsedTime", "EmsPowerRequest"),
    "EMS_Energy": ("EmsGenPower", "EmsAvgPower", "EmsAvgSpeed"),
    "TEM_Status": ("TemState", "TemTorqueActual", "TemSpeed", "TemGear"),
    "TEM_Electrical": ("TemPeakAvailable", "TemDcPower", "TemDcVoltage", "TemDcCurrent"),
    "TEM_Temperatures": ("TemMotorTemp", "TemInverterTemp", "TemMechPower"),
    "EG_Status": ("EgState", "EgDcPower", "EgDcCurrent", "EgSpeed"),
    "EG_Limits": ("EgPowerLimit", "EgDerate"),
    "ECM_Engine": ("IceState", "EngineSpeed", "EngineTorque", "GearActual"),
    "ECM_Engine2": ("CoolantTemp", "FuelRate", "IcePower", "FuelUsed"),
    "ECM_Engine3": ("EngineRefTorque",),
    "BMS_Status": ("HvbVoltage", "HvbCurrent", "HvbSoc", "BmsState"),
    "BMS_Limits": ("DischargePowerLimit", "ChargePowerLimit"),
    "BMS_Cells": ("CellTempMax",),
    "VEH_Status": ("VehicleSpeed", "AccelPedal", "BrakePedal", "Ignition"),
    "VEH_Road": ("RoadGrade", "Odometer"),
}

#: Messages whose loss makes the powertrain unsafe: each must be E2E protected.
SAFETY_MESSAGES: tuple[str, ...] = (
    "EMS_TemCommand", "EMS_GensetCommand", "TEM_Status", "TEM_Electrical", "EG_Status", "EG_Limits",
    "ECM_Engine", "BMS_Status", "BMS_Limits", "VEH_Status",
)


def default_dbc_path() -> Path:
    """The shipped DBC, found from any working directory: ``hil_ecu/data/series_hybrid.dbc``, which in a
    checkout is a link to ``dbc/series_hybrid.dbc`` and in a wheel a copy of it (package data)."""
    path = Path(__file__).resolve().parents[1] / "data" / "series_hybrid.dbc"
    if not path.is_file():
        raise DbcError(f"the shipped DBC is missing ({path}); pass --dbc FILE")
    return path


@dataclass(frozen=True)
class MessageSpec:
    """One DBC message as the rig schedules and checks it."""

    name: str
    frame_id: int
    length: int
    sender: str
    cycle_time_s: float | None
    crc_signal: str | None
    counter_signal: str | None
    codec: FastCodec
    crc_byte: int = 0

    @property
    def protected(self) -> bool:
        return self.crc_signal is not None


class RigDbc:
    """A loaded, validated DBC with a fast codec per message."""

    def __init__(self, db: Database, path: Path | None = None, required: Mapping[str, Iterable[str]] | None = None):
        self.db = db
        self.path = path
        self._check_required(REQUIRED_SIGNALS if required is None else required)
        self.messages: dict[str, MessageSpec] = {}
        self.by_id: dict[int, MessageSpec] = {}
        for message in db.messages:
            spec = _spec(message)
            self.messages[spec.name] = spec
            self.by_id[spec.frame_id] = spec

    def _check_required(self, required: Mapping[str, Iterable[str]]) -> None:
        names = {m.name: m for m in self.db.messages}
        where = f"DBC {self.path}" if self.path else "DBC"
        for message_name, signals in required.items():
            if message_name not in names:
                raise DbcError(f"{where} lacks required message {message_name}")
            have = {s.name for s in names[message_name].signals}
            for signal in signals:
                if signal not in have:
                    raise DbcError(f"{where} lacks required signal {message_name}.{signal}")
        for message_name in SAFETY_MESSAGES:
            if message_name in names:
                have = {s.name for s in names[message_name].signals}
                if f"{message_name}_CRC" not in have or f"{message_name}_Counter" not in have:
                    raise DbcError(f"{where}: safety message {message_name} lacks {message_name}_CRC/_Counter (E2E)")

    def __getitem__(self, name: str) -> MessageSpec:
        try:
            return self.messages[name]
        except KeyError:
            raise DbcError(f"DBC has no message {name}") from None

    def sent_by(self, node: str) -> list[MessageSpec]:
        """Periodic messages whose DBC sender is ``node``, in frame-ID order."""
        return sorted(
            (m for m in self.messages.values() if m.sender == node and m.cycle_time_s), key=lambda m: m.frame_id
        )


def _spec(message: Message) -> MessageSpec:
    profile = message.dbc.attributes.get("E2EProfile") if message.dbc else None
    profile_value = profile.value if profile is not None else None
    enum_values = profile.definition.choices if profile is not None and profile.definition.choices else []
    protected = profile_value == E2E_PROFILE or (
        isinstance(profile_value, int) and 0 <= profile_value < len(enum_values) and enum_values[profile_value] == E2E_PROFILE
    )
    names = {s.name for s in message.signals}
    crc, counter = f"{message.name}_CRC", f"{message.name}_Counter"
    if protected and (crc not in names or counter not in names):
        raise DbcError(f"DBC message {message.name} is E2E protected but lacks {crc} or {counter}")
    if not protected and (crc in names or counter in names):
        protected = crc in names and counter in names
    crc_byte = 0
    if protected:
        sig = message.get_signal_by_name(crc)
        if sig.length != 8 or sig.start % 8 or sig.byte_order != "little_endian":
            raise DbcError(f"DBC message {message.name}: {crc} must be one whole byte")
        crc_byte = sig.start // 8
        cnt = message.get_signal_by_name(counter)
        if cnt.byte_order != "little_endian" or cnt.start % 8 + cnt.length > 8 or cnt.start // 8 == crc_byte:
            raise DbcError(f"DBC message {message.name}: {counter} must lie within one byte other than the CRC's")
    return MessageSpec(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        sender=message.senders[0] if message.senders else "",
        cycle_time_s=message.cycle_time / 1000.0 if message.cycle_time else None,
        crc_signal=crc if protected else None,
        counter_signal=counter if protected else None,
        codec=FastCodec(message),
        crc_byte=crc_byte,
    )


#: Environment variable naming the folder cantools keeps parsed DBCs in; empty turns the cache off.
CACHE_ENV = "HIL_ECU_DBC_CACHE"


def dbc_cache_dir() -> str | None:
    """cantools' ``cache_dir`` for parsed DBCs: ``$HIL_ECU_DBC_CACHE``, else ``$XDG_CACHE_HOME/hil_ecu/dbc``
    (``~/.cache/hil_ecu/dbc``); ``None`` when it is set empty or diskcache (``cantools[cache]``) is absent."""
    import importlib.util
    import os

    folder = os.environ.get(CACHE_ENV)
    if folder is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        folder = os.path.join(base, "hil_ecu", "dbc")
    return folder if folder and importlib.util.find_spec("diskcache") is not None else None


def load_database(path: Path, strict: bool) -> Any:
    """``cantools.database.load_file`` through cantools' own cache of parsed databases (keyed by path and mtime).

    Parsing the shipped DBC takes 25-28 ms, a tenth of converting a one-hour log (``benchmarks/
    bench_convert.py``); from the cache it takes 8-11 ms. A cache that cannot be opened (a read-only home, a
    locked or damaged file) is passed over: the DBC is parsed as without one, and its errors are the parser's.
    """
    cache = dbc_cache_dir()
    if cache is not None:
        try:
            return cantools.database.load_file(str(Path(path).resolve()), strict=strict, cache_dir=cache)
        except Exception:  # noqa: BLE001 - the cache's own failure, or the parser's, raised again below
            pass
    return cantools.database.load_file(str(path), strict=strict)


def load_dbc(path: str | Path | None = None, required: Mapping[str, Iterable[str]] | None = None) -> RigDbc:
    """Load and validate the rig DBC (strict cantools parsing); problems become one-line ``DbcError``s."""
    dbc_path = Path(path) if path is not None else default_dbc_path()
    try:
        db = load_database(dbc_path, strict=True)
    except FileNotFoundError:
        raise DbcError(f"DBC file not found: {dbc_path}") from None
    except Exception as exc:  # cantools raises a variety of parse errors
        raise DbcError(f"cannot load DBC {dbc_path}: {exc}") from exc
    if not isinstance(db, Database):
        raise DbcError(f"{dbc_path} is not a CAN database")
    return RigDbc(db, dbc_path, required)
