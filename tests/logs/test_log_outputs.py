"""Where the log commands write: a converted profile is whole or absent (the previous one kept), a recording
or a capture stays valid to its last complete frame or row; every failure is one line."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import pandas as pd
import pytest
from conftest import write_messages

from hil_ecu.logs.vcds import read_vcds

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def drive_log(tmp_path_factory, messages):
    return write_messages(tmp_path_factory.mktemp("out") / "drive.log", messages)


# -- log convert: a whole file ----------------------------------------------------------------------------
def test_convert_to_a_read_only_file_system_keeps_the_file(cli, drive_log, dbc_path, readonly_fs):
    target = readonly_fs / "existing.txt"
    cli("log", "convert", drive_log, "--dbc", dbc_path, "--out", readonly_fs / "p.csv").assert_one_line_error(
        "read-only file system")
    assert target.read_text() == "keep me\n" and sorted(p.name for p in readonly_fs.iterdir()) == ["existing.txt"]


def test_convert_to_a_full_disk_leaves_no_partial_profile(cli, drive_log, dbc_path, full_fs):
    out = full_fs / "p.csv"
    cli("log", "convert", drive_log, "--dbc", dbc_path, "--rate-hz", "100", "--out", out).assert_one_line_error(
        "no space left on device", "p.csv")
    assert list(full_fs.iterdir()) == []  # neither the profile nor its temporary file


@pytest.mark.parametrize("where", ["folder", "missing"])
def test_convert_to_a_folder_or_a_missing_folder(cli, drive_log, dbc_path, tmp_path, where):
    out = tmp_path if where == "folder" else tmp_path / "nope" / "p.csv"
    cli("log", "convert", drive_log, "--dbc", dbc_path, "--out", out).assert_one_line_error(
        "is a directory" if where == "folder" else "does not exist")


@pytest.fixture(scope="module")
def big_log(tmp_path_factory) -> Path:
    """Half an hour of two messages at 100 Hz (17 MB): converting it to a 100 Hz profile takes about a second."""
    import numpy as np

    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_convert import candump_lines

    path = tmp_path_factory.mktemp("big") / "run.log"
    with open(path, "wb") as f:
        for start in range(0, 1800, 600):
            ticks = np.arange(start * 100, (start + 600) * 100, dtype=np.int64)
            t_us = (1_700_000_000 * 1_000_000 + ticks[:, None] * 10_000 + 100 * np.arange(2)[None, :]).reshape(-1)
            ids = np.tile(np.array([0x140, 0x160]), ticks.size)
            f.write(candump_lines(ids, t_us, np.full((t_us.size, 8), 0x11, dtype=np.uint8)))
    return path


def _signals_as_from_a_terminal() -> None:
    """SIGINT and SIGTERM at their defaults in the converter, as in a shell's foreground command. A command started
    in the background of a script (``pytest ... &``) inherits SIGINT ignored, and Python then never raises
    KeyboardInterrupt: the converter would rightly ignore the test's Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _opened(pid: int, path: Path) -> bool:
    try:
        return any(os.readlink(f"/proc/{pid}/fd/{fd}") == str(path) for fd in os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "phase"), [(signal.SIGTERM, "reading"), (signal.SIGINT, "writing")])
