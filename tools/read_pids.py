#!/usr/bin/env python3
"""Read OBD PIDs, measuring DIDs or measuring blocks from the rig's ECUs (udsoncan + can-isotp).

Examples::

    tools/read_pids.py --list
    tools/read_pids.py RPM SPEED 0x62                      # OBD mode 01 from the ECM
    tools/read_pids.py --block engine --rate-hz 10 --count 50 --csv
    tools/read_pids.py engine_speed hybrid_soc --duration 5 --rate-hz 2
    tools/read_pids.py --interface socketcan --channel vcan0 --block hybrid

Names: OBD PIDs by python-OBD name or ``0xNN``; measuring values by table name or DID ``0x2070``.
A value is read from the ECU that owns it. Exit status 2 with one line on any error.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections.abc import Sequence

sys.path.insert(0, __import__("os").path.join(__import__("os").path.dirname(__file__), ".."))

from hil_ecu.bus.factory import add_bus_arguments, bus_from_args  # noqa: E402
from hil_ecu.errors import ConfigError, HilEcuError  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="read_pids.py", description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="OBD PID names/numbers or measuring value names/DIDs")
    p.add_argument("--block", action="append", default=[], help="measuring block (repeatable)")
    p.add_argument("--list", action="store_true", help="list PIDs, measuring values and blocks")
    p.add_argument("--rate-hz", type=float, default=0.0, help="poll repeatedly at this rate")
    p.add_argument("--count", type=int, default=None, help="number of samples (with --rate-hz)")
    p.add_argument("--duration", type=float, default=None, help="seconds to poll (with --rate-hz)")
    p.add_argument("--csv", action="store_true", help="CSV output (time_s,name,…)")
    p.add_argument("--timeout", type=float, default=1.0, help="response timeout in s (default 1.0)")
    p.add_argument("--addressing", choices=("11bit", "29bit"), default="11bit")
    add_bus_arguments(p)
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
    """→ (OBD PIDs, {ecu: [measuring value names]})."""
    from hil_ecu.diag import measuring, obd

    by_obd_name = {name.upper(): pid for pid, (name, _enc) in obd.PIDS.items()}
    pids: list[int] = []
    values: dict[str, list[str]] = {}

    def add_value(v: measuring.MeasuringValue) -> None:
        values.setdefault(v.ecu, [])
        if v.name not in values[v.ecu]:
            values[v.ecu].append(v.name)

    for block in blocks:
        for name in measuring.block(block).values:
            add_value(measuring.VALUES[name])
    for raw in names:
        if raw in measuring.VALUES:
            add_value(measuring.VALUES[raw])
            continue
        if raw.upper() in by_obd_name:
            pids.append(by_obd_name[raw.upper()])
            continue
        try:
            number = int(raw, 0)
        except ValueError:
            raise ConfigError(f"unknown PID or measuring value {raw!r} (see --list)") from None
        if number in obd.DECODERS:
            pids.append(number)
        elif number in measuring.BY_DID:
            add_value(measuring.BY_DID[number])
        else:
            raise ConfigError(f"unknown PID or DID {raw!r} (see --list)")
    return pids, values


def sample(clients: dict, pids: list[int], values: dict[str, list[str]]) -> list[tuple[str, float, str]]:
    from hil_ecu.diag import measuring, obd
    from hil_ecu.diag.client import read_dids, read_obd_pids

    rows: list[tuple[str, float, str]] = []
    if pids:
        for pid, (value, unit) in read_obd_pids(clients["ecm"], pids).items():
            rows.append((obd.PIDS[pid][0], value, unit))
    for ecu, names in values.items():
        entries = [measuring.VALUES[n] for n in names]
        got = read_dids(clients[ecu], [e.did for e in entries])
        rows += [(e.name, got[e.did], e.unit) for e in entries]
    return rows


def run(args: argparse.Namespace) -> int:
    import contextlib

    import can

    from hil_ecu.diag.client import open_client

    if args.list:
        list_all()
        return 0
    pids, values = resolve(args.names, args.block)
    if not pids and not values:
        raise ConfigError("nothing to read: give PID/value names or --block (see --list)")
    if args.rate_hz < 0 or (args.count is not None and args.count < 1):
        raise ConfigError("--rate-hz must be ≥ 0 and --count ≥ 1")
    count = 1 if args.rate_hz == 0 else args.count
    bus = bus_from_args(args)
    notifier = can.Notifier(bus, [], timeout=0.05)
    try:
        with contextlib.ExitStack() as stack:
            ecus = set(values) | ({"ecm"} if pids else set())
            clients = {e: stack.enter_context(open_client(bus, e, addressing=args.addressing, timeout_s=args.timeout, notifier=notifier)) for e in ecus}
            writer = csv.writer(sys.stdout) if args.csv else None
            header_done = False
            t0 = time.monotonic()
            n = 0
            while True:
                rows = sample(clients, pids, values)
                elapsed = time.monotonic() - t0
                if writer is not None:
                    if not header_done:
                        writer.writerow(["time_s"] + [f"{name} [{unit}]" if unit else name for name, _v, unit in rows])
                        header_done = True
                    writer.writerow([f"{elapsed:.3f}"] + [value for _n, value, _u in rows])
                else:
                    print(f"t={elapsed:8.3f} s")
                    for name, value, unit in rows:
                        print(f"  {name:<26} {value:>12} {unit}")
                sys.stdout.flush()
                n += 1
                if (count is not None and n >= count) or (args.duration is not None and elapsed >= args.duration):
                    break
                if count is None and args.duration is None and args.rate_hz == 0:
                    break
                time.sleep(max(0.0, t0 + n / args.rate_hz - time.monotonic()))
    finally:
        notifier.stop()
        bus.shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except HilEcuError as exc:
        print(f"read_pids: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
