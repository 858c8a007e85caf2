"""Smoke tests of real SocketCAN: python-can, can-utils and kernel ISO-TP on vcan0.

They prove the guest of tools/vcan-vm carries real multi-party CAN traffic (separate sockets
and processes, the kernel's ISO-TP with flow control); protocol logic is tested elsewhere.
Kept few on purpose: Python runs about 15-30x slower under qemu's TCG.
"""

from __future__ import annotations

import contextlib
import re
import subprocess
import time
from collections.abc import Callable

import can
import isotp
import pytest

pytestmark = pytest.mark.vcan

CHANNEL = "vcan0"
TESTER, ECU = 0x7E0, 0x7E8
PAYLOAD = bytes(range(1, 21))  # 20 bytes: a First Frame and two Consecutive Frames


def socketcan(channel: str = CHANNEL) -> can.BusABC:
    return can.Bus(interface="socketcan", channel=channel)


def hexline(data: bytes) -> str:
    """The space separated hex that isotpsend reads and isotprecv prints."""
    return " ".join(f"{b:02X}" for b in data)


def drain(bus: can.BusABC) -> list[tuple[int, bytes]]:
    frames = []
    while (msg := bus.recv(timeout=0.5)) is not None:
        frames.append((msg.arbitration_id, bytes(msg.data)))
    return frames


def test_python_can_socketcan_frame_reaches_second_bus_only_on_its_channel() -> None:
    with socketcan() as tx, socketcan() as rx, socketcan("vcan1") as other:
        tx.send(can.Message(arbitration_id=0x18FF50E5, is_extended_id=True, data=bytes(range(8))))
        got = rx.recv(timeout=5)
        assert got is not None, "second socketcan bus received nothing"
        assert (got.arbitration_id, got.is_extended_id, bytes(got.data), got.channel) == (
            0x18FF50E5, True, bytes(range(8)), CHANNEL)
        assert other.recv(timeout=0.2) is None, "vcan1 must not see vcan0 traffic"
        assert tx.recv(timeout=0.2) is None, "the sender gets no echo unless it asks for one"


def test_candump_log_format_captures_cansend(tool: Callable[[str], str], spawn: Callable[..., subprocess.Popen[str]]) -> None:
    dump = spawn([tool("candump"), "-L", "-n", "1", "-T", "10000", CHANNEL])
    cansend = tool("cansend")
    # candump may not have bound its socket yet: resend until it has logged one frame and exited.
    deadline = time.monotonic() + 10
    while dump.poll() is None and time.monotonic() < deadline:
        subprocess.run([cansend, CHANNEL, "123#DEADBEEF"], check=True, timeout=10)
        with contextlib.suppress(subprocess.TimeoutExpired):
            dump.wait(timeout=0.2)
    out, err = dump.communicate(timeout=5)
    assert dump.returncode == 0, err
    assert re.fullmatch(r"\(\d+\.\d{6}\) vcan0 123#DEADBEEF\n", out), out


def test_can_utils_isotp_multiframe_with_flow_control(
    tool: Callable[[str], str],
    spawn: Callable[..., subprocess.Popen[str]],
    wait_for_receiver: Callable[..., None],
) -> None:
    with socketcan() as sniffer:
        # Block size 1: the receiver must send a Flow Control before each Consecutive Frame.
        recv = spawn([tool("isotprecv"), "-s", f"{ECU:x}", "-d", f"{TESTER:x}", "-b", "1", CHANNEL])
        wait_for_receiver(TESTER, "isotp")
        send = subprocess.run([tool("isotpsend"), "-s", f"{TESTER:x}", "-d", f"{ECU:x}", "-b", CHANNEL],
                              input=hexline(PAYLOAD), text=True, capture_output=True, timeout=10)
        assert send.returncode == 0, send.stderr
        out, err = recv.communicate(timeout=10)
        assert recv.returncode == 0, err
        assert bytes.fromhex(out) == PAYLOAD
        frames = drain(sniffer)
    kinds = [(can_id, data[0] >> 4) for can_id, data in frames]
    assert kinds == [(TESTER, 1), (ECU, 3), (TESTER, 2), (ECU, 3), (TESTER, 2)], frames
    assert frames[0][1][:2] == bytes([0x10, len(PAYLOAD)])  # First Frame announces 20 bytes
    assert frames[1][1][:2] == bytes([0x30, 1])  # Flow Control: continue to send, BS=1


def test_python_isotp_kernel_socket_talks_to_can_utils(
    tool: Callable[[str], str],
    spawn: Callable[..., subprocess.Popen[str]],
    wait_for_receiver: Callable[..., None],
) -> None:
    sock = isotp.socket(timeout=10)
    try:
        sock.bind(CHANNEL, isotp.Address(txid=TESTER, rxid=ECU))
        recv = spawn([tool("isotprecv"), "-s", f"{ECU:x}", "-d", f"{TESTER:x}", CHANNEL])
        wait_for_receiver(TESTER, "isotp")
        sock.send(PAYLOAD)
        out, err = recv.communicate(timeout=10)
        assert recv.returncode == 0, err
        assert bytes.fromhex(out) == PAYLOAD

        reply = bytes(reversed(PAYLOAD))
        send = subprocess.run([tool("isotpsend"), "-s", f"{ECU:x}", "-d", f"{TESTER:x}", "-b", CHANNEL],
                              input=hexline(reply), text=True, capture_output=True, timeout=10)
        assert send.returncode == 0, send.stderr
        assert sock.recv() == reply
    finally:
        sock.close()
