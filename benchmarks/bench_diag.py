"""Diagnostic round-trip benchmark on python-can's virtual bus.

Measures, through udsoncan + can-isotp as a tester would:
* ReadDataByIdentifier round trip (one DID): median and p99;
* measuring blocks polled per second (``poll_block(client, "engine")``, six DIDs, multi-frame);
* the same against a peer: a minimal reference server on the same can-isotp stack that answers
  every 0x22 with fixed bytes and no dispatch, so ``ratio_vs_minimal_isotp_server`` is the cost of
  the full server (sessions, NRC rules, live source) relative to the transport alone.
VCDS polls about one block per second; the goal here is well over 100 blocks/s.
Last line: ``blocks_per_s=<x>``.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

import can

from hil_ecu.diag import addresses, measuring, transport
from hil_ecu.diag.client import open_client, poll_block
from hil_ecu.diag.server import DiagRig
from hil_ecu.diag.source import DictSource, demo_values


class MinimalIsoTpServer:
    """Reference peer: the bare can-isotp server loop, answering 0x22 with zeros of the codec length."""

    def __init__(self, bus: can.BusABC) -> None:
        self.notifier = can.Notifier(bus, [], timeout=0.05)
        self.stack = transport.make_stack(bus, self.notifier, addresses.ECM, server=True)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            request = self.stack.recv(block=True, timeout=0.05)
            if not request or request[0] != 0x22:
                continue
            out = bytearray(b"\x62")
            for i in range(1, len(request) - 1, 2):
                did = int.from_bytes(request[i : i + 2], "big")
                out += request[i : i + 2] + bytes(measuring.BY_DID[did].nbytes if did in measuring.BY_DID else 2)
            self.stack.send(bytes(out))

    def __enter__(self) -> MinimalIsoTpServer:
        self.stack.start()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.stack.stop()
        self.notifier.stop()


def measure(tester: can.BusABC, rounds: int, seconds: float) -> tuple[float, float, float]:
    with open_client(tester, "ecm") as client:
        for _ in range(20):
            client.read_data_by_identifier(0x2070)
        times = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            client.read_data_by_identifier(0x2070)
            times.append(time.perf_counter() - t0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            poll_block(client, "engine")
            n += 1
        rate = n / (time.perf_counter() - t0)
    times.sort()
    return statistics.median(times) * 1e3, times[min(len(times) - 1, int(0.99 * len(times)))] * 1e3, rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=500)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()

    server_bus = can.Bus(interface="virtual", channel="bench-diag")
    tester_bus = can.Bus(interface="virtual", channel="bench-diag")
    try:
        with DiagRig(server_bus, DictSource(demo_values()), ecus=["ecm"]):
            median_ms, p99_ms, rate = measure(tester_bus, args.rounds, args.seconds)
    finally:
        server_bus.shutdown()
        tester_bus.shutdown()

    server_bus = can.Bus(interface="virtual", channel="bench-diag-peer")
    tester_bus = can.Bus(interface="virtual", channel="bench-diag-peer")
    try:
        with MinimalIsoTpServer(server_bus):
            peer_median_ms, peer_p99_ms, peer_rate = measure(tester_bus, args.rounds, args.seconds)
    finally:
        server_bus.shutdown()
        tester_bus.shutdown()

    print(f"rdbi_roundtrip_median_ms={median_ms:.3f}")
    print(f"rdbi_roundtrip_p99_ms={p99_ms:.3f}")
    print(f"peer_minimal_isotp_server_median_ms={peer_median_ms:.3f}")
    print(f"peer_minimal_isotp_server_p99_ms={peer_p99_ms:.3f}")
    print(f"peer_minimal_isotp_server_blocks_per_s={peer_rate:.1f}")
    print(f"ratio_vs_minimal_isotp_server={rate / peer_rate:.3f}")
    print(f"vs_vcds_1_block_per_s={rate:.0f}x")
    print(f"blocks_per_s={rate:.1f}")


if __name__ == "__main__":
    main()
