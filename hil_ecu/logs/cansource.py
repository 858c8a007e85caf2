"""A CAN log as a source of profile samples: its frames decoded through the DBC into per-period sums.

A large candump log is cut into line-aligned byte ranges decoded side by side in forked workers
(``parallel.py``), each returning mergeable per-period sums. Besides samples, a read reports what a user
must know about the log: garbage lines, timestamps that go backwards (counted, the largest step kept),
frames before the start of the recording, and — when a mapped message never appears — which IDs the log
does have, so a wrong DBC is named as such.

One module (about 300 lines): the per-period sums, their merge and the report of the log's problems are one
reading of the log; the parse kernels live in :mod:`hil_ecu.logs.candump`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_ecu.errors import DbcError, HilEcuError, LogFormatError
from hil_ecu.logs.candump import CandumpStats
from hil_ecu.logs.canreaders import ReadReport, read_can
from hil_ecu.logs.fastdecode import MessageDecoder
from hil_ecu.logs.formats import LogFormat
from hil_ecu.logs.mapping import REQUIRED, CanSource, resolve_can
from hil_ecu.logs.parallel import SharedProgress, can_fork, line_ranges, map_forked, usable_cores
from hil_ecu.logs.periods import PeriodAccumulator, TooManyRows, seconds
from hil_ecu.logs.profile import POWER, RPM, TORQUE, power_kw

#: Below this a log converts in a few tens of milliseconds and forking would not pay.
PARALLEL_MIN_BYTES = 16 * 1024 * 1024
_PROBE_BYTES = 64 * 1024


def load_log_dbc(path: Path | None) -> tuple[Any, str]:
    """The DBC to decode logs with (default: the shipped one, found from any folder) and its file name."""
    from hil_ecu.bus.dbc import default_dbc_path, load_database

    path = Path(path) if path is not None else default_dbc_path()
    if not path.is_file():
        raise DbcError(f"DBC {path} not found; pass --dbc FILE")
    try:
        db = load_database(path, strict=False)
    except Exception as exc:  # cantools raises parser-specific types
        raise DbcError(f"{path.name}: cannot load DBC: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") \
            from None
    return db, path.name


class CanPlan:
    """Which messages to decode for which profile columns, and their decoders (built once per convert)."""

    def __init__(self, db: Any, dbc_name: str, signals: dict[str, str]) -> None:
        self.db, self.dbc_name = db, dbc_name
        self.sources: dict[str, CanSource] = resolve_can(db, signals, dbc_name)
        self.explicit = set(signals)
        self.by_message: dict[int, list[CanSource]] = {}
        for src in self.sources.values():
            self.by_message.setdefault(src.message.frame_id, []).append(src)
        try:
            self.decoders = {mid: MessageDecoder(srcs[0].message, sorted({s.signal.name for s in srcs}))
                             for mid, srcs in self.by_message.items()}
        except DbcError as exc:
            raise DbcError(f"{dbc_name}: {exc}") from None
        self.holds_rpm = RPM in self.sources and TORQUE in self.sources and \
            self.sources[RPM].message.frame_id != self.sources[TORQUE].message.frame_id


@dataclass
class TimeOrder:
    """How the decoded frames' timestamps run, in file order: steps back and the time span."""

    first_s: float = math.nan
    last_s: float = math.nan  # of the last frame in the file
    max_s: float = -math.inf
    back_steps: int = 0
    max_back_s: float = 0.0

    def add(self, ts: np.ndarray) -> None:
        if ts.size == 0:
            return
        if math.isnan(self.first_s):
            self.first_s = float(ts[0])
        elif ts[0] < self.last_s:
            self._back(1, self.last_s - float(ts[0]))
        steps = np.diff(ts)
        back = steps < 0
        if back.any():
            self._back(int(back.sum()), float(-steps[back].min()))
        self.last_s = float(ts[-1])
        self.max_s = max(self.max_s, float(ts.max()))

    def _back(self, count: int, step_s: float) -> None:
        self.back_steps += count
        self.max_back_s = max(self.max_back_s, step_s)

    def merge(self, later: TimeOrder) -> None:
        if math.isnan(later.first_s):
            return
        if math.isnan(self.first_s):
            self.first_s = later.first_s
        elif later.first_s < self.last_s:
            self._back(1, self.last_s - later.first_s)
        self.back_steps += later.back_steps
        self.max_back_s = max(self.max_back_s, later.max_back_s)
        self.last_s, self.max_s = later.last_s, max(self.max_s, later.max_s)


