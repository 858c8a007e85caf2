"""``hil-ecu simulate``: the offline simulator — conventional car and series hybrid on one trace."""

from __future__ import annotations

import argparse

from hil_ecu.commands._common import fraction, positive_float, print_json


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("simulate", help="offline simulation of the conventional car and the series hybrid")
    p.add_argument("--cycle", default="wltc3b", help="wltc3b, nedc or a CSV trace (time_s,speed_kmh[,grade_deg])")
    p.add_argument("--strategy", default="paper", help="energy management: paper, thermostat, follower")
    p.add_argument("--vehicle", default=None, metavar="FILE.toml", help="component sizes and parameters")
    p.add_argument("--efficiency", default=None, choices=("ideal", "with-inverters"),
                   help="EG/TEM efficiency preset (Section IV): 80/90 %% or 70/80 %%")
    p.add_argument("--soc-start", type=fraction, default=None, help="initial battery SOC (default 0.80)")
    p.add_argument("--dt-s", type=positive_float, default=0.1, help="time step in seconds")
    p.add_argument("--history", default=None, metavar="OUT.csv", help="write the series hybrid's per-step history")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil_ecu.sim.run import run_comparison

    summary, histories = run_comparison(
        args.cycle, args.strategy, args.vehicle, args.dt_s, args.efficiency, args.soc_start
    )
    if args.history:
        histories["series_hybrid"].to_dataframe().to_csv(args.history, index=False)
    if args.json:
        print_json(summary)
        return 0
    from hil_ecu.sim.run import format_summary

    print(format_summary(summary))
    return 0
