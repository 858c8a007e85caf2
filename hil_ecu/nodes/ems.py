"""EMS: the hybrid control unit. Bus signals in, the offline simulator's strategy object stepped, commands out.

Slot ``ems.strategy`` completes step k-1: TEM DC power, speed, SOC and the genset's available power
become ``EmsInputs``; ``Strategy.step`` (eqs. 22-25 for ``paper``) gives the genset command.
Slot ``ems.pedal`` starts step k: the accelerator/brake pedals become a TEM torque request with the
offline simulator's pedal map (``hil_ecu.ems.pedal``: accelerator share of the TEM envelope, brake -> regeneration
first), limited by the BMS's power limits plus the genset's output. EMS_Energy carries the strategy's
``telemetry()``.

Safe state (any monitored message timed out, or the genset derated): ICE on at ``safe.safe_genset_kw``
(the eq. 22 charging level, capped at what the genset reports available) and TEM motoring power capped at
``safe.safe_tem_power_kw`` (``SafeStateParams``, calibratable); without VEH_Status the torque request is zero. Each fault is recorded once per episode
as a 3-byte DTC (see ``hil_ecu.nodes.faults``); the safe state ends when every message is valid again.

XCP (``hil_ecu.xcp.host.XcpHost``, when the rig hosts it): ``before_step`` swaps in calibrated parameters right
before each strategy step, ``after_task`` feeds the measurement RAM and the DAQ event channels after each task run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from hil_ecu.bus.dbc import RigDbc
from hil_ecu.ems import EmsInputs, EmsOutputs, Strategy
from hil_ecu.ems.pedal import pedal_map
from hil_ecu.nodes.base import MonitorEvent, Node
from hil_ecu.nodes.context import RigContext
from hil_ecu.nodes.debounce import DERATE_DEBOUNCE, PREFAILED, PREPASSED, CounterDebouncer
from hil_ecu.nodes.faults import DERATE_DTC, FTB_PERFORMANCE, NODE_DTC, FaultSpec, describe_dtc, dtc_number
from hil_ecu.nodes.history import History
from hil_ecu.plant.genset import IceMode
from hil_ecu.plant.motor import shift_gear

SAFE_GENSET_KW = 20.0
SAFE_TEM_POWER_KW = 30.0
DERATE_THRESHOLD_PCT = 99.5

MODE_OFF, MODE_IDLE, MODE_CHARGE, MODE_ELECTRIC, MODE_GENSET, MODE_BOOST, MODE_SAFE = range(7)
#: the DBC's value table of HybridMode
MODE_NAMES = ("Off", "WarmUpIdle", "WarmUpCharge", "Electric", "GensetOn", "GensetBoost", "SafeState")
RULE_MODE = {"eq22-idle": MODE_IDLE, "eq22-20kW": MODE_CHARGE, "eq23-off": MODE_ELECTRIC, "soc-high": MODE_ELECTRIC,
             "eq23-override": MODE_BOOST}
MONITORED = ("VEH_Status", "TEM_Status", "TEM_Electrical", "EG_Status", "EG_Limits", "BMS_Status", "BMS_Limits",
             "ECM_Engine")


@dataclass(frozen=True)
class SafeStateParams:
    """The safe state's set points (calibratable over XCP as ``ems.*``)."""

    safe_genset_kw: float = SAFE_GENSET_KW
    safe_tem_power_kw: float = SAFE_TEM_POWER_KW


@dataclass
class FaultRecord:
    """One detected fault episode, as the diagnostics will report it."""

    node: str
    code: str
    ftb: int
    dtc: int
    description: str
    message: str
    detected_s: float
    recovered_s: float | None = None

    @property
    def active(self) -> bool:
        return self.recovered_s is None

    def as_dict(self) -> dict[str, object]:
        return {"node": self.node, "dtc": f"0x{self.dtc:06X}", "code": f"{self.code}-{self.ftb:02X}",
                "description": self.description, "message": self.message, "detected_s": round(self.detected_s, 4),
                "recovered_s": None if self.recovered_s is None else round(self.recovered_s, 4)}


