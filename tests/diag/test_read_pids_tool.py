"""tools/read_pids.py against the running servers (in-process virtual bus)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[2] / "tools" / "read_pids.py"


@pytest.fixture(scope="module")
def read_pids():
    spec = importlib.util.spec_from_file_location("read_pids_tool", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_table_output(read_pids, rig, channel, capsys):
    assert read_pids.main(["RPM", "0x62", "hybrid_soc", "--interface", "virtual", "--channel", channel]) == 0
    out = capsys.readouterr().out
    assert "RPM" in out and "2200.0" in out and "hybrid_soc" in out and "56.0" in out


def test_csv_block_at_rate(read_pids, rig, channel, capsys):
    argv = ["--block", "engine", "--rate-hz", "50", "--count", "5", "--csv", "--interface", "virtual", "--channel", channel]
    assert read_pids.main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("time_s,engine_speed [/min],engine_torque [Nm]")
    assert len(lines) == 6


def test_no_response_one_line(read_pids, channel, capsys):
    assert read_pids.main(["RPM", "--timeout", "0.2", "--interface", "virtual", "--channel", channel + "-none"]) == 2
    assert capsys.readouterr().err.strip() == "read_pids: error: no response from ECM at 0x7E0 within 0.2 s"


def test_list_and_unknown(read_pids, capsys):
    assert read_pids.main(["--list"]) == 0
    assert "engine_speed" in capsys.readouterr().out
    assert read_pids.main(["NOPE"]) == 2
