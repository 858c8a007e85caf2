"""Chunked, vectorised reader for can-utils ``candump -L`` logs.

Lines are ``(1700000000.123456) vcan0 123#DEADBEEF`` with an optional `` R``/`` T`` (python-can >= 4.1).
A chunk of the file is viewed as a byte matrix, one row per line of equal length; every row is checked
against the column layout of the first line of its length and parsed column-wise with numpy, so the cost
per frame is a few byte operations and memory is bounded by the chunk size. Rows that do not fit the
layout (remote frames, CAN FD ``##``, odd lines) go through a per-line parser; rows that parse nowhere are
garbage: counted, first line number kept, skipped or refused with ``strict``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil_ecu.errors import LogFormatError
from hil_ecu.logs.frames import CLASSIC_BYTES, FrameBatch

#: Large enough that per-chunk Python overhead vanishes, small enough that a chunk's working set stays in
#: cache: 4-8 MiB parse a one-hour log fastest on a 2-core Xeon with 4 MiB L2, 32 MiB is ~15 % slower.
DEFAULT_CHUNK_BYTES = 8 * 1024 * 1024
CAN_ERR_FLAG = 0x20000000
CAN_EFF_MASK = 0x1FFFFFFF

_HEX = np.full(256, 0xFF, dtype=np.uint8)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEX[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    _HEX[_c] = 10 + _i
_NL = 10


@dataclass
class CandumpStats:
    """What a read saw besides frames: why lines were dropped, and where the first bad one is."""

    lines: int = 0
    frames: int = 0  # frames returned
    remote: int = 0
    skipped: int = 0
    error_frames: int = 0
    garbage: int = 0
    first_garbage_line: int | None = None
    first_garbage_text: str = ""

    def add_garbage(self, line_no: int, text: str) -> None:
        self.garbage += 1
        if self.first_garbage_line is None or line_no < self.first_garbage_line:
            self.first_garbage_line = line_no
            self.first_garbage_text = text[:60]

    def merge(self, later: CandumpStats) -> None:
        """Add the counts of the lines that follow these ones (``later`` numbers its lines from 1)."""
        if later.first_garbage_line is not None and self.first_garbage_line is None:
            self.first_garbage_line = self.lines + later.first_garbage_line
            self.first_garbage_text = later.first_garbage_text
        self.lines += later.lines
        self.frames += later.frames
        self.remote += later.remote
        self.skipped += later.skipped
        self.error_frames += later.error_frames
        self.garbage += later.garbage

    def strict_error(self, name: str) -> LogFormatError:
        """What ``strict`` raises for the first garbage line."""
        return LogFormatError(f"{name}: line {self.first_garbage_line}: not a candump frame: "
                              f"{self.first_garbage_text!r}")


@dataclass(frozen=True)
class _Layout:
    """Column positions shared by all lines of one length (taken from the first such line)."""

    length: int
    dot: int
    close: int
    iface_end: int
    id_end: int
    data_end: int
    tail: bytes

    @property
    def id_start(self) -> int:
        return self.iface_end + 1

    @staticmethod
    def of(line: bytes) -> _Layout | None:
        body = line.rstrip(b"\r\n")
        tail = line[len(body):]
        if body[-2:] in (b" R", b" T", b" r", b" t"):
            tail = body[-2:] + tail
            body = body[:-2]
        if not body.startswith(b"(") or b")" not in body:
            return None
        close = body.index(b")")
        dot = body.find(b".", 1, close)
        if dot < 2 or close - dot < 2 or body[close + 1 : close + 2] != b" ":
            return None
        iface_end = body.find(b" ", close + 2)
        if iface_end <= close + 2:
            return None
        hash_pos = body.find(b"#", iface_end + 1)
        if hash_pos - iface_end - 1 not in (3, 8):
            return None
        data = body[hash_pos + 1 :]
        if len(data) % 2 or len(data) > 2 * CLASSIC_BYTES or data[:1] in (b"#", b"R", b"r") or b" " in data:
            return None
        return _Layout(len(line), dot, close, iface_end, hash_pos, len(body), tail)


_U = np.uint64


def _rep(byte: int) -> np.uint64:
    return _U(int.from_bytes(bytes([byte]) * 8, "little"))


_K30, _K0F, _KF0, _K06, _K01, _K76, _K33 = (_rep(b) for b in (0x30, 0x0F, 0xF0, 0x06, 0x01, 0x76, 0x33))
_M8, _M16, _M32 = _U(0x00FF00FF00FF00FF), _U(0x0000FFFF0000FFFF), _U(0xFFFFFFFF)
_SUB_ROWS = 16384


def _low_mask(nbytes: int) -> np.uint64:
    return _U((1 << (8 * nbytes)) - 1)


class _Words:
    """In-place SWAR arithmetic on one uint64 word per row (8 ASCII characters at a fixed column).

    Working on cache-sized blocks with preallocated buffers keeps every step a single pass over a
    few hundred kilobytes, which is what makes text parsing run at memory speed in numpy.
    """

    def __init__(self, buf: object, base: int, n: int, stride: int) -> None:
        self.buf, self.base, self.n, self.stride = buf, base, n, stride
        self.t = np.empty(n, _U)
        self.tmp = np.empty(n, _U)
        self.bad = np.zeros(n, _U)

    def load(self, col: int, out: np.ndarray) -> np.ndarray:
        view = np.ndarray((self.n,), dtype="<u8", buffer=self.buf, offset=self.base + col, strides=(self.stride,))
        np.copyto(out, view)
        return out

    def expect(self, col: int, mask: int, value: int) -> None:
        """Flag rows whose bytes under ``mask`` at ``col`` differ from ``value`` (separators)."""
        t = self.load(col, self.t)
        t &= _U(mask)
        t ^= _U(value & mask)
        self.bad |= t

    def digits(self, col: int, count: int, out: np.ndarray) -> np.ndarray:
        """``count`` <= 8 decimal digits starting at ``col`` -> integer values in ``out``."""
        t, tmp = self.t, self.tmp
        self.load(col, t)
        if count < 8:
            t <<= _U(8 * (8 - count))
            t |= _K30 >> _U(8 * count)
        np.bitwise_and(t, _KF0, out=out)
        np.add(t, _K06, out=tmp)
        tmp &= _KF0
        tmp >>= _U(4)
        out |= tmp
        out ^= _K33
        self.bad |= out
        np.subtract(t, _K30, out=out)
        for mul, shift, mask in ((10, 8, _M8), (100, 16, _M16), (10000, 32, _M32)):
            np.right_shift(out, _U(shift), out=tmp)
            out *= _U(mul)
            out += tmp
            out &= mask
        return out

    def hex(self, col: int, count: int, out: np.ndarray, high: bool) -> np.ndarray:
        """``count`` <= 8 hex digits at ``col`` -> ``count/2`` bytes, first byte lowest, in ``out``.

        ``high`` right-aligns a short field (identifiers: ``123`` reads as ``00000123``).
        """
        c, tmp = self.t, self.tmp
        self.load(col, c)
        if count < 8:
            if high:
                c <<= _U(8 * (8 - count))
                c |= _K30 >> _U(8 * count)
            else:
                c &= _low_mask(count)
                c |= _K30 & ~_low_mask(count)
        nib = out
        np.right_shift(c, _U(6), out=tmp)
        tmp &= _K01
        np.bitwise_and(c, _K0F, out=nib)
        nib += tmp * _U(9)
        tmp <<= _U(5)
        np.bitwise_and(c, ~tmp, out=c)
        np.add(nib, _K76, out=tmp)
        tmp >>= _U(7)
        tmp &= _K01
        tmp *= _U(7)
        tmp += nib
        tmp += _K30
        c ^= tmp
        self.bad |= c
        np.bitwise_and(nib, _KF0, out=tmp)
        self.bad |= tmp
        np.right_shift(nib, _U(8), out=tmp)
        nib <<= _U(4)
        nib |= tmp
        nib &= _M8
        for shift, mask in ((8, _M16), (16, _M32)):
            np.right_shift(nib, _U(shift), out=tmp)
            nib |= tmp
            nib &= mask
        return nib


def _separator_checks(lay: _Layout, sample: bytes) -> list[tuple[int, int, int]]:
    """(column, mask, value) words covering every fixed character of the layout."""
    fixed = [0, lay.dot, lay.close, lay.close + 1, lay.iface_end, lay.id_end]
    fixed += [lay.data_end + k for k, ch in enumerate(lay.tail) if ch not in b"RTrt"]
    checks = []
    i = 0
    fixed.sort()
    while i < len(fixed):
        col = min(fixed[i], lay.length - 8) if lay.length >= 8 else 0
        mask = value = 0
        while i < len(fixed) and fixed[i] < col + 8:
            shift = 8 * (fixed[i] - col)
            mask |= 0xFF << shift
            value |= sample[fixed[i]] << shift
            i += 1
        checks.append((col, mask, value))
    return checks


def _digit_groups(start: int, end: int) -> list[tuple[int, int, int]]:
    """Split digits [start, end) into (column, count, power-of-1e8 index) groups from the right."""
    groups = []
    j = 0
    while end > start:
        a = max(start, end - 8)
        groups.append((a, end - a, j))
        end, j = a, j + 1
    return groups


def _parse_rows(
    buf: np.ndarray, base: int, n: int, lay: _Layout, sample: bytes, wanted: np.ndarray | None = None,
    separators_checked: bool = False,
) -> tuple[FrameBatch, np.ndarray, np.ndarray]:
    """Parse ``n`` lines of layout ``lay`` stored every ``lay.length`` bytes from ``base`` in ``buf``.

    ``buf`` must hold at least 8 readable bytes past the last line. Separators and identifiers are checked
    on every row; timestamps and payloads are parsed only for rows whose identifier is in ``wanted``
    (all rows when ``None``), since only those frames feed the decoder; the rows of wanted frames are
    copied together and parsed without checking their separators again. Returns the frames, a per-row
    "not garbage" mask and the row index of each returned frame.
    """
    if n == 0:
        return FrameBatch.empty(), np.zeros(0, bool), np.zeros(0, np.int64)
    w = _Words(buf, base, n, lay.length)
    for col, mask, value in [] if separators_checked else _separator_checks(lay, sample):
        w.expect(col, mask, value)
    id_len = lay.id_end - lay.id_start
    extended = id_len == 8
    if wanted is not None:
        take = _id_matches(w, lay.id_start, id_len, wanted)
        take &= w.bad == 0
        if not bool(take.all()):
            ok = w.bad == 0
            rows = np.ndarray((n, lay.length), dtype=np.uint8, buffer=buf, offset=base, strides=(lay.length, 1))
            sel = np.flatnonzero(take)
            compact = np.zeros(sel.size * lay.length + 8, dtype=np.uint8)
            compact[: sel.size * lay.length] = rows[sel].reshape(-1)
            batch, ok_sel, taken = _parse_rows(compact, 0, sel.size, lay, sample, separators_checked=True)
            ok[sel] = ok_sel
            return (batch if taken.size == sel.size else batch.select(taken)), ok, sel[taken]
    ident = w.hex(lay.id_start, id_len, np.empty(n, _U), high=True).astype(np.uint32).byteswap()
    if extended:
        w.bad |= (ident & np.uint32(CAN_ERR_FLAG)).astype(_U)
        ident &= CAN_EFF_MASK
    part = np.empty(n, _U)
    ticks = np.zeros(n, _U)
    frac_digits = lay.close - lay.dot - 1
    for col, count, j in _digit_groups(lay.dot + 1, lay.close):
        ticks += w.digits(col, count, part) * _U(10 ** (8 * j))
    for col, count, j in _digit_groups(1, lay.dot):
        ticks += w.digits(col, count, part) * _U(10 ** (8 * j + frac_digits))
    timestamp_s = ticks.astype(np.float64)
    timestamp_s /= float(10**frac_digits)
    nbytes = (lay.data_end - lay.id_end - 1) // 2
    payload = np.zeros(n, _U)
    for half in range(0, nbytes, 4):
        word = w.hex(lay.id_end + 1 + 2 * half, 2 * min(4, nbytes - half), part, high=False)
        if half:
            word <<= _U(32)
        payload |= word
    ok = w.bad == 0
    data = payload.view(np.uint8).reshape(n, CLASSIC_BYTES)
    batch = FrameBatch(timestamp_s, ident, np.full(n, nbytes, np.uint8), data, np.full(n, extended))
    if bool(ok.all()):
        return batch, ok, np.arange(n)
    taken = np.flatnonzero(ok)
    return batch.select(taken), ok, taken


def _id_matches(w: _Words, col: int, id_len: int, wanted: np.ndarray) -> np.ndarray:
    """Rows whose identifier characters spell one of ``wanted`` (either hex case), without parsing them.

    Lines of other messages are not decoded, so only their layout is checked.
    """
    mask = _low_mask(id_len)
    chars = w.load(col, w.t)
    chars |= _rep(0x20) & mask
    chars &= mask
    hit = np.zeros(w.n, dtype=bool)
    for ident in wanted.tolist():
        if ident >= 16**id_len:
            continue
        spelled = f"{ident:0{id_len}x}".encode()
        hit |= chars == _U(int.from_bytes(spelled, "little"))
    return hit


def parse_line(line: bytes) -> tuple[float, int, bool, bytes] | str | None:
    """One line the slow way: a frame tuple, ``"remote"``/``"error"``/``""`` (blank), or ``None`` (garbage)."""
    text = line.strip()
    if not text:
        return ""
    parts = text.split()
    if len(parts) == 4 and parts[3].lower() in (b"r", b"t"):
        parts = parts[:3]
    if len(parts) != 3 or not (parts[0].startswith(b"(") and parts[0].endswith(b")")) or b"#" not in parts[2]:
        return None
    ident_hex, payload = parts[2].split(b"#", 1)
    try:
        timestamp_s = float(parts[0][1:-1])
        ident = int(ident_hex, 16)
    except ValueError:
        return None
    if len(ident_hex) not in (3, 8):
        return None
    extended = len(ident_hex) == 8
    if extended and ident & CAN_ERR_FLAG:
        return "error"
    if payload[:1] in (b"R", b"r"):
        return "remote"
    if payload[:1] == b"#":
        payload = payload[2:]
        limit = 64
    else:
        limit = CLASSIC_BYTES
    if len(payload) % 2 or len(payload) > 2 * limit:
        return None
    try:
        data = bytes.fromhex(payload.decode("ascii"))
    except (ValueError, UnicodeDecodeError):
        return None
    return timestamp_s, ident & CAN_EFF_MASK, extended, data


class _SlowLines:
    """Lines that missed the fast path, parsed one by one."""

    def __init__(self) -> None:
        self.line_idx: list[int] = []
        self.frames: list[tuple[float, int, bool, bytes]] = []

    def add(self, idx: int, line: bytes, line_no: int, stats: CandumpStats, wanted: np.ndarray | None) -> None:
        parsed = parse_line(line)
        if isinstance(parsed, tuple) and wanted is not None and parsed[1] not in wanted:
            stats.skipped += 1
        elif isinstance(parsed, tuple):
            self.line_idx.append(idx)
            self.frames.append(parsed)
        elif parsed is None:
            stats.add_garbage(line_no, line.decode("latin-1").rstrip("\r\n"))
        elif parsed == "remote":
            stats.remote += 1
        elif parsed == "error":
            stats.error_frames += 1

    def batch(self) -> FrameBatch:
        n = len(self.frames)
        width = max((len(f[3]) for f in self.frames), default=0)
        width = CLASSIC_BYTES if width <= CLASSIC_BYTES else 64
        data = np.zeros((n, width), dtype=np.uint8)
        for i, (_, _, _, payload) in enumerate(self.frames):
            data[i, : len(payload)] = np.frombuffer(payload, dtype=np.uint8)
        return FrameBatch(
            np.array([f[0] for f in self.frames], dtype=np.float64),
            np.array([f[1] for f in self.frames], dtype=np.uint32),
            np.array([len(f[3]) for f in self.frames], dtype=np.uint8),
            data,
            np.array([f[2] for f in self.frames], dtype=bool),
        )


class _ChunkParser:
    def __init__(self, stats: CandumpStats, wanted: np.ndarray | None) -> None:
        self.stats = stats
        self.wanted = wanted
        self.layouts: dict[int, _Layout | None] = {}

    def _layout(self, length: int, sample: bytes) -> _Layout | None:
        if length not in self.layouts:
            self.layouts[length] = _Layout.of(sample)
        return self.layouts[length]

    def parse(self, padded: np.ndarray, size: int, first_line_no: int) -> FrameBatch:
        """``padded[:size]`` holds whole lines, each ending in a newline; 8 more bytes are readable."""
        arr = padded[:size]
        length = int(np.argmax(arr[: 1 << 16] == _NL)) + 1
        if arr[length - 1] != _NL:
            length = int(np.argmax(arr == _NL)) + 1
        if size % length == 0 and bool((arr[length - 1 :: length] == _NL).all()):
            nlines = size // length
            groups: list[tuple[int, np.ndarray | None]] = [(length, None)]
            starts = None
        else:
            ends = np.flatnonzero(arr == _NL)
            starts = np.empty_like(ends)
            starts[0] = 0
            starts[1:] = ends[:-1] + 1
            lengths = ends - starts + 1
            nlines = ends.size
            groups = [(int(n), np.flatnonzero(lengths == n)) for n in np.flatnonzero(np.bincount(lengths))]
        self.stats.lines += nlines
        slow = _SlowLines()
        parts: list[tuple[FrameBatch, np.ndarray]] = []
        for n_bytes, idx in groups:
            if idx is None:
                buf, count = padded, nlines
            else:
                window = np.lib.stride_tricks.sliding_window_view(padded, n_bytes)
                buf = np.zeros(idx.size * n_bytes + 8, dtype=np.uint8)
                buf[: idx.size * n_bytes] = window[starts[idx]].reshape(-1)
                count = idx.size
            sample = bytes(buf[:n_bytes])
            lay = self._layout(n_bytes, sample)
            bad_rows: list[int] = [] if lay is not None else list(range(count))
            starts_at = list(range(0, count, _SUB_ROWS)) if lay is not None else []
            for lo in starts_at:
                batch, ok, taken = _parse_rows(buf, lo * n_bytes, min(_SUB_ROWS, count - lo), lay, sample, self.wanted)
                self.stats.skipped += int(ok.sum()) - len(batch)
                if not bool(ok.all()):
                    bad_rows.extend((lo + np.flatnonzero(~ok)).tolist())
                rel = lo + taken
                parts.append((batch, rel if idx is None else idx[rel]))
            for r in bad_rows:
                i = r if idx is None else int(idx[r])
                slow.add(i, bytes(buf[r * n_bytes : (r + 1) * n_bytes]), first_line_no + i, self.stats, self.wanted)
        if slow.frames:
            parts.append((slow.batch(), np.asarray(slow.line_idx, dtype=np.int64)))
        if len(groups) == 1 and groups[0][1] is None and not slow.frames:
            return FrameBatch.concat(p for p, _ in parts)
        return _in_file_order(parts, nlines)


def _in_file_order(parts: list[tuple[FrameBatch, np.ndarray]], nlines: int) -> FrameBatch:
    if not parts:
        return FrameBatch.empty()
    batch = FrameBatch.concat(p for p, _ in parts)
    line_idx = np.concatenate([i for _, i in parts])
    rank = np.full(nlines, -1, dtype=np.int64)
    rank[line_idx] = np.arange(line_idx.size)
    order = rank[rank >= 0]
    return batch.select(order)


def read_candump(
    path: str | os.PathLike,
    *,
    chunk_bytes: int = DEFAULT_CHUNK_BYTES,
    strict: bool = False,
    stats: CandumpStats | None = None,
    progress: Callable[[int], None] | None = None,
    wanted_ids: Iterable[int] | None = None,
    byte_range: tuple[int, int] | None = None,
) -> Iterator[FrameBatch]:
    """Yield one ``FrameBatch`` per chunk of ``path``; memory stays in the order of ``chunk_bytes``.

    With ``wanted_ids`` only frames of those identifiers are returned (the others are checked for
    well-formedness, counted in ``stats.skipped`` and dropped). ``byte_range`` = (start, stop) reads only
    the lines that start in it (``start`` must be a line start, see ``parallel.line_ranges``); line
    numbers in ``stats`` then count from ``start``, and ``CandumpStats.merge`` puts ranges back together.
    """
    stats = stats if stats is not None else CandumpStats()
    wanted = None if wanted_ids is None else np.unique(np.fromiter(wanted_ids, dtype=np.uint32))
    parser = _ChunkParser(stats, wanted)
    name = Path(path).name
    start, stop = byte_range if byte_range is not None else (0, None)
    line_no = 1
    pad = 8
    buf = bytearray(chunk_bytes + pad)
    held = 0
    with open(path, "rb") as f:
        f.seek(start)
        left = -1 if stop is None else stop - start
        while True:
            if held == len(buf) - pad:
                buf.extend(bytes(len(buf)))
            room = len(buf) - pad - held
            got = f.readinto(memoryview(buf)[held : held + (room if left < 0 else min(room, left))])
            left -= got if left >= 0 else 0
            eof = got == 0
            size = held + got
            if eof:
                if size == 0:
                    break
                if buf[size - 1] != _NL:
                    buf[size] = _NL
                    size += 1
                cut = size
            else:
                cut = buf.rfind(b"\n", 0, size) + 1
                if cut == 0:
                    held = size
                    continue
            arr = np.frombuffer(buf, dtype=np.uint8)
            before = stats.garbage
            batch = parser.parse(arr, cut, line_no)
            del arr
            if strict and stats.garbage > before:
                raise stats.strict_error(name)
            line_no = stats.lines + 1
            stats.frames += len(batch)
            if progress is not None:
                progress(got)
            if len(batch):
                yield batch
            if eof:
                break
            held = size - cut
            buf[:held] = buf[cut:size]
