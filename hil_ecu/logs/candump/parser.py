"""Candump lines -> frames: the vectorised parse per layout; whatever does not fit goes to ``slow.py``.

A line is ``(1700000000.123456) vcan0 123#DEADBEEF``, with a 29-bit identifier written as 8 hex digits,
CAN FD as ``123##<flags><data>`` (up to 64 bytes), an optional direction `` R``/`` T`` (python-can >= 4.1)
and an optional CR. ``layout.py`` finds each line's shape; lines of identifiers nobody asked for stop
there. The wanted lines are grouped by (identifier length, FD) so that their timestamp, identifier and
payload columns are fixed, copied into a dense matrix (unless the chunk is uniform and parsed in place)
and parsed with the SWAR kernel (``swar.py``), a per-row character count masking payloads of any length.

Lines no layout fits (remote frames, error frames, odd spacing, garbage) go through ``slow.parse_line`` one
by one; those that parse nowhere are garbage: counted, with the first line number kept.
"""

from __future__ import annotations

import numpy as np

from hil_ecu.logs.candump.layout import (
    CAN_ERR_FLAG,
    FD_BYTES,
    MAX_PREFIX,
    Prefix,
    Rows,
    line_bounds,
    shape,
    uniform_shape,
)
from hil_ecu.logs.candump.slow import CandumpStats, SlowLines
from hil_ecu.logs.candump.swar import EXACT_FLOAT_INT, U64, Columns
from hil_ecu.logs.frames import CLASSIC_BYTES, FrameBatch

_MAX_LAYOUTS = 4
_PROBE_ROWS = 16
_SUB_ROWS = 16384


def _spellings(wanted: np.ndarray | None) -> list[tuple[bool, int, int]]:
    """(extended, lower-case ASCII word, identifier) for each wanted identifier in both lengths it can be written in."""
    if wanted is None:
        return []
    out = []
    for ident in wanted.tolist():
        for extended, width in ((False, 3), (True, 8)):
            if ident < 16**width:
                out.append((extended, int.from_bytes(f"{ident:0{width}x}".encode(), "little"), ident))
    return out


