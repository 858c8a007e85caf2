"""Results as data: one record per powertrain, serialisable and comparable, plus the history frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class History:
    """Per-step channels recorded every ``save_interval`` steps."""

    columns: tuple[str, ...]
    rows: list[tuple[float, ...]] = field(default_factory=list)

    def append(self, row: tuple[float, ...]) -> None:
        self.rows.append(row)

    def to_array(self) -> np.ndarray:
        return np.asarray(self.rows, dtype=float).reshape(-1, len(self.columns))

    def to_dataframe(self):  # pandas is imported lazily: most callers only need the summary
        import pandas as pd

        return pd.DataFrame(self.to_array(), columns=list(self.columns))


@dataclass
class RunResult:
    """Summary of one powertrain on one trace."""

    powertrain: str
    cycle: str
    strategy: str | None
    distance_km: float
    duration_s: float
    fuel_l: float
    trace_miss_s: float
    soc_start: float | None = None
    soc_end: float | None = None
    ice_on_s: float = 0.0
    ice_starts: int = 0
    electric_kwh: float = 0.0  # net energy from the battery terminals (> 0 = depleted)
    fuel_l_soc_corrected: float | None = None
    balance_error: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def fuel_l_per_100km(self) -> float:
        return 100.0 * self.fuel_l / self.distance_km if self.distance_km > 0 else 0.0

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "fuel_l": round(self.fuel_l, 6),
            "fuel_l_per_100km": round(self.fuel_l_per_100km, 4),
            "distance_km": round(self.distance_km, 4),
            "trace_miss_s": round(self.trace_miss_s, 2),
        }
        if self.soc_start is not None:
            km = self.distance_km
            moved = km > 1e-3  # per-100-km figures of a run that went nowhere are undefined (null)
            d.update({
                "electric_kwh_per_100km": round(100.0 * self.electric_kwh / km, 4) if moved else None,
                "soc_start": round(self.soc_start, 5),
                "soc_end": round(self.soc_end or 0.0, 5),
                "ice_on_s": round(self.ice_on_s, 2),
                "ice_starts": self.ice_starts,
                "fuel_l_per_100km_soc_corrected": (
                    round(100.0 * (self.fuel_l_soc_corrected or 0.0) / km, 4) if moved else None),
                "energy_balance_error": self.balance_error,
            })
        d.update(self.extra)
        return d
