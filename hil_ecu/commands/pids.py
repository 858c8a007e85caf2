"""``hil-ecu pids``: read OBD PIDs, measuring DIDs or measuring blocks from the rig's ECUs (udsoncan + can-isotp).

Names: OBD mode 01 PIDs by python-OBD name (``RPM``) or number (``0x0C``); measuring values by table name
(``engine_speed``) or DID (``0x2070``); ``--block`` adds a whole measuring block. Each value is read from the
ECU that owns it: OBD PIDs from the ECM (mode 01, at most 6 PIDs per request, SAE J1979), measuring values
with one multi-DID ReadDataByIdentifier per ECU (ISO 14229-1 §11.2). ``--rate-hz`` polls repeatedly (until
``--count`` samples, ``--duration`` seconds or Ctrl-C); ``--csv`` prints one row per sample, flushed as it
arrives, so an interrupted poll keeps every row already read. ``tools/read_pids.py`` is this command.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence

from hil_ecu.bus.factory import add_bus_arguments
from hil_ecu.commands._common import non_negative_float, positive_float, whole_number

TYPE_CHECKING = False  # typing is only for the type checker: ``hil-ecu --help`` starts without it
if TYPE_CHECKING:
    from typing import Any

EXAMPLES = """examples:
  hil-ecu pids --list
  hil-ecu pids RPM SPEED 0x62                       # OBD mode 01 from the ECM
  hil-ecu pids --block engine --rate-hz 10 --count 50 --csv
  hil-ecu pids engine_speed hybrid_soc --duration 5 --rate-hz 2
  hil-ecu pids --block hybrid --interface socketcan --channel vcan0
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", help="OBD PID names/numbers or measuring value names/DIDs")
    p.add_argument("--block", action="append", default=[], help="measuring block (repeatable; see --list)")
    p.add_argument("--list", action="store_true", help="list PIDs, measuring values and blocks")
    p.add_argument("--rate-hz", type=non_negative_float, default=0.0, help="poll repeatedly at this rate")
    p.add_argument("--count", type=whole_number(1), default=None, help="number of samples (with --rate-hz)")
    p.add_argument("--duration", type=non_negative_float, default=None, help="seconds to poll (with --rate-hz)")
    p.add_argument("--csv", action="store_true", help="CSV output (time_s,name [unit],…)")
    p.add_argument("--timeout", type=positive_float, default=1.0, help="response timeout in s (default 1.0)")
    p.add_argument("--addressing", choices=("11bit", "29bit"), default="11bit")
    add_bus_arguments(p)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("pids", help="read OBD PIDs and measuring values over UDS (a VCDS-style tester)",
                              description=__doc__, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def list_all() -> None:
    from hil_ecu.diag import measuring, obd

    print("OBD mode 01 PIDs (ECM):")
    for pid, (name, _enc) in obd.PIDS.items():
        unit = obd.DECODERS.get(pid, (0, None, ""))[2]
        print(f"  0x{pid:02X}  {name:<26} {unit}")
    print("Measuring values:")
    for v in measuring.VALUES.values():
        print(f"  0x{v.did:04X}  {v.name:<22} {v.ecu.upper():<4} {v.unit:<5} {v.description}")
    print("Measuring blocks:")
    for b in measuring.BLOCKS.values():
        print(f"  {b.name:<9} {b.ecu.upper():<4} G{b.group:03d}  {', '.join(b.values)}")


def resolve(names: Sequence[str], blocks: Sequence[str]) -> tuple[list[int], dict[str, list[str]]]:
    """Names and blocks → (OBD PIDs, {ecu: [measuring value names]}); unknown names are a ``ConfigError``."""
    from hil_ecu.diag import measuring, obd
    from hil_ecu.errors import ConfigError

    by_obd_name = {name.upper(): pid for pid, (name, _enc) in obd.PIDS.items()}
    pids: list[int] = []
    values: dict[str, list[str]] = {}

    def add_value(v: measuring.MeasuringValue) -> None:
        names_of_ecu = values.setdefault(v.ecu, [])
        if v.name not in names_of_ecu:
            names_of_ecu.append(v.name)

    for name in blocks:
        for value_name in measuring.block(name).values:
            add_value(measuring.VALUES[value_name])
    for raw in names:
        if raw in measuring.VALUES:
            add_value(measuring.VALUES[raw])
            continue
        if raw.upper() in by_obd_name:
            if by_obd_name[raw.upper()] not in pids:
                pids.append(by_obd_name[raw.upper()])
            continue
        try:
            number = int(raw, 0)
        except ValueError:
            raise ConfigError(f"unknown PID or measuring value {raw!r} (see --list)") from None
        if number in obd.DECODERS:
            if number not in pids:
                pids.append(number)
        elif number in measuring.BY_DID:
            add_value(measuring.BY_DID[number])
        else:
            raise ConfigError(f"unknown PID or DID {raw!r} (see --list)")
    return pids, values


def sample(clients: Mapping[str, Any], pids: Sequence[int], values: Mapping[str, Sequence[str]]) -> list[tuple[str, float, str]]:
    """One reading of everything asked for: ``[(name, value, unit)]`` in request order."""
    from hil_ecu.diag import measuring, obd
    from hil_ecu.diag.client import read_dids, read_obd_pids

    rows: list[tuple[str, float, str]] = []
    if pids:
        for pid, (value, unit) in read_obd_pids(clients["ecm"], list(pids)).items():
            rows.append((obd.PIDS[pid][0], value, unit))
    for ecu, names in values.items():
        entries = [measuring.VALUES[n] for n in names]
        got = read_dids(clients[ecu], [e.did for e in entries])
        rows += [(e.name, got[e.did], e.unit) for e in entries]
    return rows


def run(args: argparse.Namespace) -> int:
    import contextlib
    import csv

    import can

    from hil_ecu.bus.factory import bus_from_args
    from hil_ecu.diag.client import open_client
    from hil_ecu.errors import ConfigError

    if args.list:
        list_all()
        return 0
    pids, values = resolve(args.names, args.block)
    if not pids and not values:
        raise ConfigError("nothing to read: give PID/value names or --block (see --list)")
    if args.rate_hz == 0 and (args.count is not None or args.duration is not None):
        raise ConfigError("--count and --duration need --rate-hz")
    count = 1 if args.rate_hz == 0 else args.count
    bus = bus_from_args(args)
    notifier = can.Notifier(bus, [], timeout=0.05)
    try:
        with contextlib.ExitStack() as stack:
            ecus = set(values) | ({"ecm"} if pids else set())
            clients = {e: stack.enter_context(open_client(bus, e, addressing=args.addressing, timeout_s=args.timeout,
                                                          notifier=notifier)) for e in sorted(ecus)}
            writer = csv.writer(sys.stdout) if args.csv else None
            t0 = time.monotonic()
            n = 0
            while True:
                rows = sample(clients, pids, values)
                elapsed = time.monotonic() - t0
                if writer is not None:
                    if n == 0:
                        writer.writerow(["time_s"] + [f"{name} [{unit}]" if unit else name for name, _v, unit in rows])
                    writer.writerow([f"{elapsed:.3f}"] + [value for _n, value, _u in rows])
                else:
                    print(f"t={elapsed:8.3f} s")
                    for name, value, unit in rows:
                        print(f"  {name:<26} {value:>12} {unit}")
                sys.stdout.flush()
                n += 1
                if (count is not None and n >= count) or (args.duration is not None and elapsed >= args.duration):
                    break
                time.sleep(max(0.0, t0 + n / args.rate_hz - time.monotonic()))
    finally:
        notifier.stop()
        bus.shutdown()
    return 0
