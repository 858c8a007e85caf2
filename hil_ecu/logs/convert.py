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
from hil_ecu.logs.fastdecode import MessageDecoder
from hil_ecu.logs.formats import CAN, LogFormat, ReadReport, read_can, sniff
from hil_ecu.logs.mapping import ALIASES, GRADE, REQUIRED, RPM, SPEED, TORQUE, CanSource, resolve_can, resolve_vcds
from hil_ecu.logs.profile import POWER, PeriodAccumulator, power_kw, to_frame
from hil_ecu.logs.vcds import read_vcds

DEFAULT_DBC = Path("dbc/series_hybrid.dbc")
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
        by_message: dict[int, list[CanSource]] = {}
        for src in sources.values():
            by_message.setdefault(src.message.frame_id, []).append(src)
        decoders = {mid: MessageDecoder(srcs[0].message, sorted({s.signal.name for s in srcs}))
                    for mid, srcs in by_message.items()}
        seen = dict.fromkeys(by_message, 0)
        usable = dict.fromkeys(by_message, 0)
        report = ReadReport()
        offset = self.offset_s
        t0: float | None = None
        last_rpm: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        progress = self.opts.progress(path.name, path.stat().st_size) if self.opts.progress else None
        for batch in read_can(path, fmt, strict=self.opts.strict, report=report, wanted_ids=set(by_message),
                              chunk_bytes=self.opts.chunk_bytes, progress=progress):
            if t0 is None:
                t0 = float(batch.timestamp_s[0])
            for mid, srcs in by_message.items():
                rows = np.flatnonzero(batch.arbitration_id == mid)
                if rows.size == 0:
                    continue
                seen[mid] += rows.size
                decoded = decoders[mid].decode(batch.data[rows], batch.dlc[rows])
                times = batch.timestamp_s[rows] - t0 + offset
                values = {}
                for src in srcs:
                    got = decoded[src.signal.name]
                    usable[mid] += int(got.valid.sum())
                    values[src.column] = got.as_float() * src.factor
                    self.acc.add(src.column, times, values[src.column])
                if RPM in values and TORQUE in values:
                    self.acc.add(POWER, times, power_kw(values[TORQUE], values[RPM]))
                elif RPM in values:
                    last_rpm = (times, values[RPM])
                elif TORQUE in values and RPM in sources:
                    self.acc.add(POWER, times, power_kw(values[TORQUE], _hold(last_rpm, times)))
        self.frames += report.frames
        self._check_ids(path, fmt, db, dbc_name, by_message, seen, usable, report)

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
