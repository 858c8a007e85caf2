"""Samples -> one row per period: per-period means, power from instantaneous products, distance.

The accumulator keeps only per-period sums and counts, so a log of any length is profiled in memory
proportional to its duration in periods. Power is averaged from per-sample torque x angular speed
(the mean of the products, not the product of the means), since torque and speed co-vary within a period.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from hil_ecu.errors import LogFormatError
from hil_ecu.logs.mapping import FUEL, GRADE, RPM, SPEED, TORQUE

POWER = "power_kw"
DISTANCE = "distance_km"
KW_PER_NM_RPM = 2 * math.pi / 60 / 1000


def power_kw(torque_nm: np.ndarray, rpm: np.ndarray) -> np.ndarray:
    return torque_nm * rpm * KW_PER_NM_RPM


class PeriodAccumulator:
    """Sums and counts of samples per period, keyed by column; time is seconds from the profile start."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.sums: dict[str, np.ndarray] = {}
        self.counts: dict[str, np.ndarray] = {}
        self.end_s = 0.0

    def add(self, column: str, time_s: np.ndarray, values: np.ndarray) -> None:
        self.add_columns(time_s, {column: values})

    def add_columns(self, time_s: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        """Samples of several columns taken at the same ``time_s``; non-finite samples are left out.

        The period of each sample and the counts per period are computed once for all columns that
        have no missing samples, which is the common case (all signals of one message).
        """
        finite_t = np.isfinite(time_s)
        all_t = bool(finite_t.all())
        shared: tuple[np.ndarray, np.ndarray] | None = None
        for column, values in columns.items():
            keep = np.isfinite(values)
            if all_t and bool(keep.all()):
                if shared is None:
                    shared = self._binned(time_s)
                bins, counts = shared
            else:
                keep &= finite_t
                values = values[keep]
                bins, counts = self._binned(time_s[keep])
            self._accumulate(column, bins, counts, np.bincount(bins, weights=values, minlength=counts.size))

    def _binned(self, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Period index of each sample and the number of samples per period."""
        if time_s.size == 0:
            return np.zeros(0, np.int64), np.zeros(0)
        bins = np.floor(time_s / self.period_s).astype(np.int64)
        if int(bins.min()) < 0:
            if int(bins.min()) < -1:
                raise LogFormatError(f"timestamps run backwards by {-float(time_s.min()):.3f} s")
            np.maximum(bins, 0, out=bins)
        self.end_s = max(self.end_s, float(time_s.max()))
        return bins, np.bincount(bins).astype(np.float64)

    def _accumulate(self, column: str, bins: np.ndarray, counts: np.ndarray, sums: np.ndarray) -> None:
        for store, new in ((self.sums, sums), (self.counts, counts)):
            old = store.get(column)
            if old is None:
                store[column] = new.copy() if new is counts else new
            else:
                if old.size < new.size:
                    old = np.pad(old, (0, new.size - old.size))
                old[: new.size] += new
                store[column] = old

    def merge(self, other: PeriodAccumulator) -> None:
        """Add the sums and counts of ``other`` (same period, same time base), e.g. from another range."""
        for column in other.counts:
            self._accumulate(column, np.zeros(0, np.int64), other.counts[column], other.sums[column])
        self.end_s = max(self.end_s, other.end_s)

    @property
    def periods(self) -> int:
        return max((a.size for a in self.counts.values()), default=0)

    def means(self, column: str, periods: int) -> np.ndarray:
        sums = np.pad(self.sums.get(column, np.zeros(0)), (0, periods - self.sums.get(column, np.zeros(0)).size))
        counts = np.pad(self.counts.get(column, np.zeros(0)), (0, periods - self.counts.get(column, np.zeros(0)).size))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(counts > 0, sums / np.where(counts > 0, counts, 1), np.nan)


def fill_short_gaps(values: np.ndarray, max_gap: int) -> np.ndarray:
    """Linear interpolation across interior runs of at most ``max_gap`` empty periods; longer gaps stay empty."""
    out = values.copy()
    known = np.flatnonzero(np.isfinite(values))
    if known.size < 2 or max_gap <= 0:
        return out
    for a, b in zip(known[:-1], known[1:], strict=True):
        if 1 < b - a <= max_gap + 1:
            out[a + 1 : b] = np.interp(np.arange(a + 1, b), [a, b], [values[a], values[b]])
    return out


def to_frame(acc: PeriodAccumulator, columns: list[str], max_gap_s: float) -> pd.DataFrame:
    """The profile table: ``time_s`` first, then speed, rpm, torque, power, distance, grade and extras."""
    periods = acc.periods
    max_gap = int(round(max_gap_s / acc.period_s))
    table: dict[str, np.ndarray] = {"time_s": np.arange(periods) * acc.period_s}
    for column in (SPEED, RPM, TORQUE, POWER):
        table[column] = fill_short_gaps(acc.means(column, periods), max_gap)
    speed = table[SPEED]
    table[DISTANCE] = np.cumsum(np.where(np.isfinite(speed), speed, 0.0)) * acc.period_s / 3600.0
    for column in [*columns, *(c for c in (FUEL,) if c in acc.counts and c not in columns)]:
        if column not in table:
            table[column] = fill_short_gaps(acc.means(column, periods), max_gap)
    order = ["time_s", SPEED, RPM, TORQUE, POWER, DISTANCE] + ([GRADE] if GRADE in table else [])
    order += [c for c in table if c not in order]
    return pd.DataFrame({c: table[c] for c in order})