@dataclass
class _RangeResult:
    """What one range contributes: per-period sums and counts, frames seen and usable per message."""

    acc: PeriodAccumulator
    report: ReadReport
    seen: dict[int, int]
    usable: dict[int, int]
    order: TimeOrder = field(default_factory=TimeOrder)


@dataclass
class _RangeScan:
    """Decodes one byte range of a CAN log (``None``: all of it) into per-period sums.

    Times are seconds from ``t0`` (the first decoded frame of the file, found by the first batch when
    ``None``), plus ``offset_s`` where the file starts in the profile.
    """

    path: Path
    fmt: LogFormat
    plan: CanPlan
    period_s: float
    max_rows: int
    strict: bool
    chunk_bytes: int | None
    offset_s: float
    t0: float | None
    byte_range: tuple[int, int] | None
    progress: Callable[[int], None] | None

    def run(self) -> _RangeResult:
        plan = self.plan
        acc = PeriodAccumulator(self.period_s, self.max_rows)
        result = _RangeResult(acc, ReadReport(), dict.fromkeys(plan.by_message, 0), dict.fromkeys(plan.by_message, 0))
        t0 = self.t0
        last_rpm: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        for batch in read_can(self.path, self.fmt, strict=self.strict and self.byte_range is None,
                              report=result.report, wanted_ids=set(plan.by_message), chunk_bytes=self.chunk_bytes,
                              progress=self.progress, byte_range=self.byte_range):
            result.order.add(batch.timestamp_s)
            if t0 is None:
                t0 = float(batch.timestamp_s[0])
            for mid, srcs in plan.by_message.items():
                rows = np.flatnonzero(batch.arbitration_id == mid)
                if rows.size == 0:
                    continue
                result.seen[mid] += rows.size
                decoded = plan.decoders[mid].decode(batch.data[rows], batch.dlc[rows])
                times = batch.timestamp_s[rows] - t0 + self.offset_s
                values = {}
                for src in srcs:
                    got = decoded[src.signal.name]
                    result.usable[mid] += int(got.valid.sum())
                    values[src.column] = got.as_float() * src.factor
                if RPM in values and TORQUE in values:
                    values[POWER] = power_kw(values[TORQUE], values[RPM])
                elif RPM in values:
                    last_rpm = (times, values[RPM])
                elif TORQUE in values and RPM in plan.sources:
                    values[POWER] = power_kw(values[TORQUE], _hold(last_rpm, times))
                acc.add_columns(times, values)
        return result


def _hold(last: tuple[np.ndarray, np.ndarray], times: np.ndarray) -> np.ndarray:
    """Most recent value at each of ``times`` (zero-order hold), NaN before the first sample."""
    t, v = last
    if t.size == 0:
        return np.full(times.shape, np.nan)
    idx = np.searchsorted(t, times, side="right") - 1
    return np.where(idx >= 0, v[np.clip(idx, 0, None)], np.nan)


@dataclass
class CanRead:
    frames: int
    order: TimeOrder
    notes: list[str]


