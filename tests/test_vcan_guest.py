"""Runs the SocketCAN suite (tests/vcan, marker ``vcan``) inside a qemu guest with vcan0.

This kernel has no SocketCAN, so the guest brings its own (``tools/vcan-vm``). On a machine with
vcan0 natively the vcan tests run directly and this wrapper steps aside. Where qemu or the kernel
cannot be had (exit 3) the test skips with the tool's reason and says so loudly; a guest that fails
to boot or a failing guest test is a failure.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TOOL = REPO / "tools" / "vcan-vm"
UNAVAILABLE = 3


@pytest.mark.slow
def test_socketcan_suite_in_qemu_guest() -> None:
    if Path("/sys/class/net/vcan0").exists():
        pytest.skip("vcan0 exists on this kernel: tests/vcan run directly in this session")
    cmd = [sys.executable, str(TOOL), "--timeout", "900", "--",
           "python", "-m", "pytest", "-m", "vcan", "tests/vcan", "-p", "no:cacheprovider", "-q", "-ra"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=1200)
    output = proc.stdout + proc.stderr
    if proc.returncode == UNAVAILABLE:
        reason = (proc.stderr.strip().splitlines() or ["qemu or the guest kernel is unavailable"])[-1]
        message = f"SOCKETCAN TESTS NOT RUN: {reason} (run `tools/vcan-vm --setup` as root)"
        warnings.warn(message, stacklevel=1)
        print(f"\n*** {message} ***", file=sys.stderr)
        pytest.skip(message)
    tail = "\n".join(output.strip().splitlines()[-40:])
    assert proc.returncode == 0, f"guest suite failed (exit {proc.returncode}):\n{tail}"
    assert " passed" in output and "no tests ran" not in output, tail
    print(tail)
