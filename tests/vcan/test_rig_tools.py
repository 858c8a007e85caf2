"""The rig on real SocketCAN: one `hil-ecu serve` on vcan0 with the real CAN and diagnostics tools against it.

One full rig serves the whole module, since a Python start costs 20-40 s under qemu's TCG: candump and
cantools read its frames, kernel ISO-TP (can-utils, udsoncan) and tools/read_pids.py its diagnostics,
the log tools record, capture and convert it, and an ECM-only node on vcan1 is fed a canplayer replay of
its frames. The rig drives a constant 50 km/h with the battery at 40 %, so the genset's engine runs and
every answer carries a value that differs from a node's idle default. Both rigs run at half real time
(`--time-scale 0.5`), which halves their CPU load while the tools' Python processes start.

Testers of one ECU never overlap in time (they would take each other's answers and flow controls): the
can-utils requests go to the ECM before the Python tools start, read_pids asks the EMS, udsoncan the
TEM, and `log capture` the ECM after that.
"""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import can
import cantools
import isotp
import pytest
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import IsoTPSocketConnection

from hil_ecu.cli import main as hil_ecu_main
from hil_ecu.diag import measuring

from .conftest import REPO, Background, Proc, find_tool, receivers, wait_receiver

pytestmark = pytest.mark.vcan

CHANNEL, REPLAY_CHANNEL = "vcan0", "vcan1"
DBC_PATH = REPO / "dbc" / "series_hybrid.dbc"
TRACE = "time_s,speed_kmh\n0,0\n4,50\n36000,50\n"
VEHICLE = "[battery]\nsoc_initial = 0.40\n"
ECM, TEM = (0x7E0, 0x7E8), (0x7E5, 0x7ED)
VIN = b"WHL0ECU5SRHYB4789"
ECM_ENGINE, EG_STATUS, VEH_STATUS, TEM_STATUS, BMS_STATUS = 0x140, 0x130, 0x160, 0x120, 0x150
#: What the ECM node consumes (VEH_Status, EMS_Status, EG_Status, EG_Limits) and the rest the VEH, EMS and EG send.
REPLAYED_IDS = frozenset({0x160, 0x3A0, 0x100, 0x110, 0x300, 0x310, 0x130, 0x230})
TIME_SCALE = 0.5
DUMP_FRAMES = 1500  # about 4.5 s of the rig's 660 frames/s at half real time
START_TIMEOUT_S = 300.0
TOOL_TIMEOUT_S = 300.0
RECORD_S, CAPTURE_S = 8, 12


@dataclass
class Rig:
    """The module's running processes and what was captured from them at start."""

    serve: Proc
    ecm_only: Proc
    dump: Path
    workdir: Path


@dataclass
class Tools:
    """The Python tools started together against the running rig (their imports overlap)."""

    read_pids: Proc
    record: Proc
    capture: Proc
    decode: Proc
    record_out: Path
    capture_out: Path


def hexline(data: bytes) -> str:
    return " ".join(f"{b:02X}" for b in data)


def socketcan(channel: str, ids: Iterable[int]) -> can.BusABC:
    filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
    return can.Bus(interface="socketcan", channel=channel, can_filters=filters)


REPLAY_SETTLE_S = 30.0


@contextlib.contextmanager
def bus_window(channel: str, ids: Iterable[int]) -> Iterator[list[can.Message]]:
    """Frames of `ids` seen while the block runs (and a short tail), collected off the socket continuously."""
    got: list[can.Message] = []
    bus = socketcan(channel, ids)
    notifier = can.Notifier(bus, [got.append], timeout=0.05)
    try:
        yield got
        time.sleep(0.5)
    finally:
        notifier.stop()
        bus.shutdown()


def signal_values(db: cantools.database.Database, frames: Iterable[can.Message], frame_id: int, name: str) -> list[float]:
    return [float(db.decode_message(m.arbitration_id, m.data)[name]) for m in frames if m.arbitration_id == frame_id]


