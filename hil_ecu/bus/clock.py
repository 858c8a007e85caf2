"""Clocks the rig runs on: simulated (deterministic lockstep) and wall (real time).

Both count integer ticks so that simulated time never drifts by float accumulation; the wall clock
additionally sleeps to each tick's deadline and measures how late it woke (the EMS task's jitter).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil_ecu.errors import ConfigError

CLOCKS = ("simulated", "wall")


class SimulatedClock:
    """Time advances only when the scheduler says so: as fast as the CPU allows, bit-reproducible."""

    kind = "simulated"

    def __init__(self, tick_s: float) -> None:
        self.tick_s = tick_s
        self.tick = 0

    def now(self) -> float:
        return self.tick * self.tick_s

    def wait_for_tick(self, tick: int) -> None:
        self.tick = tick


@dataclass
class JitterStats:
    """Period jitter |actual period − nominal| and overruns (a tick's work ending after the next deadline)."""

    period_s: float
    periods_s: list[float] = field(default_factory=list)
    lateness_s: list[float] = field(default_factory=list)
    overruns: int = 0

    def summary(self) -> dict[str, float | int]:
        if not self.periods_s:
            return {"jitter_p50_ms": 0.0, "jitter_p99_ms": 0.0, "jitter_max_ms": 0.0, "overruns": self.overruns,
                    "late_p99_ms": 0.0, "periods": 0}
        jitter = np.abs(np.asarray(self.periods_s) - self.period_s) * 1000.0
        late = np.asarray(self.lateness_s) * 1000.0
        return {
            "jitter_p50_ms": float(np.percentile(jitter, 50)),
            "jitter_p99_ms": float(np.percentile(jitter, 99)),
            "jitter_max_ms": float(jitter.max()),
            "late_p99_ms": float(np.percentile(late, 99)),
            "overruns": self.overruns,
            "periods": len(self.periods_s),
        }


class WallClock:
    """Real time from ``time.perf_counter``; ticks are absolute deadlines from the start, so late ticks
    are not carried into the next ones. Sleeps coarsely, then spins the last ``spin_s`` for precision.

    ``time_scale`` K runs simulated time K times faster than real time while the loop keeps its wall
    period ``tick_s``: each wall tick runs the K scheduler ticks (of ``tick_s`` simulated each) that fall
    into it back to back, so the EMS task still wakes every ``tick_s`` of wall time and a tester can
    capture a long trace in a fraction of its duration. Tick ``n`` is due at wall ``floor(n / K) * tick_s``;
    only the first tick of each wall period waits, and only those enter the jitter/overrun statistics,
    which therefore stay in wall time. K < 1 slows the rig down (one scheduler tick per 1/K wall ticks).
    """

    kind = "wall"

    def __init__(self, tick_s: float, spin_s: float = 0.0005, timer: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, start_at_unix: float | None = None,
                 time_scale: float = 1.0) -> None:
        if not (time_scale > 0 and math.isfinite(time_scale)):
            raise ValueError(f"time scale must be positive, got {time_scale}")
        self.tick_s = tick_s
        self.time_scale = time_scale
        self.start_at_unix = start_at_unix
        self.spin_s = spin_s
        self._timer = timer
        self._sleep = sleep
        self._t0: float | None = None
        self.tick = 0
        self.stats = JitterStats(tick_s / min(time_scale, 1.0))
        self._last_start: float | None = None
        self._last_wall_tick = -1
        self.wall_ticks = 0

    def start(self) -> None:
        """Tick 0 is now, or at ``start_at_unix`` (the shared t=0 of a split rig)."""
        if self._t0 is not None:
            return
        self._t0 = self._timer()
        if self.start_at_unix is not None:
            self._t0 += self.start_at_unix - time.time()

    def now(self) -> float:
        return self.tick * self.tick_s

    def elapsed_s(self) -> float:
        return 0.0 if self._t0 is None else self._timer() - self._t0

    def wall_tick_of(self, tick: int) -> int:
        """The wall period scheduler tick ``tick`` falls into (``tick`` itself at time scale 1)."""
        if self.time_scale == 1.0:
            return tick
        return int(math.floor(tick / self.time_scale + 1e-9))

    def wait_for_tick(self, tick: int) -> None:
        """Block until ``tick``'s deadline; records lateness and period of the tick that starts now.

        A tick in the same wall period as the previous one (time scale > 1) runs at once, unmeasured.
        """
        if self._t0 is None:
            self.start()
        assert self._t0 is not None
        wall_tick = self.wall_tick_of(tick)
        if wall_tick == self._last_wall_tick:
            self.tick = tick
            return
        self._last_wall_tick = wall_tick
        self.wall_ticks += 1
        deadline = self._t0 + wall_tick * self.tick_s
        now = self._timer()
        if self._last_start is not None and now > deadline + 1e-9:
            self.stats.overruns += 1  # previous tick's work ran past this deadline
        while True:
            remaining = deadline - now
            if remaining <= 0:
                break
            if remaining > self.spin_s:
                self._sleep(remaining - self.spin_s)
            now = self._timer()
        if self._last_start is not None:
            self.stats.periods_s.append(now - self._last_start)
        self.stats.lateness_s.append(max(now - deadline, 0.0))
        self._last_start = now
        self.tick = tick


def ticks(period_s: float, tick_s: float) -> int:
    """A period as a whole number of scheduler ticks (the DBC's cycle times are multiples of the tick)."""
    n = period_s / tick_s
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise ConfigError(f"period {period_s:g} s is not a positive multiple of the {tick_s:g} s scheduler tick")
    return max(1, int(round(n)))


def gcd_tick_s(periods_s: list[float], resolution_s: float = 0.001) -> float:
    """Largest tick dividing every period (to ``resolution_s``)."""
    units = [int(round(p / resolution_s)) for p in periods_s if p > 0]
    g = 0
    for u in units:
        g = math.gcd(g, u)
    return (g or 1) * resolution_s