class EmsNode(Node):
    dbc_name = "EMS"
    slot_messages = {"ems.strategy": ("EMS_GensetCommand",), "ems.pedal": ("EMS_TemCommand", "EMS_Status", "EMS_Energy")}
    mode_names = MODE_NAMES

    def __init__(self, dbc: RigDbc, tick_s: float, ctx: RigContext, strategy: Strategy,
                 faults: Iterable[FaultSpec] = ()) -> None:
        super().__init__(dbc, tick_s, ctx.plant_dt_s, faults)
        self.ctx = ctx
        self.strategy = strategy
        cfg = ctx.config
        self.tem_gear = 0  # the TEM gearbox's ratio, followed with its own shift rule
        self.tem_peak_available = True
        self.brake_max_n = cfg.vehicle.mass_kg * cfg.driver.brake_max_decel_mps2
        for name in MONITORED:
            self.subscribe(name)
        self.records: History[FaultRecord] = History()  # every episode counted; the first and last ones kept
        self._cleared = 0  # records before this index were cleared by a tester (still in the run summary)
        self._open: dict[str, FaultRecord] = {}
        self._timed_out: dict[str, set[str]] = {}
        self.cmd = EmsOutputs(IceMode.OFF, 0.0, "init")
        self.p_req_kw = 0.0
        self.safe = SafeStateParams()
        self.last_inputs = EmsInputs(0.0, 0.0, 0.0, ctx.config.battery.soc_initial)
        self.genset_setpoint_kw = 0.0
        self._derate_debounce = CounterDebouncer(DERATE_DEBOUNCE)
        self.xcp: Any = None  # hil_ecu.xcp.host.XcpHost when the rig hosts an XCP slave
        self.tx["EMS_GensetCommand"].set({"IceStateRequest": int(IceMode.OFF), "GensetPowerSetpoint": 0.0})

    def slots(self) -> list[tuple[str, Callable[[float, int], None]]]:
        return [("ems.strategy", self.run_strategy), ("ems.pedal", self.pedal_task)]

    # -- faults ------------------------------------------------------------------------------------
    @property
    def safe_state(self) -> bool:
        return bool(self._open)

    def on_monitor_event(self, event: MonitorEvent) -> None:
        down = self._timed_out.setdefault(event.sender, set())
        if event.kind == "timeout":
            down.add(event.message)
            if event.sender not in self._open:
                code, text = NODE_DTC.get(event.sender, ("U0001", f"lost communication with {event.sender}"))
                self._record(event.sender, code, event.ftb, text, event.message, event.time_s)
        else:
            down.discard(event.message)
            if not down and event.sender in self._open:
                self._open.pop(event.sender).recovered_s = event.time_s

    def _record(self, key: str, code: str, ftb: int, text: str, message: str, now_s: float) -> None:
        rec = FaultRecord(key.split(":")[0], code, ftb, dtc_number(code, ftb), describe_dtc(code, ftb, text), message, now_s)
        self.records.append(rec)
        self._open[key] = rec

    def _check_derate(self, now_s: float) -> None:
        """P1A00-92 from EG_Limits' EgDerate, debounced per new frame (``hil_ecu.nodes.debounce``, DEM counter-based)."""
        lim = self._rx_by_name["EG_Limits"].fresh()
        if lim is None:
            return
        derated = self._derate_debounce.report(PREFAILED if lim["EgDerate"] < DERATE_THRESHOLD_PCT else PREPASSED)
        if derated and "EG:derate" not in self._open:
            self._record("EG:derate", DERATE_DTC[0], FTB_PERFORMANCE, DERATE_DTC[1], "EG_Limits", now_s)
        elif derated is False and "EG:derate" in self._open:
            self._open.pop("EG:derate").recovered_s = now_s

    def fault_memory(self) -> list[FaultRecord]:
        """What a tester reads: records since the last clear, plus faults still active (they re-qualify at once).

        Safe to call from a diagnostics thread: it only copies the list the rig thread appends to.
        """
        records, cleared = self.records.indexed(), self._cleared
        return [r for i, r in records if i >= cleared or r.active]

    def clear_fault_memory(self) -> None:
        """UDS 0x14 / OBD mode 04: an atomic index update, so the rig thread never sees a half-cleared list."""
        self._cleared = self.records.total

    def active_dtc(self) -> int:
        return self.records[-1].dtc if self._open and self.records else 0

    # -- control -----------------------------------------------------------------------------------
    def run_strategy(self, now_s: float, tick: int) -> None:
        self._check_derate(now_s)
        if not self.is_plant_tick(tick) or not self.ctx.tail(tick // self.plant_ticks):
            return
        tem, veh, bms, lim = (self.signals(n) for n in ("TEM_Electrical", "VEH_Status", "BMS_Status", "EG_Limits"))
        bp = self.ctx.config.battery
        p_dc = tem["TemDcPower"] if tem is not None else 0.0
        p_ice_max = lim["EgPowerLimit"] if lim is not None else 0.0
        inputs = EmsInputs(
            p_req_kw=max(p_dc, 0.0), p_recov_kw=max(-p_dc, 0.0),
            speed_kmh=veh["VehicleSpeed"] if veh is not None else 0.0,
            soc=bms["HvbSoc"] / 100.0 if bms is not None else bp.soc_initial,
            p_ice_max_kw=p_ice_max, soc_min=bp.soc_min, soc_max=bp.soc_max,
        )
        self.p_req_kw = p_dc
        if self.xcp is not None:
            self.xcp.before_step(now_s)
        self.last_inputs = inputs
        self.cmd = cmd = self.strategy.step(inputs, self.plant_dt_s)
        mode, p_set = cmd.ice_mode, cmd.p_ice_set_kw
        if self.safe_state:
            mode, p_set = IceMode.ON, min(self.safe.safe_genset_kw, p_ice_max)
        self.genset_setpoint_kw = p_set
        self.tx["EMS_GensetCommand"].set(
            {"IceStateRequest": int(mode), "GensetPowerSetpoint": p_set, "GensetHybridMode": self.hybrid_mode()})

    def hybrid_mode(self) -> int:
        if self.safe_state:
            return MODE_SAFE
        return RULE_MODE.get(self.cmd.rule, MODE_GENSET if self.cmd.ice_mode == IceMode.ON else MODE_OFF)

    def pedal_task(self, now_s: float, tick: int) -> None:
        """The EMS task's last slot of every tick: the pedal map on plant ticks, then the XCP events."""
        self.pedal_map(now_s, tick)
        if self.xcp is not None:
            self.xcp.after_task(now_s, self.is_plant_tick(tick))

    def pedal_map(self, now_s: float, tick: int) -> None:
        if not self.is_plant_tick(tick) or not self.ctx.head(tick // self.plant_ticks):
            return
        veh, lim, eg, tem = (self.signals(n) for n in ("VEH_Status", "BMS_Limits", "EG_Status", "TEM_Electrical"))
        aux = self.ctx.config.vehicle.aux_power_kw
        v = veh["VehicleSpeed"] / 3.6 if veh is not None else 0.0
        cfg = self.ctx.config
        self.tem_gear = shift_gear(cfg.tem, self.tem_gear, v)
        if tem is not None:  # the TEM's peak budget decides its envelope
            self.tem_peak_available = bool(tem["TemPeakAvailable"])
        p_charge_lim = (lim["ChargePowerLimit"] if lim is not None else 0.0) + aux
        p_eg_dc = eg["EgDcPower"] if eg is not None else 0.0
        p_dc_lim = (lim["DischargePowerLimit"] if lim is not None else 0.0) + p_eg_dc - aux
        if veh is None or not self.rx_ok("VEH_Status"):
            t_req = 0.0
        else:
            accel, brake = veh["AccelPedal"] / 100.0, veh["BrakePedal"] / 100.0
            t_req = pedal_map(cfg.tem, cfg.vehicle.wheel_radius_m, self.tem_gear, self.tem_peak_available, accel,
                              brake * self.brake_max_n, v, p_charge_lim).torque_nm
        if self.safe_state:
            p_dc_lim = min(p_dc_lim, self.safe.safe_tem_power_kw)
        mode = self.hybrid_mode()
        self.tx["EMS_TemCommand"].set({
            "TemModeRequest": 1, "EmsSafeState": 1 if self.safe_state else 0, "TemTorqueRequest": t_req,
            "TemMotorPowerLimit": max(p_dc_lim, 0.0), "TemGenPowerLimit": max(p_charge_lim, 0.0), "HybridMode": mode,
        })
        telemetry = self.strategy.telemetry()
        self.tx["EMS_Status"].set({
            "EmsHybridMode": mode, "EmsFaultActive": 1 if self._open else 0, "EmsSafeStateActive": int(self.safe_state),
            "EmsActiveDtc": self.active_dtc(), "EmsElapsedTime": now_s, "EmsPowerRequest": self.p_req_kw,
        })
        self.tx["EMS_Energy"].set({
            "EmsGenPower": telemetry.p_gen_kw, "EmsAvgPower": telemetry.p_avg_kw,
            "EmsAvgSpeed": telemetry.mean_speed_kmh, "EmsFaultCount": min(self.records.total, 255),
        })
