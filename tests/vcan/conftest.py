"""Tests that need a kernel with SocketCAN: they run in the qemu guest of tools/vcan-vm.

Every test here is marked `vcan` and skipped where /sys/class/net/vcan0 does not exist (this
host's kernel has no SocketCAN). Inside the guest (HIL_ECU_VCAN_VM=1) a missing can-utils
program is a failure, not a skip, since tools/vcan-vm installs them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
CHANNEL = "vcan0"
IN_VM = os.environ.get("HIL_ECU_VCAN_VM") == "1"
SKIP_REASON = (
    f"no SocketCAN {CHANNEL} on this kernel: run `tools/vcan-vm -- python -m pytest -m vcan tests/vcan"
    " -p no:cacheprovider`, or `tools/setup-vcan` on a Linux machine with vcan"
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark this folder's tests `vcan`; skip them all before any fixture opens a socket."""
    have_vcan = Path("/sys/class/net", CHANNEL).exists()
    for item in items:
        if HERE in item.path.resolve().parents:
            item.add_marker(pytest.mark.vcan)
            if not have_vcan:
                item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


@pytest.fixture
def tool() -> Callable[[str], str]:
    """Resolve a can-utils program: fail inside the guest, skip elsewhere if it is absent."""

    def resolve(name: str) -> str:
        path = shutil.which(name)
        if path is None:
            message = f"{name} not found (Debian package can-utils)"
            if IN_VM:
                pytest.fail(message)
            pytest.skip(message)
        return path

    return resolve


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Start background processes that are always stopped at teardown, even on failure."""
    procs: list[subprocess.Popen[str]] = []

    def start(argv: list[str], **kwargs: object) -> subprocess.Popen[str]:
        proc = subprocess.Popen(argv, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


@pytest.fixture
def wait_for_receiver() -> Callable[..., None]:
    """Wait until a socket of `owner` (e.g. "isotp") has registered a filter for can_id.

    The kernel lists single-id receivers in /proc/net/can/rcvlist_sff; waiting on it removes
    the race between starting a receiver process and sending the first frame to it.
    """

    def wait(can_id: int, owner: str, channel: str = CHANNEL, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        wanted = f"{can_id:x}"
        while time.monotonic() < deadline:
            for line in Path("/proc/net/can/rcvlist_sff").read_text().splitlines():
                fields = line.split()
                if len(fields) >= 7 and fields[0] == channel and fields[1] == wanted and fields[-1] == owner:
                    return
            time.sleep(0.05)
        pytest.fail(f"no {owner} receiver for 0x{can_id:x} on {channel} after {timeout:g} s")

    return wait