class CanLog:
    """One CAN log file of a conversion."""

    def __init__(self, path: Path, fmt: LogFormat, plan: CanPlan, *, strict: bool = False,
                 chunk_bytes: int | None = None, workers: int | None = None,
                 progress: Callable[[str, int], Callable[[int], None] | None] | None = None) -> None:
        self.path, self.fmt, self.plan = path, fmt, plan
        self.strict, self.chunk_bytes, self.workers, self.progress = strict, chunk_bytes, workers, progress
        self._first: float | None = None

    @property
    def name(self) -> str:
        return self.path.name

    def first_time_s(self) -> float | None:
        """Timestamp of the first frame of a decoded message (``None`` if there is none)."""
        if self._first is None:
            try:
                batch = next(read_can(self.path, self.fmt, wanted_ids=set(self.plan.by_message),
                                      chunk_bytes=_PROBE_BYTES), None)
            except HilEcuError:
                return None
            self._first = None if batch is None else float(batch.timestamp_s[0])
        return self._first

    def read_into(self, acc: PeriodAccumulator, t0: float | None, offset_s: float) -> CanRead:
        """Decode the log into ``acc``: times are ``timestamp - t0 + offset_s`` (``t0``: its own first frame)."""
        plan = self.plan
        ranges = self._ranges()
        if len(ranges) > 1 and t0 is None:
            t0 = self.first_time_s()
            if t0 is None:
                ranges = [None]
        size = self.path.stat().st_size
        shared = SharedProgress(len(ranges), self.progress(self.name, size) if self.progress else None)
        scans = [_RangeScan(self.path, self.fmt, plan, acc.period_s, acc.max_rows, self.strict, self.chunk_bytes,
                            offset_s, t0, r, shared.hook(k)) for k, r in enumerate(ranges)]
        try:
            results = map_forked(_RangeScan.run, scans)
        except TooManyRows as exc:
            raise LogFormatError(exc.describe(self.name)) from None
        shared.finish()
        report = ReadReport(candump=CandumpStats() if self.fmt.name == "candump" else None)
        seen = dict.fromkeys(plan.by_message, 0)
        usable = dict.fromkeys(plan.by_message, 0)
        order = TimeOrder()
        for result in results:
            acc.merge(result.acc)
            report.frames += result.report.frames
            report.notes += result.report.notes
            order.merge(result.order)
            if report.candump is not None and result.report.candump is not None:
                report.candump.merge(result.report.candump)
            for mid in plan.by_message:
                seen[mid] += result.seen[mid]
                usable[mid] += result.usable[mid]
        if self.strict and report.candump is not None and report.candump.garbage:
            raise report.candump.strict_error(self.name)
        self._check_ids(seen, usable)
        return CanRead(report.frames, order, self._notes(report, order))

    def _ranges(self) -> list[tuple[int, int] | None]:
        """Byte ranges to convert side by side: one per core for a large candump log, else the whole file.

        Power from torque and speed of different messages holds the last speed across frames, which a
        range starting mid-file does not know, so such mappings are read in one piece.
        """
        workers = self.workers
        if workers is None:
            workers = usable_cores() if self.path.stat().st_size >= PARALLEL_MIN_BYTES else 1
        if workers < 2 or self.fmt.name != "candump" or self.plan.holds_rpm or not can_fork():
            return [None]
        return list(line_ranges(self.path, workers))

    def _notes(self, report: ReadReport, order: TimeOrder) -> list[str]:
        notes = list(report.notes)
        stats = report.candump
        if stats is not None and stats.garbage:
            notes.append(f"{self.name}: skipped {stats.garbage} line(s) that are not candump frames "
                         f"(first at line {stats.first_garbage_line}: {stats.first_garbage_text!r})")
        if order.back_steps:
            text = (f"{self.name}: timestamps go back {order.back_steps} time(s) (largest step back "
                    f"{seconds(order.max_back_s)}); frames are binned by their own time")
            if self.strict:
                raise LogFormatError(text.split(";")[0] + " (--strict refuses a log out of time order)")
            notes.append(text)
        return notes

    def _check_ids(self, seen: dict[int, int], usable: dict[int, int]) -> None:
        by_message, dbc_name = self.plan.by_message, self.plan.dbc_name
        optional = {mid for mid, srcs in by_message.items()
                    if all(s.column not in REQUIRED and s.column not in self.plan.explicit for s in srcs)}
        absent = [mid for mid, n in seen.items() if n == 0 and mid not in optional]
        if absent:
            names = ", ".join(f"{by_message[m][0].message.name} (0x{m:X})" for m in absent)
            ids = self._ids_in()
            known = {m.frame_id for m in self.plan.db.messages}
            strangers = [i for i in ids if i not in known]
            listing = ", ".join(f"0x{i:X}" for i in sorted(ids)[:8]) + (" ..." if len(ids) > 8 else "")
            hint = f"; {len(strangers)} of its {len(ids)} IDs are not in {dbc_name} (wrong DBC?)" if strangers else ""
            raise DbcError(f"{self.name}: no frames of {names}; the log has IDs {listing or 'none'}{hint}")
        short = [mid for mid in by_message if usable[mid] == 0 and seen[mid]]
        if short:
            m = by_message[short[0]][0].message
            raise DbcError(f"{self.name}: no frame of {m.name} (0x{m.frame_id:X}) is long enough "
                           f"({m.length} bytes in {dbc_name}) or selects the mapped multiplexed signals")

    def _ids_in(self, limit: int = 200_000) -> list[int]:
        try:
            batch = next(read_can(self.path, self.fmt, chunk_bytes=4 * 1024 * 1024), None)
        except HilEcuError:
            return []
        return [] if batch is None else sorted({int(i) for i in batch.arbitration_id[:limit]})
