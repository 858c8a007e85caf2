"""Rig benchmark: fast-forward real-time factor on WLTC 3b (every node, full DBC traffic, simulated clock),
then a wall-clock run at 100 Hz with its period jitter, overruns and the CPU share the rig used.

    python benchmarks/bench_rig.py [--duration-s 600] [--rate-hz 100] [--skip-wall] [--skip-fast]
Goals: >= 100x real time; p99 jitter <= 1 ms; 0 overruns.
"""

from __future__ import annotations

import argparse
import sys
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    from hil_ecu.rig.setup import RigOptions, build_rig, run_built

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=600.0, help="wall-clock run length (default 10 min)")
    parser.add_argument("--rate-hz", type=float, default=100.0)
    parser.add_argument("--skip-fast", action="store_true")
    parser.add_argument("--skip-wall", action="store_true")
    args = parser.parse_args(argv)
    if not args.skip_fast:
        built = build_rig(RigOptions(cycle="wltc3b", channel=f"bench-{uuid.uuid4().hex[:6]}"))
        with built.rig:
            rec = run_built(built)
        sim_s = rec["simulated_s"]
        print(f"fast-forward WLTC 3b: {sim_s:.0f} s simulated in {rec['wall_s']:.2f} s wall "
              f"({rec['cpu_s']:.2f} s CPU): realtime factor {rec['realtime_factor']:.1f}x "
              f"(CPU-bound {sim_s / max(rec['cpu_s'], 1e-9):.1f}x), {rec['frames_total']} frames "
              f"({rec['frames_total'] / rec['wall_s']:.0f} frames/s); fuel {rec['series_hybrid']['fuel_l_per_100km']} l/100 km,"
              f" SOC end {rec['series_hybrid']['soc_end']}")
    if not args.skip_wall:
        built = build_rig(RigOptions(cycle="wltc3b", clock="wall", rate_hz=args.rate_hz, duration_s=args.duration_s,
                                     channel=f"bench-{uuid.uuid4().hex[:6]}"))
        with built.rig:
            rec = run_built(built)
        loop = rec["loop"]
        print(f"wall clock {args.rate_hz:g} Hz for {rec['simulated_s']:.0f} s: jitter p50 {loop['jitter_p50_ms']:.3f} ms, "
              f"p99 {loop['jitter_p99_ms']:.3f} ms, max {loop['jitter_max_ms']:.3f} ms, overruns {loop['overruns']}, "
              f"lateness p99 {loop['late_p99_ms']:.3f} ms, CPU share {100 * rec['cpu_share']:.1f} % of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
