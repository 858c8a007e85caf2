"""Bus load of the rig's DBC at 500 kbit/s: frame bits per message (with worst-case and typical bit
stuffing), frames per second from ``GenMsgCycleTime``, and the total.

Classic CAN data frame: SOF 1 + ID 11 (29 + SRR + IDE for extended) + RTR/IDE/r0 3 + DLC 4 + data 8n
+ CRC 15 + CRC delimiter 1 + ACK 2 + EOF 7 + intermission 3. Stuffing applies from SOF to the CRC field:
worst case one stuff bit per 4 bits after the first (floor((s - 1) / 4)), typical (random data) about one per 32.

    python tools/bus_load.py [dbc/series_hybrid.dbc] [--bitrate 500000] [--markdown]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def frame_bits(dlc: int, extended: bool = False) -> tuple[int, int, int]:
    """(unstuffed, worst-case stuffed, typical stuffed) bit counts of one data frame."""
    stuffable = (54 if extended else 34) + 8 * dlc
    fixed_tail = 1 + 2 + 7 + 3
    base = stuffable + fixed_tail
    worst = base + (stuffable - 1) // 4
    typical = base + round(stuffable / 32)
    return base, worst, typical


def bus_load(dbc_path: str | None, bitrate: int) -> tuple[list[dict[str, object]], dict[str, float]]:
    from hil_ecu.bus.dbc import load_dbc

    dbc = load_dbc(dbc_path)
    rows = []
    totals = {"frames_per_s": 0.0, "worst_bps": 0.0, "typical_bps": 0.0}
    for spec in sorted(dbc.messages.values(), key=lambda s: s.frame_id):
        message = dbc.db.get_message_by_frame_id(spec.frame_id)
        base, worst, typical = frame_bits(spec.length, message.is_extended_frame)
        rate = 1.0 / spec.cycle_time_s if spec.cycle_time_s else 0.0
        rows.append({"id": f"0x{spec.frame_id:03X}", "name": spec.name, "sender": spec.sender, "dlc": spec.length,
                     "cycle_ms": round(spec.cycle_time_s * 1000) if spec.cycle_time_s else None,
                     "e2e": spec.protected, "bits": base, "bits_worst": worst, "bits_typical": typical,
                     "load_worst_pct": 100.0 * rate * worst / bitrate, "load_typical_pct": 100.0 * rate * typical / bitrate})
        totals["frames_per_s"] += rate
        totals["worst_bps"] += rate * worst
        totals["typical_bps"] += rate * typical
    totals["load_worst_pct"] = 100.0 * totals["worst_bps"] / bitrate
    totals["load_typical_pct"] = 100.0 * totals["typical_bps"] / bitrate
    return rows, totals


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dbc", nargs="?", default=None, help="DBC file (default: dbc/series_hybrid.dbc)")
    parser.add_argument("--bitrate", type=int, default=500_000, help="bit/s (default 500000)")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = parser.parse_args(argv)
    from hil_ecu.errors import HilEcuError

    try:
        rows, totals = bus_load(args.dbc, args.bitrate)
    except HilEcuError as exc:
        print(f"bus_load: error: {exc}", file=sys.stderr)
        return 2
    if args.markdown:
        print("| ID | message | sender | DLC | cycle ms | E2E | bits (worst/typ) | load % (worst/typ) |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['id']} | {r['name']} | {r['sender']} | {r['dlc']} | {r['cycle_ms']} | {'yes' if r['e2e'] else ''} |"
                  f" {r['bits_worst']}/{r['bits_typical']} | {r['load_worst_pct']:.2f}/{r['load_typical_pct']:.2f} |")
    else:
        print(f"{'ID':<6} {'message':<18} {'sender':<6} {'DLC':>3} {'cycle':>6} {'E2E':>4} {'bits':>5} {'worst':>6} "
              f"{'typ':>5} {'load%w':>7} {'load%t':>7}")
        for r in rows:
            print(f"{r['id']:<6} {r['name']:<18} {r['sender']:<6} {r['dlc']:>3} {r['cycle_ms']!s:>6} "
                  f"{'yes' if r['e2e'] else '':>4} {r['bits']:>5} {r['bits_worst']:>6} {r['bits_typical']:>5} "
                  f"{r['load_worst_pct']:>7.2f} {r['load_typical_pct']:>7.2f}")
    print(f"total: {totals['frames_per_s']:.0f} frames/s at {args.bitrate} bit/s: "
          f"{totals['load_worst_pct']:.2f} % worst case, {totals['load_typical_pct']:.2f} % typical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
