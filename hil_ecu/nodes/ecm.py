"""ECM: the engine control module the diagnostics query.

Hybrid: the 1.2 TDI of the genset. The genset's physics runs in the EG node; the ECM reports the engine
values from what the bus carries (EG_Status speed and DC power, EG_Limits coolant) through the same fuel
model (``Genset.fuel_lph`` on its operating line, plus the fuel of each start it sees). Conventional: the 2.0 TDI with its six-speed DSG is stepped here; slot
``ecm.main`` completes step k-1 (energy and fuel at the step's mean speed) and starts step k (pedal ->
engine torque in the gear for this speed; ECM_Engine carries torque and gear to VEH).

It implements ``hil_ecu.diag.source.MeasurementSource``: ``snapshot()`` gives the values the OBD/UDS servers
serve, ``dtcs()`` the EMS's fault memory as seen on the bus (EMS_Status) or shared in one process.

The module voltage is the 12 V net's (``hil_ecu.plant.lv_net``), stepped here each plant step: charged by the
hybrid's DC-DC converter while VEH_Status says the ignition is on (taken as off while VEH_Status is missing), by the conventional car's alternator while
its engine turns. The fuel level is the tank's: ``FUEL_TANK_L`` filled to ``FUEL_LEVEL_START_PCT`` at the start,
less the fuel this ECM has counted.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from hil_ecu.bus.dbc import RigDbc
from hil_ecu.nodes.base import Node
from hil_ecu.nodes.context import RigContext
from hil_ecu.nodes.debounce import BUS_DTC_DEBOUNCE, PREFAILED, CounterDebouncer
from hil_ecu.nodes.faults import FaultSpec
from hil_ecu.plant.conventional import ConventionalPowertrain
from hil_ecu.plant.genset import Genset, IceMode
from hil_ecu.plant.lv_net import LvNet

ICE_OFF, ICE_IDLE, ICE_RUNNING = 0, 2, 3
EG_STATE_IDLE = 2
CLUTCH_CLOSED = 2
IGNITION_ON = 2  # VEH_Status Ignition "On" (the DBC's value table)
FUEL_TANK_L = 45.0  # usable tank of the genset's ICE / the conventional car
FUEL_LEVEL_START_PCT = 60.0  # the level at the start of a run
AMBIENT_C = 20.0  # the plant's ambient (its coolant cools towards it; VEH_Road carries the same)
MAX_STORED_DTCS = 64  # distinct DTCs the ECM keeps from EMS_Status (its own fault memory when the EMS is remote)


class EcmNode(Node):
    dbc_name = "ECM"

    def __init__(self, dbc: RigDbc, tick_s: float, ctx: RigContext, faults: Iterable[FaultSpec] = ()) -> None:
        super().__init__(dbc, tick_s, ctx.plant_dt_s, faults)
        self.ctx = ctx
        cfg = ctx.config
        self.hybrid = ctx.powertrain == "series_hybrid"
        self.subscribe("VEH_Status")
        self.subscribe("EMS_Status", monitored=False)
        if self.hybrid:
            self.subscribe("EG_Status")
            self.subscribe("EG_Limits")
            self.ref_torque_nm = cfg.ice.max_torque_nm
            self.genset_model = Genset(cfg.ice, cfg.eg, cfg.fuel)
            self._was_running = False
        else:
            self.engine = ConventionalPowertrain(cfg.conventional, cfg.fuel, cfg.vehicle.wheel_radius_m)
            self.ref_torque_nm = cfg.conventional.max_torque_nm
        self.f_drive_n = 0.0
        self.v_prev_mps = 0.0
        self.fuel_l = 0.0
        self.run_time_s = 0.0
        self._lock = threading.Lock()
        self._snapshot: dict[str, float] = {}
        self._dtc_numbers: list[int] = []
        self._dtc_debounce = CounterDebouncer(BUS_DTC_DEBOUNCE)
        self._dtc_candidate = 0
        self.dtc_provider: Callable[[], Sequence[Any]] | None = None
        self.clear_hook: Callable[[], None] | None = None
        self.lv_net = LvNet()
        self._report(0.0, 0.0, 0.0, 0.0, 0.0, 0, cfg.ice.idle_rpm if self.hybrid else cfg.conventional.idle_rpm, 20.0,
                     dt_s=0.0)

    def slots(self) -> list[tuple[str, Callable[[float, int], None]]]:
        return [("ecm.main", self.step_engine)]

    def _speed_mps(self) -> float:
        sig = self.signals("VEH_Status")
        return sig["VehicleSpeed"] / 3.6 if sig is not None else self.v_prev_mps

    def _charging(self, rpm: float) -> bool:
        """The 12 V charger runs: the hybrid's DC-DC with the ignition on, the conventional alternator with the engine."""
        if not self.hybrid:
            return rpm > 0.0
        veh = self.signals("VEH_Status")
        return veh is not None and self.rx_ok("VEH_Status") and int(veh["Ignition"]) == IGNITION_ON

    def _report(self, rpm: float, torque_nm: float, p_kw: float, fuel_lph: float, load_pct: float, gear: int,
                idle_rpm: float, coolant_c: float, state: int = ICE_OFF, dt_s: float | None = None) -> None:
        veh = self.signals("VEH_Status")
        volts = self.lv_net.step(self._charging(rpm), self.plant_dt_s if dt_s is None else dt_s).voltage_v
        fuel_level = max(FUEL_LEVEL_START_PCT - 100.0 * self.fuel_l / FUEL_TANK_L, 0.0)
        self.tx["ECM_Engine"].set({
            "IceState": state, "EngineSpeed": rpm, "EngineTorque": torque_nm, "GearActual": gear,
            "EngineLoad": load_pct, "ClutchState": CLUTCH_CLOSED if gear else 0,
        })
        self.tx["ECM_Engine2"].set({"CoolantTemp": coolant_c, "FuelRate": fuel_lph, "IcePower": p_kw,
                                              "FuelUsed": self.fuel_l})
        pedal = veh["AccelPedal"] if veh is not None else 0.0
        self.tx["ECM_Engine3"].set({
            "EngineRefTorque": self.ref_torque_nm, "ActualTorquePct": 100.0 * torque_nm / self.ref_torque_nm,
            "DriverDemandTorquePct": pedal if not self.hybrid else 100.0 * torque_nm / self.ref_torque_nm,
            "ControlModuleVoltage": volts, "AmbientAirTemp": AMBIENT_C, "ThrottlePosition": min(load_pct, 100.0),
        })
        with self._lock:
            self._snapshot = {
                "engine_speed_rpm": rpm, "engine_torque_nm": torque_nm, "engine_ref_torque_nm": self.ref_torque_nm,
                "engine_load_pct": load_pct, "engine_run_time_s": self.run_time_s, "fuel_rate_lph": fuel_lph,
                "coolant_temp_c": coolant_c, "vehicle_speed_kmh": self._speed_mps() * 3.6, "accel_pedal_pct": pedal,
                "throttle_pct": min(load_pct, 100.0), "driver_demand_torque_pct": 100.0 * torque_nm / self.ref_torque_nm,
                "battery_voltage_v": volts, "ambient_temp_c": AMBIENT_C, "ice_on": 1.0 if state else 0.0,
                "fuel_level_pct": fuel_level,
                "genset_power_kw": p_kw if self.hybrid else 0.0,
            }
        self._learn_dtc()

    def _learn_dtc(self) -> None:
        """Store the EMS's active DTC from EMS_Status (unprotected) once the same DTC came in 3 new frames in a row
        (``BUS_DTC_DEBOUNCE``, DEM counter-based): a single corrupted or foreign frame is not a fault."""
        active = self._rx_by_name["EMS_Status"].fresh()
        if active is None:
            return
        number = int(active["EmsActiveDtc"])
        if number != self._dtc_candidate:
            self._dtc_candidate = number
            self._dtc_debounce.reset()
        if not number or not self._dtc_debounce.report(PREFAILED):
            return
        if number not in self._dtc_numbers and len(self._dtc_numbers) < MAX_STORED_DTCS:
            with self._lock:
                self._dtc_numbers.append(number)

    def step_engine(self, now_s: float, tick: int) -> None:
        if not self.is_plant_tick(tick):
            return
        if self.hybrid:
            self._step_hybrid()
        else:
            self._step_conventional(tick // self.plant_ticks)

    def _step_hybrid(self) -> None:
        eg, lim = self.signals("EG_Status"), self.signals("EG_Limits")
        if eg is None:
            return
        cfg, dt = self.ctx.config, self.plant_dt_s
        rpm = eg["EgSpeed"]
        running = int(eg["EgState"]) != ICE_OFF
        p_ice = max(eg["EgDcPower"], 0.0) / cfg.eg.efficiency
        mode = IceMode.OFF if not running else (IceMode.IDLE if int(eg["EgState"]) == EG_STATE_IDLE else IceMode.ON)
        fuel = self.genset_model.fuel_lph(mode, p_ice)
        self.fuel_l += fuel * dt / 3600.0 + (self.genset_model.engine.start_fuel_l if running and not self._was_running
                                             else 0.0)
        self._was_running = running
        if running:
            self.run_time_s += dt
        omega = rpm * 2.0 * math.pi / 60.0
        torque = p_ice * 1000.0 / omega if omega > 0 else 0.0
        load = 100.0 * torque / cfg.ice.max_torque_nm
        coolant = lim["IceCoolantTemp"] if lim is not None else 20.0
        state = ICE_OFF if not running else (ICE_IDLE if int(eg["EgState"]) == EG_STATE_IDLE else ICE_RUNNING)
        self._report(rpm, torque, p_ice, fuel, load, 0, cfg.ice.idle_rpm, coolant, state)

    def _step_conventional(self, k: int) -> None:
        ctx, dt, engine = self.ctx, self.plant_dt_s, self.engine
        v = self._speed_mps()
        if ctx.tail(k):
            led = ctx.ledger
            ep = engine.account(self.f_drive_n, 0.5 * (self.v_prev_mps + v), dt)
            fuel_step_l = ep.fuel_lph * dt / 3600.0
            self.fuel_l += fuel_step_l
            led.book_conventional(fuel_step_l, engine.kwh_per_l, ep.p_engine_kw, ep.p_wheel_kw, dt)
            self.run_time_s += dt
            self._last = ep
        if ctx.head(k):
            veh = self.signals("VEH_Status")
            accel = veh["AccelPedal"] / 100.0 if veh is not None and self.rx_ok("VEH_Status") else 0.0
            self.f_drive_n = engine.apply(accel, v)
            self.v_prev_mps = v
            gear = engine.state.gear
            torque_cmd = self.f_drive_n * engine.r / (engine.overall_ratio(gear) * engine.p.driveline_eff)
            rpm = engine.engine_rpm(v, gear)
            load = 100.0 * torque_cmd / max(engine.full_load_torque_nm(rpm), 1.0)
            ep = getattr(self, "_last", None)
            self._report(rpm, torque_cmd, ep.p_engine_kw if ep else 0.0, ep.fuel_lph if ep else 0.0, load, gear,
                         engine.p.idle_rpm, engine.state.coolant_c, ICE_RUNNING)

    # -- MeasurementSource -----------------------------------------------------------------------
    def snapshot(self) -> Mapping[str, float]:
        with self._lock:
            return dict(self._snapshot)

    def dtcs(self) -> Sequence[Any]:
        from hil_ecu.diag.source import Dtc
        from hil_ecu.nodes.faults import dtc_ecu

        if self.dtc_provider is not None:
            return tuple(self.dtc_provider())
        with self._lock:
            return tuple(Dtc(number=n, ecu=dtc_ecu(n)) for n in self._dtc_numbers)

    def clear_dtcs(self) -> None:
        with self._lock:
            self._dtc_numbers.clear()
        if self.clear_hook is not None:
            self.clear_hook()

    def result(self) -> dict[str, float]:
        return {"fuel_l": self.fuel_l} if not self.hybrid else {"ecm_fuel_l": self.fuel_l}
