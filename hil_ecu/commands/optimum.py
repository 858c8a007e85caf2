"""``hil-ecu optimum``: the least fuel the series hybrid can burn on a trip, and every strategy's gap to it.

Deterministic dynamic programming (``hil_ecu.sim.dp``) over SOC and engine on/off with a start cost, charge-
sustaining from ``--soc-start``; each strategy's SAE J1711 charge-sustaining fuel on the same trip and its gap to the
optimum between its own balanced run's SOCs (``hil_ecu.analysis.optimum``).
"""

from __future__ import annotations

import argparse

from hil_ecu.commands._common import fraction, positive_float, print_json


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("optimum", help="dynamic-programming optimum of a trip and every strategy's gap to it",
                              description=__doc__)
    p.add_argument("--cycle", default="wltc3b",
                   help="wltc3b, nedc, a CSV trace (time_s,speed_kmh[,grade_deg]) or a power profile (with power_kw)")
    p.add_argument("--vehicle", default=None, metavar="FILE.toml", help="the series hybrid's components")
    p.add_argument("--soc-start", type=fraction, default=0.55, help="start and end SOC of the optimum (default 0.55)")
    p.add_argument("--dt-s", type=positive_float, default=1.0, help="time step of a trace (default 1 s)")
    p.add_argument("--soc-points", type=int, default=201, help="SOC grid points over the battery window (default 201)")
    p.add_argument("--p-step-kw", type=positive_float, default=0.5, help="genset set-point step (default 0.5 kW)")
    p.add_argument("--strategy", action="append", default=None, metavar="NAME",
                   help="compare only these strategies (default: every one)")
    p.add_argument("--history", default=None, metavar="OUT.csv", help="write the optimal trajectory, one row per step")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def _demand(cycle: str, config, dt_s: float):
    from pathlib import Path

    from hil_ecu.cycles import STANDARD_CYCLES, load_cycle
    from hil_ecu.sim.demand import profile_demand, trace_demand

    path = Path(cycle)
    if cycle.lower() not in STANDARD_CYCLES and path.is_file() and _is_profile(path):
        from hil_ecu.analysis.profile import load_profile

        return profile_demand(load_profile(path), config)
    return trace_demand(load_cycle(cycle), config, dt_s)


def _is_profile(path) -> bool:
    """A power profile (``log convert``'s output) rather than a speed trace: Parquet, or a CSV with ``power_kw``."""
    if path.suffix.lower() in (".parquet", ".pq"):
        return True
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            header = fh.readline()
    except OSError:
        return False
    return "power_kw" in [c.strip().lower() for c in header.split(",")]


def run(args: argparse.Namespace) -> int:
    from hil_ecu.analysis.optimum import compare
    from hil_ecu.ems import STRATEGIES
    from hil_ecu.errors import ConfigError
    from hil_ecu.outputs import atomic_output, check_output_path
    from hil_ecu.plant.config import load_config
    from hil_ecu.plant.params import SERIES_HYBRID
    from hil_ecu.sim.dp import DpGrid

    if args.vehicle == "conventional":
        raise ConfigError("optimum needs a series hybrid: the conventional car has no energy management to optimise")
    config = load_config(args.vehicle)
    if config.powertrain != SERIES_HYBRID:
        raise ConfigError(f"optimum needs a series hybrid: {args.vehicle} says powertrain = {config.powertrain!r}")
    if not 11 <= args.soc_points <= 2001:
        raise ConfigError(f"--soc-points must be between 11 and 2001, got {args.soc_points}")
    for name in args.strategy or ():
        if name not in STRATEGIES:
            raise ConfigError(f"unknown strategy {name!r} (known: {', '.join(STRATEGIES)})")
    if args.history:
        check_output_path(args.history)
    demand = _demand(args.cycle, config, args.dt_s)
    result = compare(demand, config, args.soc_start, tuple(args.strategy) if args.strategy else None,
                     DpGrid(args.soc_points, args.p_step_kw))
    best = result.pop("_optimum")
    if args.history:
        with atomic_output(args.history, newline="") as fh:
            best.history.to_csv(fh, index=False)
    if args.json:
        print_json(result)
        return 0
    print(format_result(result))
    return 0


def format_result(r: dict) -> str:
    g = r["grid"]
    lines = [
        f"optimum on {r['trip']} ({r['distance_km']:.2f} km, {r['duration_s']:.0f} s), charge-sustaining from SOC "
        f"{r['soc_start']:.3f}: {r['fuel_l_per_100km']:.3f} l/100 km (ICE on {r['ice_on_s']:.0f} s, "
        f"{r['ice_starts']} starts)",
        f"grid: {g['soc_points']} SOC points over {g['soc_lo']:.2f}-{g['soc_hi']:.2f}, set points every "
        f"{g['p_step_kw']:g} kW, engine off/on, a start {g['start_fuel_g']:g} g",
        f"{'strategy':<12}{'CS l/100 km':>12}{'optimum':>10}{'gap %':>8}   SAE J1711",
    ]
    for name, s in r["strategies"].items():
        if s["fuel_l_per_100km_cs"] is None:
            lines.append(f"{name:<12}{'-':>12}{'-':>10}{'-':>8}   {s['cs']['method']}")
            continue
        lines.append(f"{name:<12}{s['fuel_l_per_100km_cs']:>12.3f}{s['optimum_l_per_100km']:>10.3f}"
                     f"{s['gap_pct']:>8.2f}   {s['cs']['method']}, SOC {s['soc_start']:.3f} -> {s['soc_end']:.3f}")
    return "\n".join(lines)
