"""A driver following a speed trace: feed-forward from road load and the trace's acceleration,
plus PI on the speed error. Output is pedal positions, as a real driver's would be on the bus."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from hil_ecu.plant.params import DriverParams, VehicleParams


@dataclass
class DriverState:
    integral_m: float = 0.0  # integral of speed error, m
    miss_s: float = 0.0  # time spent outside the trace tolerance


class DriverOutput(NamedTuple):
    f_request_n: float  # total longitudinal force wanted at the wheels (negative = braking)
    accel_pedal: float  # 0..1, fraction of the powertrain's available drive force
    brake_pedal: float  # 0..1, fraction of the maximum brake force


class Driver:
    """PI + feed-forward speed follower; reports trace misses instead of failing."""

    def __init__(self, params: DriverParams, vehicle: VehicleParams, state: DriverState | None = None) -> None:
        self.p = params
        self.v = vehicle
        self.state = state or DriverState()

    @property
    def brake_max_n(self) -> float:
        return self.v.mass_kg * self.p.brake_max_decel_mps2

    def step(
        self,
        target_now_mps: float,
        target_next_mps: float,
        speed_mps: float,
        f_resistance_n: float,
        f_drive_max_n: float,
        dt_s: float,
    ) -> DriverOutput:
        s = self.state
        error = target_now_mps - speed_mps
        if abs(error) * 3.6 > self.p.miss_tolerance_kmh:
            s.miss_s += dt_s
        ff = self.v.mass_kg * (target_next_mps - target_now_mps) / dt_s + f_resistance_n
        if target_next_mps <= 0.0 and speed_mps <= 0.05:
            s.integral_m = 0.0
            f = -self.brake_max_n * 0.3  # hold at rest
        else:
            f = ff + self.p.kp_n_per_mps * error + self.p.ki_n_per_m * s.integral_m
        f_drive_max = max(f_drive_max_n, 1.0)
        accel = min(max(f / f_drive_max, 0.0), 1.0)
        brake = min(max(-f / self.brake_max_n, 0.0), 1.0)
        # anti-windup: integrate only while the request is not saturated
        if (0.0 < accel < 1.0) or (0.0 < brake < 1.0) or (accel == 0.0 and brake == 0.0):
            s.integral_m += error * dt_s
        return DriverOutput(f, accel, brake)
