"""Energy management strategies, chosen by name; all pure (inputs -> outputs, explicit state)."""

from __future__ import annotations

from hil_ecu.ems.base import EmsInputs, EmsOutputs, Strategy
from hil_ecu.ems.follower import FollowerStrategy
from hil_ecu.ems.paper import PaperStrategy
from hil_ecu.ems.thermostat import ThermostatStrategy
from hil_ecu.errors import ConfigError

STRATEGIES = {"paper": PaperStrategy, "thermostat": ThermostatStrategy, "follower": FollowerStrategy}


def make_strategy(name: str) -> Strategy:
    try:
        return STRATEGIES[name]()
    except KeyError:
        raise ConfigError(f"unknown strategy {name!r} (known: {', '.join(STRATEGIES)})") from None


__all__ = ["STRATEGIES", "EmsInputs", "EmsOutputs", "Strategy", "make_strategy"]