class ChunkParser:
    """Parses chunks of whole lines, keeping counts in ``stats``; ``wanted``: identifiers to return (all if None)."""

    def __init__(self, stats: CandumpStats, wanted: np.ndarray | None) -> None:
        self.stats = stats
        self.wanted = wanted
        self.spelled = _spellings(wanted)

    def parse(self, buf: np.ndarray, size: int, first_line_no: int) -> FrameBatch:
        """``buf[:size]`` holds whole lines, each ending in a newline; ``PAD_BYTES`` more bytes are readable."""
        starts, ends, stride = line_bounds(buf, size)
        nlines = starts.size
        self.stats.lines += nlines
        parts: list[tuple[FrameBatch, np.ndarray]] = []
        slow: list[np.ndarray] = []
        rest: np.ndarray | None = None  # None: every line (so a uniform chunk keeps its stride)
        for _ in range(_MAX_LAYOUTS):
            idx = np.arange(nlines) if rest is None else rest
            prefix = None
            for r in idx[:_PROBE_ROWS].tolist():
                prefix = Prefix.of(bytes(buf[starts[r] : min(ends[r], starts[r] + MAX_PREFIX)]))
                if prefix is not None:
                    break
            if prefix is None:
                break
            whole_chunk = rest is None and stride > 0
            rows = Rows(buf, starts[idx] if rest is not None else starts, stride if whole_chunk else 0)
            length: int | np.ndarray = stride - 1 if whole_chunk else (ends - starts)[idx]
            lay = (uniform_shape(buf, stride, nlines, prefix) if whole_chunk else None) or shape(rows, length, prefix)
            known = None
            if self.wanted is None:
                chosen = lay.ok
            else:
                hit, known = self._wanted(rows, prefix, lay.extended)
                chosen = lay.ok & hit
            self.stats.skipped += int(lay.ok.sum()) - int(chosen.sum())
            for extended in (False, True):
                for fd in (False, True):
                    if isinstance(lay.extended, bool) and lay.extended != extended or \
                            isinstance(lay.fd, bool) and lay.fd != fd:
                        continue
                    pick = chosen
                    if isinstance(lay.extended, np.ndarray):
                        pick = pick & (lay.extended == extended)
                    if isinstance(lay.fd, np.ndarray):
                        pick = pick & (lay.fd == fd)
                    if not pick.any():
                        continue
                    nchars = lay.nchars if isinstance(lay.nchars, int) else lay.nchars[pick]
                    in_place = whole_chunk and bool(pick.all())
                    picked = idx[pick]
                    batch, good = self._parse_group(buf, starts[picked], stride if in_place else 0, prefix,
                                                    extended, fd, nchars, None if known is None else known[pick])
                    parts.append((batch, picked[good]))
                    slow.append(picked[~good])
            rest = idx[~lay.ok]
            if rest.size == 0:
                break
        slow.append(np.arange(nlines) if rest is None else rest)
        bad = np.sort(np.concatenate(slow))
        if bad.size:
            parts.append(self._slow(buf, starts, ends, bad, first_line_no))
        if len(parts) == 1 and parts[0][1].size == nlines:
            return parts[0][0]
        return _in_file_order(parts)

    def _wanted(self, rows: Rows, p: Prefix, extended: bool | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows whose identifier characters spell a wanted identifier (either hex case), and that identifier,
        found without parsing the characters (which spell it, so they are valid hex)."""
        words = rows.words(p.iface_end + 1)
        words |= U64(0x2020202020202020)
        if isinstance(extended, np.ndarray):
            words &= np.where(extended, U64(0xFFFFFFFFFFFFFFFF), U64(0xFFFFFF))
        elif not extended:
            words &= U64(0xFFFFFF)
        hit = np.zeros(rows.n, dtype=bool)
        ident = np.zeros(rows.n, dtype=np.uint32)
        for is_extended, spelled, value in self.spelled:
            if isinstance(extended, np.ndarray):
                same = (words == U64(spelled)) & (extended == is_extended)
            elif extended == is_extended:
                same = words == U64(spelled)
            else:
                continue
            hit |= same
            ident[same] = value
        return hit, ident

    def _parse_group(self, buf: np.ndarray, starts: np.ndarray, stride: int, p: Prefix, extended: bool, fd: bool,
                     nchars: int | np.ndarray, known: np.ndarray | None) -> tuple[FrameBatch, np.ndarray]:
        """Parse lines that share prefix, identifier length and FD-ness: frames of the good rows, and the mask.

        ``stride``: the lines are the whole chunk, that far apart, and are parsed in place; 0: they are
        first copied together into rows just wide enough. ``known``: their identifiers, if already found.
        """
        id_len = 8 if extended else 3
        data_col = p.iface_end + 1 + id_len + (3 if fd else 1)
        data_chars = int(nchars if isinstance(nchars, int) else nchars.max())
        base = int(starts[0])
        if not stride:
            stride = -(-(data_col + data_chars) // 8) * 8 + 8  # every word load stays inside its row
            window = np.lib.stride_tricks.sliding_window_view(buf, stride)
            buf, base = window[starts].reshape(-1), 0
        n = starts.size
        out = FrameBatch(np.empty(n, np.float64), np.empty(n, np.uint32) if known is None else known,
                         np.empty(n, np.uint8), np.zeros((n, FD_BYTES if fd else CLASSIC_BYTES), np.uint8),
                         np.full(n, extended))
        good = np.empty(n, dtype=bool)
        for lo in range(0, n, _SUB_ROWS):
            m = min(_SUB_ROWS, n - lo)
            cols = Columns(buf, base + lo * stride, m, stride)
            count = nchars if isinstance(nchars, int) else nchars[lo : lo + m]
            _parse_block(cols, p, extended, data_col, count, data_chars, known is None, out, lo)
            np.equal(cols.bad, 0, out=good[lo : lo + m])
        return (out if bool(good.all()) else out.select(good)), good

    def _slow(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, rows: np.ndarray,
              first_line_no: int) -> tuple[FrameBatch, np.ndarray]:
        slow = SlowLines()
        for r in rows.tolist():
            slow.add(r, bytes(buf[starts[r] : ends[r] + 1]), first_line_no + r, self.stats, self.wanted)
        return slow.batch(), np.asarray(slow.rows, dtype=np.int64)


def _parse_block(cols: Columns, p: Prefix, extended: bool, data_col: int, nchars: int | np.ndarray,
                 data_chars: int, parse_ids: bool, out: FrameBatch, lo: int) -> None:
    """Timestamps, identifiers (if ``parse_ids``) and payloads of one block of rows into ``out`` from row ``lo``;
    rows that do not parse are marked in ``cols.bad``."""
    n = cols.n
    hi = lo + n
    part = np.empty(n, U64)
    if parse_ids:
        ident = cols.hex(p.iface_end + 1, 8 if extended else 3, part, high=True).astype(np.uint32).byteswap()
        if extended:
            cols.bad |= (ident & np.uint32(CAN_ERR_FLAG)).astype(U64)  # error frames: the slow way counts them
        out.arbitration_id[lo:hi] = ident
    ticks = timestamp_ticks(cols, p)
    cols.bad |= (ticks >= U64(EXACT_FLOAT_INT)).astype(U64)
    timestamp_s = out.timestamp_s[lo:hi]
    np.copyto(timestamp_s, ticks, casting="unsafe")
    timestamp_s /= float(10 ** (p.close - p.dot - 1))
    data = out.data[lo:hi].view(np.uint32)
    for k in range(0, data_chars, 8):
        if isinstance(nchars, int):
            data[:, k // 8] = cols.hex(data_col + k, min(8, nchars - k), part, high=False)
        else:
            data[:, k // 8] = cols.hex_upto(data_col + k, np.clip(nchars - k, 0, 8), part)
    out.dlc[lo:hi] = nchars // 2


def timestamp_ticks(cols: Columns, p: Prefix) -> np.ndarray:
    """The timestamp as an integer count of its last digit's unit: the digits either side of the dot read as
    one number, eight at a time from the right (a word that straddles the dot is spliced together)."""
    n_int, n_frac = p.dot - 1, p.close - p.dot - 1
    total = n_int + n_frac

    def col(i: int) -> int:  # column of digit i of the run
        return 1 + i if i < n_int else p.dot + 1 + (i - n_int)

    ticks = np.zeros(cols.n, U64)
    part = np.empty(cols.n, U64)
    for j, end in enumerate(range(total, 0, -8)):
        a = max(0, end - 8)
        count = end - a
        if a < n_int < end:
            word = cols.spliced(col(a), n_int - a, p.dot + 1, end - n_int)
        else:
            word = cols.load(col(a), cols.t)
        value = cols.digits_of(word, count, part)
        if j:
            value *= U64(10 ** (8 * j))
        ticks += value
    return ticks


def _in_file_order(parts: list[tuple[FrameBatch, np.ndarray]]) -> FrameBatch:
    parts = [(b, i) for b, i in parts if i.size]
    if not parts:
        return FrameBatch.empty()
    if len(parts) == 1:  # one group's rows: picked in file order, no copy needed
        return parts[0][0]
    batch = FrameBatch.concat(p for p, _ in parts)
    line_idx = np.concatenate([i for _, i in parts])
    if len(parts) == 1 or bool(np.all(line_idx[1:] > line_idx[:-1])):
        return batch
    return batch.select(np.argsort(line_idx, kind="stable"))
