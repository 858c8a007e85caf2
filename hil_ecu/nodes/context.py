"""What every node of one rig shares: configuration, the drive cycle, the step count and the energy ledger."""

from __future__ import annotations

from dataclasses import dataclass, field

from hil_ecu.cycles import Cycle
from hil_ecu.plant.params import PowertrainConfig
from hil_ecu.sim.ledger import EnergyLedger

POWERTRAINS = ("series_hybrid", "conventional")


@dataclass
class RigContext:
    """``n_steps`` plant steps of ``plant_dt_s`` are simulated (None: run until stopped, e.g. ``serve``)."""

    config: PowertrainConfig
    cycle: Cycle
    powertrain: str = "series_hybrid"
    strategy_name: str = "paper"
    plant_dt_s: float = 0.1
    n_steps: int | None = None
    ledger: EnergyLedger = field(default_factory=EnergyLedger)

    def head(self, k: int) -> bool:
        """Step ``k`` starts at this plant tick (driver, pedal map, TEM limits, body)."""
        return self.n_steps is None or k < self.n_steps

    def tail(self, k: int) -> bool:
        """Step ``k - 1`` completes at this plant tick (TEM energy, strategy, genset, battery)."""
        return k >= 1 and (self.n_steps is None or k - 1 < self.n_steps)
