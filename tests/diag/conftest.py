"""Fixtures: a source, hand-stepped logic per ECU, and running servers on a private virtual channel."""

from __future__ import annotations

import itertools
import os

import can
import pytest

from hil_ecu.diag.ecus import profile
from hil_ecu.diag.logic import DiagLogic
from hil_ecu.diag.server import DiagRig
from hil_ecu.diag.source import DictSource, Dtc, demo_values
from hil_ecu.diag.uds.core import ServerConfig

_counter = itertools.count()

P0420 = Dtc.from_pcode("P0420", failure_type=0x11, status=0x2F | 0x80)  # confirmed + MIL
P0301 = Dtc.from_pcode("P0301", failure_type=0x00, status=0x04)  # pending only


def fresh_source() -> DictSource:
    return DictSource(demo_values(), [P0420, P0301])


@pytest.fixture
def source() -> DictSource:
    return fresh_source()


class Stepper:
    """DiagLogic with a hand-moved clock; ``ask('22 F1 90')`` returns the answers as hex strings."""

    def __init__(self, ecu: str, source: DictSource, config: ServerConfig | None = None) -> None:
        self.now = 100.0
        self.logic = DiagLogic(profile(ecu), source, config, now=self.now)

    def ask(self, hexstr: str, functional: bool = False) -> list[str]:
        return [r.hex(" ").upper() for r in self.logic.handle(bytes.fromhex(hexstr), self.now, functional)]

    def one(self, hexstr: str, functional: bool = False) -> str:
        answers = self.ask(hexstr, functional)
        assert len(answers) == 1, answers
        return answers[0]

    def advance(self, seconds: float) -> list[str]:
        self.now += seconds
        return [r.hex(" ").upper() for r in self.logic.poll(self.now)]


@pytest.fixture
def ecm(source: DictSource) -> Stepper:
    return Stepper("ecm", source)


@pytest.fixture
def ems(source: DictSource) -> Stepper:
    return Stepper("ems", source)


@pytest.fixture
def channel() -> str:
    return f"diag-{os.getpid()}-{next(_counter)}"


@pytest.fixture
def buses(channel: str):
    """``(server_bus, tester_bus)`` on one private virtual channel."""
    server = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    tester = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield server, tester
    tester.shutdown()
    server.shutdown()


FAST_CONFIG = ServerConfig(s3_s=0.6, security_lockout_s=0.5, routine_time_scale=0.4)


@pytest.fixture
def rig(buses, source: DictSource):
    server_bus, _ = buses
    with DiagRig(server_bus, source, config=FAST_CONFIG) as running:
        yield running


@pytest.fixture
def tester_bus(buses, rig):
    return buses[1]
