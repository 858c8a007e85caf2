"""Converting a candump log in line-aligned byte ranges, side by side in forked workers, changes nothing."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import write_messages

from hil_ecu.errors import LogFormatError
from hil_ecu.logs.candump import CandumpStats, read_candump
from hil_ecu.logs.convert import ConvertOptions, convert
from hil_ecu.logs.frames import FrameBatch
from hil_ecu.logs.parallel import line_ranges, map_forked


@pytest.fixture
def bad_log(tmp_path, messages):
    """The drive with three garbage lines, the first at line 41."""
    lines = write_messages(tmp_path / "drive.log", messages).read_bytes().splitlines(keepends=True)
    lines[40:40] = [b"### not a frame\n", b"(17000x0000.000100) vcan0 100#00\n"]
    lines.insert(len(lines) * 3 // 4, b"(1700000000.5) vcan0 100#0011223344556677ZZ\n")
    path = tmp_path / "bad.log"
    path.write_bytes(b"".join(lines))
    return path


@pytest.mark.parametrize("parts", [1, 2, 3, 7])
def test_ranges_start_at_lines_and_cover_the_file(tmp_path, parts):
    data = b"short\n" + b"x" * 5000 + b"\n" + b"".join(b"%d\n" % i for i in range(300)) + b"no newline"
    path = tmp_path / "t.log"
    path.write_bytes(data)
    ranges = line_ranges(path, parts)
    assert ranges[0][0] == 0 and ranges[-1][1] == len(data) and len(ranges) <= parts
    for (_, stop), (start, _) in zip(ranges[:-1], ranges[1:], strict=True):
        assert stop == start and data[start - 1 : start] == b"\n"


def test_ranges_read_and_merged_equal_one_read(bad_log):
    whole_stats = CandumpStats()
    whole = FrameBatch.concat(read_candump(bad_log, stats=whole_stats, chunk_bytes=4096))
    merged, parts = CandumpStats(), []
    for byte_range in line_ranges(bad_log, 5):
        stats = CandumpStats()
        parts.extend(read_candump(bad_log, stats=stats, chunk_bytes=4096, byte_range=byte_range))
        merged.merge(stats)
    got = FrameBatch.concat(parts)
    np.testing.assert_array_equal(got.timestamp_s, whole.timestamp_s)
    np.testing.assert_array_equal(got.data, whole.data)
    assert merged == whole_stats and merged.first_garbage_line == 41 and merged.garbage == 3


@pytest.mark.parametrize("workers", [2, 3])
def test_workers_give_the_profile_and_notes_of_one_pass(bad_log, dbc_path, workers):
    def run(n: int):
        return convert([bad_log], ConvertOptions(dbc=dbc_path, workers=n, chunk_bytes=8192))

    one, many = run(1), run(workers)
    assert many.frames == one.frames and many.notes == one.notes and "first at line 41" in one.notes[0]
    assert list(many.profile.columns) == list(one.profile.columns)
    np.testing.assert_allclose(many.profile.to_numpy(), one.profile.to_numpy(), rtol=1e-12, atol=1e-12)


def test_strict_names_the_first_bad_line_with_workers(bad_log, dbc_path):
    with pytest.raises(LogFormatError, match="bad.log: line 41: not a candump frame"):
        convert([bad_log], ConvertOptions(dbc=dbc_path, workers=3, chunk_bytes=8192, strict=True))


def test_progress_adds_up_to_the_file_size(bad_log, dbc_path):
    steps: list[int] = []
    convert([bad_log], ConvertOptions(dbc=dbc_path, workers=2, chunk_bytes=8192,
                                      progress=lambda name, total: steps.append))
    assert sum(steps) == bad_log.stat().st_size and len(steps) > 1


def _fails_on_odd(x: int) -> int:
    if x % 2:
        raise LogFormatError(f"odd {x}")
    return x * 10


def test_map_forked_keeps_order_and_raises_a_child_error():
    assert map_forked(_fails_on_odd, [0, 2, 4]) == [0, 20, 40]
    with pytest.raises(LogFormatError, match="odd 3"):
        map_forked(_fails_on_odd, [0, 2, 3])
    with pytest.raises(LogFormatError, match="odd 1"):
        map_forked(_fails_on_odd, [1, 2])


def _pid(_: int) -> int:
    import os

    return os.getpid()


def test_map_forked_runs_the_other_items_in_children():
    import os

    pids = map_forked(_pid, [0, 1, 2])
    assert pids[0] == os.getpid() and len(set(pids)) == 3
