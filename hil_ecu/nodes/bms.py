"""BMS: the 20 kWh / 370 V battery. Its terminal power is what the DC link needs: TEM draw plus auxiliaries
minus the genset's output, both read from the bus (TEM_Electrical, EG_Status).

Slot ``bms.step`` completes step k-1 and publishes SOC, voltage, current and the charge/discharge power
limits the EMS's pedal map of step k uses.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from hil_ecu.bus.dbc import RigDbc
from hil_ecu.nodes.base import Node
from hil_ecu.nodes.context import RigContext
from hil_ecu.nodes.faults import FaultSpec
from hil_ecu.plant.battery import Battery

BMS_READY, CONTACTOR_CLOSED = 3, 2
CELLS_IN_SERIES = 100


class BmsNode(Node):
    dbc_name = "BMS"

    def __init__(self, dbc: RigDbc, tick_s: float, ctx: RigContext, faults: Iterable[FaultSpec] = ()) -> None:
        super().__init__(dbc, tick_s, ctx.plant_dt_s, faults)
        self.ctx = ctx
        self.battery = Battery(ctx.config.battery)
        self.soc_start = self.battery.state.soc
        self.subscribe("TEM_Electrical")
        self.subscribe("EG_Status")
        self._publish(0.0)

    def slots(self) -> list[tuple[str, Callable[[float, int], None]]]:
        return [("bms.step", self.step_battery)]

    def _publish(self, p_terminal_kw: float) -> None:
        b, s = self.battery, self.battery.state
        self.tx["BMS_Status"].set({
            "BmsState": BMS_READY, "HvbVoltage": s.voltage_v, "HvbCurrent": s.current_a, "HvbSoc": s.soc * 100.0,
            "ContactorState": CONTACTOR_CLOSED,
        })
        self.tx["BMS_Limits"].set({
            "DischargePowerLimit": b.discharge_limit_kw(), "ChargePowerLimit": b.charge_limit_kw(), "HvbPower": p_terminal_kw,
        })
        cell_v = s.voltage_v / CELLS_IN_SERIES
        self.tx["BMS_Cells"].set({
            "CellTempMax": 27.0, "CellTempMin": 25.0, "CellVoltageMax": cell_v + 0.005, "CellVoltageMin": cell_v - 0.005,
            "EnergyAvailable": max(s.soc - b.p.soc_min, 0.0) * b.p.capacity_kwh, "HvbSoh": 100.0,
        })

    def step_battery(self, now_s: float, tick: int) -> None:
        if not self.is_plant_tick(tick) or not self.ctx.tail(tick // self.plant_ticks):
            return
        tem, eg = self.signals("TEM_Electrical"), self.signals("EG_Status")
        p_tem = tem["TemDcPower"] if tem is not None else 0.0
        p_eg = eg["EgDcPower"] if eg is not None else 0.0
        dt, led = self.plant_dt_s, self.ctx.ledger
        bpw = self.battery.step(p_tem + self.ctx.config.vehicle.aux_power_kw - p_eg, dt)
        led.batt_chem_out += bpw.p_chem_kw * dt
        led.batt_terminal_out += bpw.p_terminal_kw * dt
        led.loss_batt += bpw.loss_kw * dt
        self._publish(bpw.p_terminal_kw)

    def result(self) -> dict[str, float]:
        return {"soc_start": self.soc_start, "soc_end": self.battery.state.soc}