def test_a_signal_during_convert_leaves_the_previous_profile(tmp_path, big_log, sig, phase):
    """SIGTERM while the log is read, Ctrl-C while the profile is written (its temporary file exists):
    the previous profile stays as it was, nothing else is left behind, and the exit status says why."""
    out = tmp_path / "existing.csv"
    before = b"time_s,speed_kmh,power_kw\n0,1,2\n1,1,2\n"
    late: list[str] = []
    for _attempt in range(3):  # a heavily loaded machine may deliver the signal only after the conversion ended
        out.write_bytes(before)
        proc = subprocess.Popen([sys.executable, "-m", "hil_ecu", "log", "convert", str(big_log), "--rate-hz", "100",
                                 "--allow-missing", "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                                preexec_fn=_signals_as_from_a_terminal)

        def reached(proc: subprocess.Popen = proc) -> bool:
            if phase == "reading":
                return _opened(proc.pid, big_log) and not list(tmp_path.glob(".existing.csv.*"))
            return bool(list(tmp_path.glob(".existing.csv.*.part")))

        deadline = time.monotonic() + 60
        while not reached() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is None, f"conversion ended before it was interrupted: {proc.communicate()}"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert [p.name for p in tmp_path.iterdir()] == ["existing.csv"]  # no temporary file left, ever
        if proc.returncode == 0:  # too late: then the new profile is complete
            assert len(pd.read_csv(out)) == 180_000, err
            late.append(err.strip()[-300:])
            continue
        assert proc.returncode == (143 if sig == signal.SIGTERM else 130), err
        assert "interrupted" in err and "Traceback" not in err
        assert out.read_bytes() == before
        break
    else:
        pytest.fail(f"the signal never arrived during the conversion (its output each time: {late})")


# -- log record: a stream ----------------------------------------------------------------------------------
def _record_with_sender(cli, monkeypatch, out, frames: int, channel: str, *extra):
    import hil_ecu.logs.record as record_module

    ready = threading.Event()
    real = record_module.record
    monkeypatch.setattr(record_module, "record", lambda *a, **k: real(*a, ready=ready, **k))

    def send() -> None:
        noise = random.Random(1)  # payloads that do not compress away (BLF)
        with can.Bus(interface="virtual", channel=channel) as bus:
            ready.wait(10)
            for i in range(frames):
                data = bytes([i % 256]) + noise.randbytes(7)
                bus.send(can.Message(arbitration_id=0x140 + i % 3, data=data, is_extended_id=False))

    sender = threading.Thread(target=send)
    sender.start()
    try:
        return cli("log", "record", "--out", out, "--interface", "virtual", "--channel", channel, *extra)
    finally:
        ready.set()
        sender.join()


@pytest.mark.parametrize("ext", ["log", "asc", "csv", "blf"])
def test_record_on_a_full_disk_keeps_a_valid_file(cli, monkeypatch, full_fs, ext):
    out = full_fs / f"rec.{ext}"
    sent = 20000
    # channel names end in a letter: python-can's MF4/BLF writers read trailing digits as a channel number
    result = _record_with_sender(cli, monkeypatch, out, sent, f"hil-full-{os.getpid()}-{ext}", "--count", str(sent))
    result.assert_one_line_error("no space left on device", f"rec.{ext}", "kept the")
    kept = int(result.err.split("kept the ")[1].split()[0].replace(",", ""))
    frames = list(can.LogReader(str(out)))  # reads to the end without error
    assert 0 < kept == len(frames) < sent
    assert [m.data[0] for m in frames] == [i % 256 for i in range(kept)]


def test_record_mf4_on_a_full_disk_leaves_no_broken_file(cli, monkeypatch, full_fs):
    out = full_fs / "rec.mf4"
    result = _record_with_sender(cli, monkeypatch, out, 20000, f"hil-full-{os.getpid()}-mf4", "--count", "20000")
    result.assert_one_line_error("no space left on device", "rec.mf4")
    assert not out.exists()


def test_record_refuses_unwritable_outputs_before_opening_the_bus(cli, tmp_path, readonly_fs, monkeypatch):
    import hil_ecu.logs.record as record_module

    opened = []
    monkeypatch.setattr(record_module, "bus_from_args", lambda args: opened.append(args))
    bus = ("--interface", "virtual", "--channel", "hil-rec-refuse", "--count", "1")
    cli("log", "record", "--out", readonly_fs / "r.log", *bus).assert_one_line_error("read-only file system")
    cli("log", "record", "--out", tmp_path, *bus).assert_one_line_error("is a directory")
    cli("log", "record", "--out", tmp_path / "nope" / "r.log", *bus).assert_one_line_error("does not exist")
    assert opened == []


# -- log capture: a stream of VCDS rows --------------------------------------------------------------------
def test_capture_on_a_full_disk_keeps_every_complete_row(full_fs):
    from hil_ecu.errors import OutputError
    from hil_ecu.logs.vcds import SlotSpec, VcdsWriter

    out = full_fs / "cap.csv"
    slots = [SlotSpec(1, k, f"Value {k}", "km/h") for k in range(12)]
    rows = 0
    with pytest.raises(OutputError, match="no space left on device") as failure, VcdsWriter(out, slots) as writer:
        for i in range(100000):
            writer.write_row([(0.1 * i, float(i))] * 12)
            rows += 1
    assert f"kept the {rows:,} rows" in str(failure.value)
    log = read_vcds(out)  # the file is a valid VCDS log of every row that was reported written
    assert log.fields[0].values.size == rows and log.fields[11].values[-1] == rows - 1


def test_capture_refuses_unwritable_outputs(cli, tmp_path, readonly_fs):
    bus = ("--interface", "virtual", "--channel", "hil-cap-refuse", "--blocks", "engine", "--duration", "1")
    cli("log", "capture", "--out", readonly_fs / "c.csv", *bus).assert_one_line_error("read-only file system")
    cli("log", "capture", "--out", tmp_path / "nope" / "c.csv", *bus).assert_one_line_error("does not exist")


def test_profile_written_through_a_temporary_file(cli, drive_log, dbc_path, tmp_path, monkeypatch):
    """While the profile is written, only a temporary file beside it exists; the target appears complete."""
    seen = []
    real = pd.DataFrame.to_csv

    def watching(self, path, *a, **k):
        seen.append((Path(path).name, sorted(p.name for p in tmp_path.iterdir())))
        return real(self, path, *a, **k)

    monkeypatch.setattr(pd.DataFrame, "to_csv", watching)
    out = tmp_path / "p.csv"
    assert cli("log", "convert", drive_log, "--dbc", dbc_path, "--out", out).code == 0
    name, present = seen[0]
    assert name.startswith(".p.csv.") and name.endswith(".part") and "p.csv" not in present
    assert len(pd.read_csv(out)) == 12
