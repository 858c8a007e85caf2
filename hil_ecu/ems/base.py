"""The energy-management interface: pure inputs -> outputs with explicit state, no I/O, no clock.

The same strategy object runs in the offline simulator and as the hybrid controller's task on the
CAN bus; the caller supplies the time step. Powers in kW, speed in km/h, SOC as a fraction.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

from hil_ecu.plant.genset import IceMode


class EmsInputs(NamedTuple):
    p_req_kw: float  # DC power the TEM is drawing for traction (>= 0)
    p_recov_kw: float  # DC power the TEM is recovering by regeneration (>= 0)
    speed_kmh: float
    soc: float  # 0..1
    p_ice_max_kw: float = 55.0  # what the genset reports it can deliver now
    soc_min: float = 0.30
    soc_max: float = 0.80


class EmsOutputs(NamedTuple):
    ice_mode: IceMode
    p_ice_set_kw: float  # mechanical set point for the genset's ICE
    rule: str  # which rule (equation) decided this step


class Strategy(Protocol):
    """A supervisory controller: ``step`` is its whole behaviour, ``state`` its whole memory."""

    name: str

    def reset(self) -> None: ...

    def step(self, inputs: EmsInputs, dt_s: float) -> EmsOutputs: ...
