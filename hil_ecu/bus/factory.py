"""Open any python-can bus from CLI arguments, python-can config files or environment.

Precedence, as python-can itself resolves it: explicit arguments, then ``CAN_INTERFACE`` /
``CAN_CHANNEL`` / ``CAN_BITRATE`` and ``~/.canrc`` / ``can.ini`` (via ``can.util.load_config``),
then the embedded default: python-can's ``virtual`` bus on channel ``hil``.

Every bus opened here delivers each frame once and never the opener's own: the virtual bus is told
``receive_own_messages=False``; interfaces that loop a sender's frames back regardless (python-can's
``udp_multicast``) are wrapped in ``hil_ecu.bus.echo.EchoFilterBus``.

python-can is imported when a bus is opened, not when the options are declared, so ``hil-ecu --help`` and
commands without a bus start without it.
"""

from __future__ import annotations

import argparse

from hil_ecu.errors import BusConfigError

TYPE_CHECKING = False  # typing is only for the type checker: ``hil-ecu --help`` starts without it
if TYPE_CHECKING:
    from typing import Any

    import can

DEFAULT_INTERFACE = "virtual"
DEFAULT_CHANNEL = "hil"


def resolve_bus_config(
    interface: str | None = None, channel: str | int | None = None, bitrate: int | None = None
) -> dict[str, Any]:
    """Return the kwargs ``can.Bus`` will be opened with, after python-can's config lookup."""
    import can

    given: dict[str, Any] = {}
    if interface:
        given["interface"] = interface
    if channel not in (None, ""):
        given["channel"] = channel
    if bitrate:
        given["bitrate"] = bitrate
    try:
        config = dict(can.util.load_config(config=given))
    except can.CanInterfaceNotImplementedError as exc:
        if "interface" in given:
            raise BusConfigError(f"invalid bus configuration: {exc}") from exc
        # nothing names an interface (arguments, environment, config files): the embedded default
        config = dict(can.util.load_config(config={**given, "interface": DEFAULT_INTERFACE}))
    except ValueError as exc:
        raise BusConfigError(f"invalid bus configuration: {exc}") from exc
    if not config.get("interface"):
        config["interface"] = DEFAULT_INTERFACE
    if config.get("channel") in (None, ""):
        config["channel"] = DEFAULT_CHANNEL if config["interface"] == DEFAULT_INTERFACE else None
    if config["interface"] not in can.VALID_INTERFACES:
        valid = ", ".join(sorted(can.VALID_INTERFACES))
        raise BusConfigError(f"unknown CAN interface {config['interface']!r} (python-can knows: {valid})")
    return config


def open_bus(
    interface: str | None = None,
    channel: str | int | None = None,
    bitrate: int | None = None,
    virtual_kwargs: dict[str, Any] | None = None,
    **kwargs: Any,
) -> can.BusABC:
    """Open a python-can bus; any failure becomes a one-line ``BusConfigError``.

    ``virtual_kwargs`` apply only when the resolved interface is python-can's ``virtual`` bus.
    """
    import can

    config = resolve_bus_config(interface, channel, bitrate)
    config.update(kwargs)
    if config["interface"] == DEFAULT_INTERFACE:
        config.update(virtual_kwargs or {})
        # Every party on a virtual channel sees every other party's frames, never its own.
        config.setdefault("receive_own_messages", False)
    try:
        bus = can.Bus(**config)
    except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
        raise BusConfigError(
            f"cannot open CAN bus interface={config['interface']!r} channel={config.get('channel')!r}: {exc}"
        ) from exc
    from hil_ecu.bus.echo import ECHOING_INTERFACES, EchoFilterBus

    if config["interface"] in ECHOING_INTERFACES:
        return EchoFilterBus(bus)
    return bus


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``--interface/--channel/--bitrate`` options every bus-taking command shares."""
    group = parser.add_argument_group("CAN bus (python-can; config files and CAN_INTERFACE/CAN_CHANNEL honoured)")
    group.add_argument("--interface", default=None, help="python-can interface (default: virtual)")
    group.add_argument("--channel", default=None, help="channel (default: hil on the virtual bus)")
    group.add_argument("--bitrate", type=int, default=None, help="bitrate in bit/s for real adapters")


def bus_from_args(args: argparse.Namespace, **kwargs: Any) -> can.BusABC:
    return open_bus(args.interface, args.channel, args.bitrate, **kwargs)
