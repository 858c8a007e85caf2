"""Traction electric motor (TEM) with its two-ratio gearbox (Table 6, Section IV).

Torque envelope: constant torque up to base speed, constant power above; the peak power is available
for ``peak_duration_s`` (a thermal budget that refills below nominal power). Regeneration uses the same
envelope scaled by ``regen_fraction``. Losses use the constant efficiencies the paper states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hil_ecu.plant.params import TemParams

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@dataclass
class MotorState:
    gear: int = 0  # index into gear_ratios
    overload_s: float = 0.0  # seconds of the peak budget used
    torque_nm: float = 0.0
    speed_rpm: float = 0.0


class MotorPower(NamedTuple):
    """Energy flows of one step; mechanical power at the motor shaft, DC at the inverter input."""

    torque_nm: float
    speed_rpm: float
    p_wheel_kw: float
    p_mech_kw: float
    p_dc_kw: float  # > 0 drawn from the DC bus, < 0 fed back (regeneration)
    loss_motor_kw: float
    loss_gearbox_kw: float


class TractionMotor:
    def __init__(self, params: TemParams, wheel_radius_m: float, state: MotorState | None = None) -> None:
        self.p = params
        self.r = wheel_radius_m
        self.state = state or MotorState()

    def select_gear(self, speed_kmh: float) -> int:
        s = self.state
        if s.gear == 0 and speed_kmh > self.p.shift_up_kmh:
            s.gear = 1
        elif s.gear == 1 and speed_kmh < self.p.shift_down_kmh:
            s.gear = 0
        return s.gear

    def ratio(self) -> float:
        return self.p.gear_ratios[self.state.gear]

    def shaft_speed_rad_s(self, speed_mps: float) -> float:
        return speed_mps / self.r * self.ratio()

    def power_limit_kw(self) -> float:
        return self.p.peak_power_kw if self.state.overload_s < self.p.peak_duration_s else self.p.nominal_power_kw

    def max_torque_nm(self, omega_rad_s: float, power_kw: float | None = None) -> float:
        p_kw = self.power_limit_kw() if power_kw is None else power_kw
        omega_base = self.p.base_rpm / RPM_PER_RAD_S
        t_base = p_kw * 1000.0 / omega_base
        if omega_rad_s * RPM_PER_RAD_S >= self.p.max_rpm:
            return 0.0
        return t_base if omega_rad_s <= omega_base else p_kw * 1000.0 / omega_rad_s

    def max_drive_force_n(self, speed_mps: float) -> float:
        """The static peak envelope at the wheels: what a full accelerator pedal asks for."""
        omega = self.shaft_speed_rad_s(speed_mps)
        return self.max_torque_nm(omega, self.p.peak_power_kw) * self.ratio() * self.p.gearbox_eff / self.r

    def wheel_force_n(self, torque_nm: float) -> float:
        """Shaft torque to force at the wheels through the gearbox in its current ratio (losses both ways)."""
        ratio, eta = self.ratio(), self.p.gearbox_eff
        return torque_nm * ratio * eta / self.r if torque_nm >= 0.0 else torque_nm * ratio / (eta * self.r)

    def torque_request_nm(self, accel_pedal: float, regen_force_n: float, speed_mps: float) -> float:
        """Pedal map of the hybrid controller: accelerator fraction of the peak envelope, or regeneration."""
        if accel_pedal > 0.0:
            return accel_pedal * self.max_drive_force_n(speed_mps) * self.r / (self.ratio() * self.p.gearbox_eff)
        if regen_force_n > 0.0:
            return -regen_force_n * self.r * self.p.gearbox_eff / self.ratio()
        return 0.0

    def regen_force_limit_n(self, speed_mps: float, p_charge_limit_kw: float) -> float:
        """Largest braking force at the wheels the TEM can recover at this speed and DC charge limit."""
        if speed_mps * 3.6 < self.p.min_regen_speed_kmh:
            return 0.0
        omega = max(self.shaft_speed_rad_s(speed_mps), 1e-6)
        t = self.max_torque_nm(omega) * self.p.regen_fraction
        t = min(t, p_charge_limit_kw * 1000.0 / (self.p.efficiency * omega))
        return max(t, 0.0) * self.ratio() / (self.p.gearbox_eff * self.r)

    def apply(self, torque_request_nm: float, speed_mps: float, p_dc_limit_kw: float, p_charge_limit_kw: float) -> float:
        """Limit a torque request to the envelope and the DC power available; returns the force at the wheels."""
        omega = self.shaft_speed_rad_s(speed_mps)
        t_max = self.max_torque_nm(omega)
        if torque_request_nm >= 0.0:
            t = min(torque_request_nm, t_max)
            if omega > 1e-6:
                t = min(t, max(p_dc_limit_kw, 0.0) * 1000.0 * self.p.efficiency / omega)
        else:
            t = max(torque_request_nm, -t_max * self.p.regen_fraction)
            if omega > 1e-6:
                t = max(t, -max(p_charge_limit_kw, 0.0) * 1000.0 / (self.p.efficiency * omega))
        self.state.torque_nm = t
        return self.wheel_force_n(t)

    def account(self, force_wheel_n: float, speed_mid_mps: float, dt_s: float) -> MotorPower:
        """Energy flows for the force the road took, at the step's mean speed; updates the thermal budget."""
        p_wheel_kw = force_wheel_n * speed_mid_mps / 1000.0
        eta_g, eta_m = self.p.gearbox_eff, self.p.efficiency
        if p_wheel_kw >= 0.0:
            p_mech = p_wheel_kw / eta_g
            p_dc = p_mech / eta_m
        else:
            p_mech = p_wheel_kw * eta_g
            p_dc = p_mech * eta_m
        omega = self.shaft_speed_rad_s(speed_mid_mps)
        torque = p_mech * 1000.0 / omega if omega > 1e-6 else self.state.torque_nm
        s = self.state
        s.torque_nm = torque
        s.speed_rpm = omega * RPM_PER_RAD_S
        if abs(p_mech) > self.p.nominal_power_kw:
            s.overload_s = min(s.overload_s + dt_s, self.p.peak_duration_s * 2)
        else:
            s.overload_s = max(s.overload_s - dt_s * 0.5, 0.0)
        return MotorPower(torque, s.speed_rpm, p_wheel_kw, p_mech, p_dc, abs(p_dc - p_mech), abs(p_mech - p_wheel_kw))
