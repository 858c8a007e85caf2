"""Logs -> drive profile: CAN logs through a DBC, VCDS CSV through field names, one row per period.

Inputs are taken in the order given and placed end to end, each starting where the previous ended,
so a trip split over several files becomes one profile.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hil_ecu.errors import DbcError, HilEcuError, LogFormatError
from hil_ecu.logs.candump import CandumpStats
from hil_ecu.logs.fastdecode import MessageDecoder
from hil_ecu.logs.formats import CAN, LogFormat, ReadReport, read_can, sniff
from hil_ecu.logs.mapping import ALIASES, GRADE, REQUIRED, RPM, SPEED, TORQUE, CanSource, resolve_can, resolve_vcds
from hil_ecu.logs.parallel import SharedProgress, can_fork, line_ranges, map_forked, usable_cores
from hil_ecu.logs.profile import POWER, PeriodAccumulator, power_kw, to_frame
from hil_ecu.logs.vcds import read_vcds

DEFAULT_DBC = Path("dbc/series_hybrid.dbc")
#: Below this a log converts in a few tens of milliseconds and forking would not pay.
PARALLEL_MIN_BYTES = 16 * 1024 * 1024
_PROBE_BYTES = 64 * 1024
_LABELS = {SPEED: "vehicle speed (km/h)", RPM: "engine speed (rpm, /min)", TORQUE: "engine torque (Nm)"}


@dataclass
class ConvertOptions:
    dbc: Path | None = None
    rate_hz: float = 1.0
    signals: dict[str, str] = field(default_factory=dict)
    strict: bool = False
    allow_missing: bool = False
    max_gap_s: float = 5.0
    chunk_bytes: int | None = None
    #: processes converting a candump log side by side; ``None``: one per core for logs of 16 MiB or more
    workers: int | None = None
    progress: Callable[[str, int], Callable[[int], None] | None] | None = None


@dataclass
class ConvertResult:
    profile: pd.DataFrame
    notes: list[str]
    frames: int = 0


def _extras(signals: dict[str, str]) -> list[str]:
    return [k for k in signals if k not in set(ALIASES.values())]


def _missing(found: set[str], allow: bool, where: str, hint: str) -> None:
    missing = [c for c in REQUIRED if c not in found]
    if missing and not allow:
        names = ", ".join(_LABELS[c] for c in missing)
        raise LogFormatError(f"{where}: no {names} {hint}; map it with --signals or pass --allow-missing")


class _Converter:
    def __init__(self, opts: ConvertOptions) -> None:
        if opts.rate_hz <= 0:
            raise HilEcuError(f"--rate-hz must be positive, got {opts.rate_hz}")
        self.opts = opts
        self.acc = PeriodAccumulator(1.0 / opts.rate_hz)
        self.notes: list[str] = []
        self.frames = 0
        self._db = None
        self.columns = list(_extras(opts.signals))

    @property
    def offset_s(self) -> float:
        return self.acc.periods * self.acc.period_s

    def db(self):
        if self._db is None:
            import cantools

            path = self.opts.dbc or DEFAULT_DBC
            if not Path(path).is_file():
                raise DbcError(f"DBC {path} not found; pass --dbc FILE")
            try:
                self._db = cantools.database.load_file(str(path), strict=False)
            except Exception as exc:  # cantools raises parser-specific types
                raise DbcError(f"{Path(path).name}: cannot load DBC: {str(exc).splitlines()[0]}") from exc
        return self._db

    def add_vcds(self, path: Path) -> None:
        log = read_vcds(path)
        sources = resolve_vcds(log.fields, self.opts.signals)
        listing = ", ".join(f"{f.description or f.name} [{f.unit}]" for f in log.fields)
        _missing(set(sources), self.opts.allow_missing, path.name, f"field among: {listing}")
        used = [s.field for s in sources.values()]
        t0 = min((float(np.nanmin(f.time_s)) for f in used if np.isfinite(f.time_s).any()), default=0.0)
        offset = self.offset_s
        for column, src in sources.items():
            self.acc.add(column, src.field.time_s - t0 + offset, src.field.values * src.factor)
        if RPM in sources and TORQUE in sources:
            # VCDS reads the fields of one row in one sweep: a row's torque and speed belong together.
            tq, rpm = sources[TORQUE], sources[RPM]
            self.acc.add(POWER, tq.field.time_s - t0 + offset,
                         power_kw(tq.field.values * tq.factor, rpm.field.values * rpm.factor))

    def add_can(self, path: Path, fmt: LogFormat) -> None:
        db = self.db()
        dbc_name = Path(self.opts.dbc or DEFAULT_DBC).name
        sources = resolve_can(db, self.opts.signals, dbc_name)
        _missing(set(sources), self.opts.allow_missing, dbc_name, "signal in the DBC")
        plan = _CanPlan(sources)
        ranges = self._ranges(path, fmt, plan)
        t0 = _first_timestamp(path, fmt, plan) if len(ranges) > 1 else None
        if t0 is None:
            ranges = [None]
        progress = self.opts.progress(path.name, path.stat().st_size) if self.opts.progress else None
        shared = SharedProgress(len(ranges), progress)
        scans = [_RangeScan(path, fmt, plan, self.opts, self.acc.period_s, self.offset_s, t0, r, shared.hook(k))
                 for k, r in enumerate(ranges)]
        results = map_forked(_RangeScan.run, scans)
        shared.finish()
        report = ReadReport(candump=CandumpStats() if fmt.name == "candump" else None)
        seen = dict.fromkeys(plan.by_message, 0)
        usable = dict.fromkeys(plan.by_message, 0)
        for result in results:
            self.acc.merge(result.acc)
            report.frames += result.report.frames
            if report.candump is not None and result.report.candump is not None:
                report.candump.merge(result.report.candump)
            for mid in plan.by_message:
                seen[mid] += result.seen[mid]
                usable[mid] += result.usable[mid]
        if self.opts.strict and report.candump is not None and report.candump.garbage:
            raise report.candump.strict_error(path.name)
        self.frames += report.frames
        self._check_ids(path, fmt, db, dbc_name, plan.by_message, seen, usable, report)

    def _ranges(self, path: Path, fmt: LogFormat, plan: _CanPlan) -> list[tuple[int, int] | None]:
        """Byte ranges to convert side by side: one per core for a large candump log, else the whole file.

        Power from torque and speed of different messages holds the last speed across frames, which a
        range starting mid-file does not know, so such mappings are read in one piece.
        """
        workers = self.opts.workers
        if workers is None:
            workers = usable_cores() if path.stat().st_size >= PARALLEL_MIN_BYTES else 1
        if workers < 2 or fmt.name != "candump" or plan.holds_rpm or not can_fork():
            return [None]
        return list(line_ranges(path, workers))

    def _check_ids(self, path, fmt, db, dbc_name, by_message, seen, usable, report) -> None:
        stats = report.candump
        if stats is not None and stats.garbage:
            self.notes.append(f"{path.name}: skipped {stats.garbage} line(s) that are not candump frames "
                              f"(first at line {stats.first_garbage_line}: {stats.first_garbage_text!r})")
        optional = {mid for mid, srcs in by_message.items()
                    if all(s.column not in REQUIRED and s.column not in self.opts.signals for s in srcs)}
        absent = [mid for mid, n in seen.items() if n == 0 and mid not in optional]
        if absent:
            names = ", ".join(f"{by_message[m][0].message.name} (0x{m:X})" for m in absent)
            ids = _ids_in(path, fmt)
            known = {m.frame_id for m in db.messages}
            strangers = [i for i in ids if i not in known]
            listing = ", ".join(f"0x{i:X}" for i in sorted(ids)[:8]) + (" ..." if len(ids) > 8 else "")
            hint = f"; {len(strangers)} of its {len(ids)} IDs are not in {dbc_name} (wrong DBC?)" if strangers else ""
            raise DbcError(f"{path.name}: no frames of {names}; the log has IDs {listing or 'none'}{hint}")
        short = [mid for mid in by_message if usable[mid] == 0 and seen[mid]]
        if short:
            m = by_message[short[0]][0].message
            raise DbcError(f"{path.name}: no frame of {m.name} (0x{m.frame_id:X}) is long enough "
                           f"({m.length} bytes in {dbc_name}) or selects the mapped multiplexed signals")


class _CanPlan:
    """Which messages to decode for which profile columns, and their decoders (built once per file)."""

    def __init__(self, sources: dict[str, CanSource]) -> None:
        self.sources = sources
        self.by_message: dict[int, list[CanSource]] = {}
        for src in sources.values():
            self.by_message.setdefault(src.message.frame_id, []).append(src)
        self.decoders = {mid: MessageDecoder(srcs[0].message, sorted({s.signal.name for s in srcs}))
                         for mid, srcs in self.by_message.items()}
        self.holds_rpm = RPM in sources and TORQUE in sources and \
            sources[RPM].message.frame_id != sources[TORQUE].message.frame_id


@dataclass
class _RangeResult:
    """What one range contributes: per-period sums and counts, frames seen and usable per message."""

    acc: PeriodAccumulator
    report: ReadReport
    seen: dict[int, int]
    usable: dict[int, int]


@dataclass
class _RangeScan:
    """Decodes one byte range of a CAN log (``None``: all of it) into per-period sums.

    Times are seconds from ``t0``, the first decoded frame of the file (found by the first batch when
    ``None``), plus ``offset_s`` where the file starts in the profile.
    """

    path: Path
    fmt: LogFormat
    plan: _CanPlan
    opts: ConvertOptions
    period_s: float
    offset_s: float
    t0: float | None
    byte_range: tuple[int, int] | None
    progress: Callable[[int], None] | None

    def run(self) -> _RangeResult:
        plan = self.plan
        acc = PeriodAccumulator(self.period_s)
        result = _RangeResult(acc, ReadReport(), dict.fromkeys(plan.by_message, 0), dict.fromkeys(plan.by_message, 0))
        t0 = self.t0
        last_rpm: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        strict = self.opts.strict and self.byte_range is None
        for batch in read_can(self.path, self.fmt, strict=strict, report=result.report,
                              wanted_ids=set(plan.by_message), chunk_bytes=self.opts.chunk_bytes,
                              progress=self.progress, byte_range=self.byte_range):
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


def _first_timestamp(path: Path, fmt: LogFormat, plan: _CanPlan) -> float | None:
    """Time of the file's first frame of a decoded message, the zero of every range's times."""
    try:
        batch = next(read_can(path, fmt, wanted_ids=set(plan.by_message), chunk_bytes=_PROBE_BYTES), None)
    except HilEcuError:
        return None
    return None if batch is None else float(batch.timestamp_s[0])


def _hold(last: tuple[np.ndarray, np.ndarray], times: np.ndarray) -> np.ndarray:
    """Most recent value at each of ``times`` (zero-order hold), NaN before the first sample."""
    t, v = last
    if t.size == 0:
        return np.full(times.shape, np.nan)
    idx = np.searchsorted(t, times, side="right") - 1
    return np.where(idx >= 0, v[np.clip(idx, 0, None)], np.nan)


def _ids_in(path: Path, fmt: LogFormat, limit: int = 200_000) -> list[int]:
    try:
        batch = next(read_can(path, fmt, chunk_bytes=4 * 1024 * 1024), None)
    except HilEcuError:
        return []
    return [] if batch is None else sorted({int(i) for i in batch.arbitration_id[:limit]})


def convert(inputs: Sequence[str | os.PathLike], opts: ConvertOptions) -> ConvertResult:
    conv = _Converter(opts)
    for raw in inputs:
        path = Path(raw)
        fmt = sniff(path)
        if fmt.kind == CAN:
            conv.add_can(path, fmt)
        else:
            conv.add_vcds(path)
    columns = conv.columns + ([GRADE] if conv.acc.counts.get(GRADE) is not None else [])
    if conv.acc.periods == 0:
        raise LogFormatError(f"{', '.join(Path(p).name for p in inputs)}: no samples of the mapped signals")
    return ConvertResult(to_frame(conv.acc, columns, opts.max_gap_s), conv.notes, conv.frames)


def write_profile(profile: pd.DataFrame, out: str | os.PathLike) -> None:
    out = Path(out)
    suffix = out.suffix.lower()
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".csv":
        profile.to_csv(out, index=False)
    elif suffix == ".parquet":
        try:
            profile.to_parquet(out, index=False)
        except ImportError as exc:
            raise HilEcuError("writing parquet needs pyarrow (pip install pyarrow)") from exc
    else:
        raise HilEcuError(f"--out {out.name}: use .csv or .parquet")


def terminal_progress(name: str, total_bytes: int) -> Callable[[int], None] | None:
    """A percentage on stderr for large files when stderr is a terminal."""
    if total_bytes < 64 * 1024 * 1024 or not sys.stderr.isatty():
        return None
    done = [0]

    def step(nbytes: int) -> None:
        done[0] += nbytes
        pct = min(100, 100 * done[0] // max(total_bytes, 1))
        sys.stderr.write(f"\r{name}: {pct:3d}% of {total_bytes / 1e6:.0f} MB")
        if done[0] >= total_bytes:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return step