def isotp_once(channel: str, ids: tuple[int, int], payload: bytes, timeout: float) -> bytes | None:
    """One request/answer with can-utils: isotprecv waits for the ECU's answer, isotpsend sends the request."""
    tx, rx = ids
    before = receivers(rx, "isotp", channel)
    recv = subprocess.Popen([find_tool("isotprecv"), "-s", f"{tx:X}", "-d", f"{rx:X}", "-p", "AA:", channel],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_receiver(rx, "isotp", channel, count=before + 1)
        send = subprocess.run([find_tool("isotpsend"), "-s", f"{tx:X}", "-d", f"{rx:X}", "-p", "AA:", "-b", channel],
                              input=hexline(payload), text=True, capture_output=True, timeout=30)
        assert send.returncode == 0, send.stderr
        try:
            out, err = recv.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        assert recv.returncode == 0, err
        return bytes.fromhex(out)
    finally:
        if recv.poll() is None:
            recv.kill()
        recv.communicate()


def ask(channel: str, ids: tuple[int, int], payload: bytes, attempts: int = 3, timeout: float = 10.0) -> bytes:
    """A request that must be answered; a guest stalled by qemu may miss one, so it is asked again."""
    for _ in range(attempts):
        answer = isotp_once(channel, ids, payload, timeout)
        if answer is not None:
            return answer
    pytest.fail(f"no answer to {hexline(payload)} from 0x{ids[0]:X} on {channel} in {attempts} attempts")


def wait_started(proc: Proc, bus: can.BusABC, ready: Callable[[can.Message], bool], what: str) -> None:
    """Read the bus until `ready(frame)` holds; fail early if the process dies."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        assert proc.alive(), f"{proc.name} exited {proc.popen.returncode} before {what}:\n{proc.stderr[-3000:]}"
        msg = bus.recv(timeout=1.0)
        if msg is not None and ready(msg):
            return
    pytest.fail(f"{proc.name}: no {what} after {START_TIMEOUT_S:g} s")


@pytest.fixture(scope="module")
def db() -> cantools.database.Database:
    return cantools.database.load_file(str(DBC_PATH), strict=True)


@pytest.fixture(scope="module")
def rig(background: Background, tmp_path_factory: pytest.TempPathFactory, db: cantools.database.Database) -> Rig:
    """`hil-ecu serve` (every node) on vcan0 and `serve --nodes ecm` on vcan1, both running, and a candump of vcan0."""
    work = tmp_path_factory.mktemp("rig")
    (work / "trace.csv").write_text(TRACE)
    (work / "vehicle.toml").write_text(VEHICLE)
    with socketcan(CHANNEL, [VEH_STATUS]) as main_bus, socketcan(REPLAY_CHANNEL, [ECM_ENGINE]) as replay_bus:
        serve = background.hil_ecu("serve", "serve", "--interface", "socketcan", "--channel", CHANNEL,
                                   "--cycle", str(work / "trace.csv"), "--vehicle", str(work / "vehicle.toml"),
                                   "--time-scale", str(TIME_SCALE), "--json")
        ecm_only = background.hil_ecu("ecm-only", "serve", "--nodes", "ecm", "--interface", "socketcan",
                                      "--channel", REPLAY_CHANNEL, "--time-scale", str(TIME_SCALE), "--json")
        moving = lambda m: db.decode_message(m.arbitration_id, m.data)["VehicleSpeed"] > 40.0  # noqa: E731
        wait_started(serve, main_bus, moving, "VEH_Status above 40 km/h on vcan0")
        wait_started(ecm_only, replay_bus, lambda m: True, "ECM_Engine on vcan1")
    dump = work / "rig.log"
    with open(dump, "w") as out:
        candump = subprocess.run([find_tool("candump"), "-L", "-n", str(DUMP_FRAMES), CHANNEL], stdout=out,
                                 stderr=subprocess.PIPE, text=True, timeout=120)
    assert candump.returncode == 0, candump.stderr
    return Rig(serve, ecm_only, dump, work)


@pytest.fixture(scope="module")
def tools(rig: Rig, background: Background) -> Tools:
    """read_pids, log record, log capture and cantools decode, started at once once the ECM requests are done."""
    record_out, capture_out = rig.workdir / "record.log", rig.workdir / "trip.csv"
    bus = ("--interface", "socketcan", "--channel", CHANNEL)
    read_pids = background.start("read_pids", [sys.executable, str(REPO / "tools" / "read_pids.py"), "--block", "hybrid",
                                                "--timeout", "5", *bus])
    record = background.hil_ecu("record", "log", "record", "--out", str(record_out), "--duration", str(RECORD_S), *bus)
    capture = background.hil_ecu("capture", "log", "capture", "--blocks", "engine,vehicle", "--rate-hz", "1",
                                 "--out", str(capture_out), "--duration", str(CAPTURE_S), *bus)
    decode = background.start("decode", [sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
                              stdin=rig.dump)
    return Tools(read_pids, record, capture, decode, record_out, capture_out)


def test_isotp_obd_mode01_engine_speed_is_the_bus_value(rig: Rig, db: cantools.database.Database) -> None:
    """Kernel ISO-TP from can-utils gets `41 0C` with the rpm the ECM puts in ECM_Engine meanwhile."""
    with bus_window(CHANNEL, [ECM_ENGINE]) as frames:
        answer = ask(CHANNEL, ECM, bytes([0x01, 0x0C]))
    assert answer[:2] == bytes([0x41, 0x0C]) and len(answer) == 4, hexline(answer)
    rpm = int.from_bytes(answer[2:4], "big") / 4
    bus_rpm = signal_values(db, frames, ECM_ENGINE, "EngineSpeed")
    assert bus_rpm, "no ECM_Engine frames during the request"
    assert rpm > 0 and min(bus_rpm) - 0.25 <= rpm <= max(bus_rpm) + 0.25, (rpm, sorted(set(bus_rpm)))


def test_isotp_uds_reads_engine_speed_did_and_multiframe_vin(rig: Rig, db: cantools.database.Database) -> None:
    """`22 20 70` answers the measuring value's encoding; `22 F1 90` comes back segmented with flow control."""
    with bus_window(CHANNEL, [ECM_ENGINE]) as frames:
        answer = ask(CHANNEL, ECM, bytes([0x22, 0x20, 0x70]))
    assert answer[:3] == bytes([0x62, 0x20, 0x70]) and len(answer) == 5, hexline(answer)
    rpm = measuring.BY_DID[0x2070].decode(answer[3:])
    bus_rpm = signal_values(db, frames, ECM_ENGINE, "EngineSpeed")
    assert bus_rpm and min(bus_rpm) - 0.25 <= rpm <= max(bus_rpm) + 0.25, (rpm, sorted(set(bus_rpm)))

    with bus_window(CHANNEL, [ECM[0], ECM[1]]) as diag:
        answer = ask(CHANNEL, ECM, bytes([0x22, 0xF1, 0x90]))
    assert answer == bytes([0x62, 0xF1, 0x90]) + VIN, hexline(answer)
    kinds = [(m.arbitration_id, m.data[0] >> 4) for m in diag]
    assert (ECM[1], 1) in kinds and (ECM[0], 3) in kinds and (ECM[1], 2) in kinds, kinds  # FF, FC, CF
    assert all(len(m.data) == 8 for m in diag if m.arbitration_id == ECM[1]), "answers are padded to 8 bytes"


def test_udsoncan_over_kernel_isotp_socket_reads_measuring_values(
    rig: Rig, tools: Tools, db: cantools.database.Database,
) -> None:
    """udsoncan's IsoTPSocketConnection with the measuring codecs reads the TEM block the bus agrees with."""
    block = measuring.block("traction")
    dids = [measuring.VALUES[name].did for name in block.values]
    config = dict(udsoncan.configs.default_client_config)
    config.update(data_identifiers=measuring.codecs("tem"), request_timeout=20.0, p2_timeout=10.0,
                  p2_star_timeout=20.0, use_server_timing=False)
    conn = IsoTPSocketConnection(CHANNEL, isotp.Address(txid=TEM[0], rxid=TEM[1]))
    with bus_window(CHANNEL, [TEM_STATUS, BMS_STATUS]) as frames, Client(conn, config=config) as client:
        values = client.read_data_by_identifier(dids).service_data.values
    got = {name: values[measuring.VALUES[name].did] for name in block.values}
    expected = {
        "tem_torque": signal_values(db, frames, TEM_STATUS, "TemTorqueActual"),
        "tem_speed": signal_values(db, frames, TEM_STATUS, "TemSpeed"),
        "tem_hv_voltage": signal_values(db, frames, BMS_STATUS, "HvbVoltage"),
    }
    assert set(got) == set(expected)
    for name, bus_values in expected.items():
        scale = measuring.VALUES[name].scale
        assert bus_values, f"no frames for {name}"
        assert min(bus_values) - scale <= got[name] <= max(bus_values) + scale, (name, got[name], sorted(set(bus_values)))
    assert got["tem_speed"] > 0 and got["tem_hv_voltage"] > 300


def test_canplayer_replay_drives_the_ecm_only_node(rig: Rig, tools: Tools, db: cantools.database.Database) -> None:
    """Frames recorded from the full rig, replayed into a lone ECM node, become its ECM_Engine and OBD answers."""
    with bus_window(REPLAY_CHANNEL, [ECM_ENGINE]) as before:
        idle = ask(REPLAY_CHANNEL, ECM, bytes([0x01, 0x0C, 0x0D]))
    assert set(signal_values(db, before, ECM_ENGINE, "EngineSpeed")) == {0.0}
    assert idle == bytes([0x41, 0x0C, 0x00, 0x00, 0x0D, 0x00]), hexline(idle)

    replay = rig.workdir / "replay.log"
    lines = [line for line in rig.dump.read_text().splitlines()
             if (m := re.fullmatch(r"\(\d+\.\d+\) \S+ ([0-9A-F]{3})#[0-9A-F]*", line)) and int(m[1], 16) in REPLAYED_IDS]
    replay.write_text("\n".join(lines) + "\n")
    last: dict[int, dict[str, float]] = {}
    for line in lines:
        frame_id, data = line.split()[2].split("#")
        last[int(frame_id, 16)] = db.decode_message(int(frame_id, 16), bytes.fromhex(data), decode_choices=False)
    eg_rpm, speed = float(last[EG_STATUS]["EgSpeed"]), float(last[VEH_STATUS]["VehicleSpeed"])
    assert eg_rpm > 0 and speed > 40, (eg_rpm, speed)

    player = subprocess.run([find_tool("canplayer"), "-I", str(replay), f"{REPLAY_CHANNEL}={CHANNEL}"],
                            capture_output=True, text=True, timeout=120)
    assert player.returncode == 0, player.stderr
    # the lone ECM may still work through the replay's last frames when canplayer returns (a slow guest's loop
    # runs late): watch until its ECM_Engine frames all carry the last replayed engine speed and its OBD answer the
    # last vehicle speed (the engine's may have been steady for seconds while the car still accelerated), within
    # REPLAY_SETTLE_S
    settle_by = time.monotonic() + REPLAY_SETTLE_S
    while True:
        with bus_window(REPLAY_CHANNEL, [ECM_ENGINE]) as after:
            answer = ask(REPLAY_CHANNEL, ECM, bytes([0x01, 0x0C, 0x0D]))
        speeds = set(signal_values(db, after, ECM_ENGINE, "EngineSpeed"))
        settled = speeds == {eg_rpm} and len(answer) == 6 and abs(answer[5] - speed) <= 1
        if settled or time.monotonic() > settle_by:
            break
    assert speeds == {eg_rpm}
    assert answer[:2] == bytes([0x41, 0x0C]) and answer[4:5] == bytes([0x0D]) and len(answer) == 6, hexline(answer)
    assert int.from_bytes(answer[2:4], "big") / 4 == pytest.approx(eg_rpm, abs=0.25)
    assert abs(answer[5] - speed) <= 1, (answer[5], speed)
    rig.ecm_only.stop()
    lone = json.loads(rig.ecm_only.check())
    assert lone["nodes"] == ["ECM"] and lone["diag_frames"] > 0 and lone["e2e_errors"] == 0, lone


def test_cantools_decodes_the_candump_of_the_rig(rig: Rig, tools: Tools, db: cantools.database.Database) -> None:
    """`python -m cantools decode` reads candump's log format: every message of the DBC, with our signal names."""
    tools.decode.wait(TOOL_TIMEOUT_S)
    out = tools.decode.check()
    decoded = re.findall(r"::\s*(\w+)\(", out)
    assert len(decoded) == DUMP_FRAMES, out[-2000:]
    assert set(decoded) == {m.name for m in db.messages}
    for name in ("EngineSpeed", "VehicleSpeed", "HvbSoc", "TemTorqueActual", "EgDcPower", "IceStateRequest"):
        assert f"{name}:" in out, name


def test_read_pids_prints_the_hybrid_block_over_socketcan(tools: Tools) -> None:
    """tools/read_pids.py on socketcan prints each value of the EMS's measuring block with its unit."""
    tools.read_pids.wait(TOOL_TIMEOUT_S)
    out = tools.read_pids.check()
    rows = {m[1]: (float(m[2]), m[3]) for m in re.finditer(r"^\s+(\w+)\s+(-?[\d.]+)\s*(\S*)$", out, re.MULTILINE)}
    assert list(rows) == list(measuring.block("hybrid").values), out
    assert rows["hybrid_soc"][1] == "%" and 30 < rows["hybrid_soc"][0] < 45, out
    assert rows["ice_on"][0] == 1 and rows["hybrid_hv_voltage"][0] > 300, out


def test_log_record_and_capture_convert_to_profiles(rig: Rig, tools: Tools, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The recorded candump log and the VCDS capture of the same run both convert to the 50 km/h profile."""
    import pandas as pd

    tools.record.wait(TOOL_TIMEOUT_S)
    tools.capture.wait(TOOL_TIMEOUT_S)
    count = re.fullmatch(rf"{re.escape(str(tools.record_out))}: (\d+) frames\n", tools.record.check())
    assert count, tools.record.stdout
    assert int(count[1]) == sum(1 for line in tools.record_out.read_text().splitlines() if line.strip())
    assert int(count[1]) > 100 * RECORD_S
    rows = re.fullmatch(rf"{re.escape(str(tools.capture_out))}: (\d+) rows\n", tools.capture.check())
    assert rows and int(rows[1]) >= 3, tools.capture.stdout

    for source, name in ((tools.record_out, "record"), (tools.capture_out, "capture")):
        profile = tmp_path / f"{name}_profile.csv"
        assert hil_ecu_main(["log", "convert", str(source), "--out", str(profile)]) == 0, capsys.readouterr().err
        df = pd.read_csv(profile)
        assert {"time_s", "speed_kmh", "engine_rpm", "torque_nm", "power_kw"} <= set(df.columns), name
        speed, rpm = df["speed_kmh"].dropna(), df["engine_rpm"].dropna()
        assert len(speed) >= 3 and speed.between(40, 60).all(), (name, speed.tolist())
        assert len(rpm) >= 3 and (rpm > 0).all(), (name, rpm.tolist())


def test_rig_summary_after_ctrl_c_counts_the_testers(rig: Rig, tools: Tools, db: cantools.database.Database) -> None:
    """Ctrl-C ends `serve` with its summary: every DBC message sent, no E2E error, the diagnostic frames counted."""
    assert rig.serve.alive(), "the rig died during the tests"
    rig.serve.stop()
    record = json.loads(rig.serve.check())
    assert record["nodes"] == ["VEH", "EMS", "TEM", "EG", "ECM", "BMS"]
    assert record["e2e_errors"] == 0 and record["diag"]["hosted"], record
    assert {f"0x{m.frame_id:03X}" for m in db.messages} <= set(record["frames_by_id"])
    assert record["diag_frames"] > 0
