"""The chunked candump parser against python-can's reader, and its handling of bad lines."""

from __future__ import annotations

import can
import numpy as np
import pytest

from hil_ecu.logs.candump import CandumpStats, read_candump
from hil_ecu.logs.frames import FrameBatch

MIXED = b"""(1700000000.000100) vcan0 123#DEADBEEF
(1700000000.000200) vcan0 123#deadbeefcafe0102
(1700000000.000300) can1 12345678#0102 R
(1700000000.000400) vcan0 7FF# T
(1700000000.000500) vcan0 321#R
(1700000000.000600) vcan0 456##1000102030405060708090A0B
(1700000000.000700) vcan0 20000080#0000000000000000
(1700000000.000800) vcan0 123#DEADBEEF\r
(1700000000.000900) vcan0 1AB#0011223344556677
"""


def _frames(path, **kw) -> tuple[FrameBatch, CandumpStats]:
    stats = CandumpStats()
    return FrameBatch.concat(read_candump(path, stats=stats, **kw)), stats


@pytest.mark.parametrize("chunk", [64, 100, 1 << 20])
def test_mixed_lines_match_python_can(tmp_path, chunk):
    path = tmp_path / "mixed.log"
    path.write_bytes(MIXED * 50)
    got, stats = _frames(path, chunk_bytes=chunk)
    want = [m for m in can.LogReader(str(path)) if not (m.is_remote_frame or m.is_error_frame)]
    assert len(got) == len(want) and stats.garbage == 0 and stats.remote == 50 and stats.error_frames == 50
    for i, m in enumerate(want):
        assert got.timestamp_s[i] == m.timestamp and got.arbitration_id[i] == m.arbitration_id
        assert got.data[i, : got.dlc[i]].tobytes() == bytes(m.data) and got.is_extended[i] == m.is_extended_id


def test_wanted_ids_filter_keeps_file_order(tmp_path):
    path = tmp_path / "mixed.log"
    path.write_bytes(MIXED * 20)
    got, stats = _frames(path, wanted_ids={0x123, 0x1AB})
    assert set(got.arbitration_id.tolist()) == {0x123, 0x1AB} and len(got) == 80
    assert np.all(np.diff(got.timestamp_s) != 0) and stats.skipped > 0


def test_garbage_is_counted_with_the_first_line(tmp_path):
    good = b"(1700000000.000100) vcan0 123#0011223344556677\n"
    lines = [good] * 10 + [b"(1700000000.0002x0) vcan0 123#0011223344556677\n", b"hello\n", good,
                           b"(1700000000.000300) vcan0 123#00112233445566ZZ\n", good[:20]]
    path = tmp_path / "g.log"
    path.write_bytes(b"".join(lines))
    got, stats = _frames(path)
    assert len(got) == 11 and stats.garbage == 4 and stats.first_garbage_line == 11


def test_large_log_matches_python_can(tmp_path):
    rng = np.random.default_rng(3)
    n = 40000
    ids = rng.choice([0x100, 0x200, 0x7FF, 0x18FF50E5], n)
    lens = rng.integers(0, 9, n)
    with open(tmp_path / "big.log", "w") as f:
        for i in range(n):
            width = 8 if ids[i] > 0x7FF else 3
            f.write(f"({1700000000 + i * 0.001:.6f}) vcan0 {ids[i]:0{width}X}#{rng.bytes(lens[i]).hex().upper()}\n")
    got, stats = _frames(tmp_path / "big.log", chunk_bytes=65536)
    want = list(can.LogReader(str(tmp_path / "big.log")))
    assert len(got) == n == stats.frames
    np.testing.assert_array_equal(got.timestamp_s, [m.timestamp for m in want])
    np.testing.assert_array_equal(got.arbitration_id, [m.arbitration_id for m in want])
    assert all(got.data[i, : got.dlc[i]].tobytes() == bytes(m.data) for i, m in enumerate(want))
