"""EG: the genset (1.2 TDI ICE + 50 kW generator on one shaft), commanded by EMS_GensetCommand.

Slot ``eg.step`` completes step k-1 with the command the EMS just sent. A derate fault
(``eg:derate=50%@900``) limits the genset to that fraction of its rated power and says so in EG_Limits.
Without a valid command the genset keeps its last one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from hil_ecu.bus.dbc import RigDbc
from hil_ecu.nodes.base import Node
from hil_ecu.nodes.context import RigContext
from hil_ecu.nodes.faults import FaultSpec
from hil_ecu.plant.genset import Genset, GensetPower, IceMode

EG_OFF, EG_IDLE, EG_GENERATING, EG_DERATED = 0, 2, 3, 4


class GensetNode(Node):
    dbc_name = "EG"

    def __init__(self, dbc: RigDbc, tick_s: float, ctx: RigContext, faults: Iterable[FaultSpec] = ()) -> None:
        super().__init__(dbc, tick_s, ctx.plant_dt_s, faults)
        self.ctx = ctx
        cfg = ctx.config
        self.genset = Genset(cfg.ice, cfg.eg, cfg.fuel)
        self.subscribe("EMS_GensetCommand")
        self.fuel_l = 0.0
        self.ice_on_s = 0.0
        self.mode, self.p_set_kw = IceMode.OFF, 0.0
        self._publish(GensetPower(IceMode.OFF, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))

    def slots(self) -> list[tuple[str, Callable[[float, int], None]]]:
        return [("eg.step", self.step_genset)]

    def _publish(self, gp: GensetPower) -> None:
        s = self.genset.state
        derated = s.derate < 1.0
        state = EG_OFF if gp.mode == IceMode.OFF else (EG_IDLE if gp.mode == IceMode.IDLE else EG_GENERATING)
        voltage = self.ctx.config.battery.nominal_voltage_v
        self.tx["EG_Status"].set({
            "EgState": EG_DERATED if derated and state == EG_GENERATING else state, "EgDcPower": gp.p_dc_kw,
            "EgDcCurrent": gp.p_dc_kw * 1000.0 / voltage, "EgSpeed": gp.speed_rpm,
        })
        omega = gp.speed_rpm * 2.0 * 3.141592653589793 / 60.0
        self.tx["EG_Limits"].set({
            "EgPowerLimit": self.genset.max_power_kw(), "EgDerate": s.derate * 100.0, "IceCoolantTemp": s.coolant_c,
            "EgTorque": -gp.p_dc_kw * 1000.0 / omega if omega > 0 else 0.0,
        })

    def step_genset(self, now_s: float, tick: int) -> None:
        derate = next((f.value for f in self.active_faults(now_s) if f.kind == "derate"), None) if self.faults else None
        self.genset.state.derate = 1.0 if derate is None else float(derate)
        cmd = self._rx_by_name["EMS_GensetCommand"].fresh() if self.rx_ok("EMS_GensetCommand") else None
        if cmd is not None:  # a new command frame (without one the genset keeps its last command)
            state = int(cmd["IceStateRequest"])
            self.mode = IceMode(state) if state in (0, 1, 2) else IceMode.OFF
            self.p_set_kw = cmd["GensetPowerSetpoint"]
        if not self.is_plant_tick(tick) or not self.ctx.tail(tick // self.plant_ticks):
            if derate is not None or self.genset.state.derate != 1.0:
                self.tx["EG_Limits"].set({"EgPowerLimit": self.genset.max_power_kw(),
                                                     "EgDerate": self.genset.state.derate * 100.0})
            return
        dt, led = self.plant_dt_s, self.ctx.ledger
        gp = self.genset.step(self.mode, self.p_set_kw, dt)
        fuel_step_l = gp.fuel_lph * dt / 3600.0
        self.fuel_l += fuel_step_l
        led.book_genset(fuel_step_l, self.genset.kwh_per_l, gp.p_ice_kw, gp.p_dc_kw, dt)
        if gp.mode != IceMode.OFF:
            self.ice_on_s += dt
        self._publish(gp)

    def result(self) -> dict[str, float]:
        return {"fuel_l": self.fuel_l, "ice_on_s": self.ice_on_s, "ice_starts": self.genset.state.starts}
