"""The genset: the 1.2 TDI ICE (Table 6, Fig. 18) driving the electric generator (EG) on one shaft."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from hil_ecu.plant.fuel import fuel_rate_lph
from hil_ecu.plant.params import EgParams, FuelParams, IceParams


class IceMode(IntEnum):
    """Engine states the hybrid controller commands (value table in the DBC)."""

    OFF = 0
    IDLE = 1  # running, no load (eq. 22 warm-up)
    ON = 2  # driving the generator at a power set point


@dataclass
class GensetState:
    mode: IceMode = IceMode.OFF
    p_ice_kw: float = 0.0
    speed_rpm: float = 0.0
    coolant_c: float = 20.0
    run_time_s: float = 0.0
    starts: int = 0
    derate: float = 1.0  # fraction of rated power available (fault injection)


class GensetPower(NamedTuple):
    mode: IceMode
    p_ice_kw: float  # mechanical, crankshaft
    p_dc_kw: float  # electrical, into the DC bus
    fuel_lph: float
    speed_rpm: float
    torque_nm: float
    loss_eg_kw: float


class Genset:
    def __init__(self, ice: IceParams, eg: EgParams, fuel: FuelParams, state: GensetState | None = None) -> None:
        self.ice = ice
        self.eg = eg
        self.fuel = fuel
        self.state = state or GensetState()
        curve = np.asarray(ice.torque_curve, dtype=float)
        self._curve_rpm = curve[:, 0]
        self._curve_nm = curve[:, 1]
        # economy line as a table: power available with 15 % reserve at each 50 rpm step (monotonic)
        self._op_rpm = [float(r) for r in np.arange(1200.0, ice.max_power_rpm + 1.0, 50.0)]
        self._op_kw = [0.85 * self.full_load_power_kw(r) for r in self._op_rpm]

    def full_load_torque_nm(self, rpm: float) -> float:
        return float(np.interp(rpm, self._curve_rpm, self._curve_nm))

    def full_load_power_kw(self, rpm: float) -> float:
        return self.full_load_torque_nm(rpm) * rpm * 2.0 * math.pi / 60.0 / 1000.0

    def max_power_kw(self) -> float:
        """Mechanical power the genset can deliver: ICE rating, EG rating (as electrical output), derating."""
        return min(self.ice.max_power_kw, self.eg.nominal_power_kw / self.eg.efficiency) * self.state.derate

    def operating_rpm(self, p_kw: float) -> float:
        """Lowest speed with 15 % torque reserve that delivers ``p_kw`` (the ICE's economy line)."""
        if p_kw <= 0:
            return self.ice.idle_rpm
        i = bisect.bisect_left(self._op_kw, p_kw)
        return self._op_rpm[i] if i < len(self._op_rpm) else self.ice.max_power_rpm

    def step(self, mode: IceMode, p_set_kw: float, dt_s: float) -> GensetPower:
        s = self.state
        if mode != IceMode.OFF and s.mode == IceMode.OFF:
            s.starts += 1
        s.mode = mode if type(mode) is IceMode else IceMode(mode)
        if s.mode == IceMode.ON:
            p_ice = min(max(p_set_kw, 0.0), self.max_power_kw())
            rpm = self.operating_rpm(p_ice)
        elif s.mode == IceMode.IDLE:
            p_ice, rpm = 0.0, self.ice.idle_rpm
        else:
            p_ice, rpm = 0.0, 0.0
        running = s.mode != IceMode.OFF
        fuel = fuel_rate_lph(self.fuel, running, p_ice, rpm)
        p_dc = p_ice * self.eg.efficiency
        s.p_ice_kw, s.speed_rpm = p_ice, rpm
        if running:
            s.run_time_s += dt_s
            # first-order warm-up towards 90 °C, faster under load
            tau_s = 300.0 if p_ice > 0 else 900.0
            s.coolant_c += (90.0 - s.coolant_c) * min(dt_s / tau_s, 1.0)
        else:
            s.coolant_c += (20.0 - s.coolant_c) * min(dt_s / 3600.0, 1.0)
        torque = p_ice * 1000.0 / (rpm * 2 * math.pi / 60.0) if rpm > 0 else 0.0
        return GensetPower(s.mode, p_ice, p_dc, fuel, rpm, torque, p_ice - p_dc)
