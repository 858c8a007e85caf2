"""``hil-ecu size``: dimension the series hybrid from measured profiles and evaluate it on them."""

from __future__ import annotations

import argparse

from hil_ecu.commands._common import fraction, positive_float, print_json


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("size", help="size the series hybrid from power profiles (Table 6) and evaluate it")
    p.add_argument("profiles", nargs="+", metavar="PROFILE", help="profiles from hil-ecu log convert (.csv/.parquet)")
    p.add_argument("--strategy", default="paper", help="energy management replayed on each profile")
    p.add_argument("--vehicle", default=None, metavar="FILE.toml", help="base vehicle and component parameters")
    p.add_argument("--dod", type=fraction, default=0.5, help="usable depth of discharge for the energy swing")
    p.add_argument("--out-toml", default=None, metavar="FILE.toml",
                   help="write the sized powertrain (its engine's fuel map named in it) for run/simulate")
    p.add_argument("--optimise", action="store_true",
                   help="sweep designs around the sized one on the profiles (hil-ecu sweep) and pick the cheapest "
                        "feasible design of the Pareto front; --out-toml writes that design")
    p.add_argument("--fuel-target", type=positive_float, default=None, metavar="L_PER_100KM",
                   help="with --optimise: the cheapest front design whose charge-sustaining fuel is at most this")
    p.add_argument("--grid", default=None,
                   help="with --optimise: the designs to sweep, as hil-ecu sweep --grid (default: battery Ah 60-140 %% "
                        "of the sized, EG power -5..+10 kW, the sized engine and the next larger)")
    p.add_argument("--scheduler", default=None, metavar="auto|none|local|tcp://HOST:PORT",
                   help="with --optimise: where the sweep runs (as hil-ecu sweep; default auto)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def default_grid(sized) -> str:
    """Designs around the sized one: battery Ah 60-140 %, EG power -5..+10 kW, the sized engine and the next."""
    from hil_ecu.analysis.sizing import engine_catalogue

    ah = sized.battery.capacity_ah
    lo, hi = max(round(0.6 * ah), 1), max(round(1.4 * ah), 2)
    step = max(round((hi - lo) / 4), 1)
    eg = sized.eg.nominal_power_kw
    ratings = [e.rated_kw for e in engine_catalogue()]
    ice = [r for r in ratings if r >= sized.ice.max_power_kw - 1e-9][:2]
    ice_spec = f"{ice[0]:g}:{ice[-1]:g}:{max(ice[-1] - ice[0], 1):g}"
    return (f"battery.capacity_ah={lo}:{lo + 4 * step}:{step},eg.nominal_power_kw={max(eg - 5, 5):g}:{eg + 10:g}:5,"
            f"ice.max_power_kw={ice_spec}")


def optimise(args: argparse.Namespace, sized, paths: list[str]) -> dict:
    """The sweep over the profiles around the sized design, its front and the cheapest feasible design on it."""
    from pathlib import Path

    from hil_ecu.analysis.sweep import TraceSpec, cheapest, collect, design_config, pareto_front, parse_grid, plan
    from hil_ecu.analysis.sweep.evaluate import evaluate
    from hil_ecu.cluster import map_tasks
    from hil_ecu.errors import ConfigError

    grid = parse_grid(args.grid or default_grid(sized))
    traces = [TraceSpec("profile", str(Path(p).resolve()), Path(p).stem) for p in paths]
    scheduler = {"none": None, None: "auto"}.get(args.scheduler, args.scheduler)
    for d in grid.designs():
        design_config(sized, d)
    tasks = plan(sized, grid, traces, [args.strategy])
    chunks = map_tasks(evaluate, tasks, scheduler=scheduler, progress=True, cost_s=16.0 * len(traces),
                       label="chunks")
    rows = collect(chunks, grid)
    front = pareto_front(rows, list(grid.names))
    best = cheapest(front, args.fuel_target)
    if best is None:
        target = "" if args.fuel_target is None else f" at or below {args.fuel_target:g} l/100 km"
        raise ConfigError(f"no feasible design of the swept grid ({grid.size} designs) has a charge-sustaining "
                          f"figure{target}: widen --grid or relax --fuel-target")
    design = {name: float(best[name]) for name in grid.names}
    chosen = design_config(sized, design)
    return {"grid": {n: list(v) for n, v in grid.axes}, "designs": grid.size, "front": front, "design": design,
            "chosen": best, "config": chosen}


def run(args: argparse.Namespace) -> int:
    from hil_ecu.analysis.evaluate import format_evaluation, format_table6, size_and_evaluate
    from hil_ecu.analysis.profile import load_profile
    from hil_ecu.ems import make_strategy
    from hil_ecu.outputs import atomic_output, check_output_path
    from hil_ecu.plant.config import config_to_toml, load_config

    config = load_config(args.vehicle)
    make_strategy(args.strategy, config)  # fail early on a bad name
    if not args.optimise:
        for flag, value in (("--fuel-target", args.fuel_target), ("--grid", args.grid),
                            ("--scheduler", args.scheduler)):
            if value is not None:
                from hil_ecu.errors import ConfigError

                raise ConfigError(f"{flag} needs --optimise")
    if args.out_toml:
        check_output_path(args.out_toml)
    if args.optimise:
        from hil_ecu.analysis.sweep import parse_grid
        from hil_ecu.cluster import check_scheduler

        check_scheduler({"none": None, None: "auto"}.get(args.scheduler, args.scheduler))
        if args.grid:
            parse_grid(args.grid)  # a malformed grid fails before the sizing
    profiles = [load_profile(p) for p in args.profiles]
    sizing, sized, evaluations, _ = size_and_evaluate(profiles, config, args.strategy, args.dod)
    best = optimise(args, sized, args.profiles) if args.optimise else None
    if args.out_toml:
        with atomic_output(args.out_toml) as fh:
            fh.write(config_to_toml(best["config"] if best else sized))
    if args.json:
        out = {"sizing": sizing.as_dict(), "evaluations": evaluations, "strategy": args.strategy}
        if best:
            front = best["front"]
            out["optimised"] = {"design": best["design"], "designs": best["designs"], "grid": best["grid"],
                                "fuel_cs_l_per_100km": float(best["chosen"]["fuel_cs_l_per_100km"]),
                                "component_cost_eur": float(best["chosen"]["component_cost_eur"]),
                                "battery_kwh": float(best["chosen"]["battery_kwh"]),
                                "front": front.to_dict(orient="records"), "fuel_target": args.fuel_target}
        print_json(out)
        return 0
    print(format_table6(sizing))
    print()
    print(f"energy management '{args.strategy}' on each profile (sized powertrain): charge-sustaining (SAE J1711) "
          "first, weighted (UN R154), then this trip from a full battery (plug-in, battery energy free):")
    print(format_evaluation(evaluations))
    if best:
        from hil_ecu.commands.sweep import _format_front

        c = best["chosen"]
        print()
        print(f"optimised over {best['designs']} designs on the profiles: " + _format_front(best["front"],
                                                                                           list(best["design"])))
        shown = ", ".join(f"{k}={v:g}" for k, v in best["design"].items())
        print(f"chosen (cheapest feasible on the front{'' if args.fuel_target is None else f', CS fuel <= {args.fuel_target:g} l/100 km'}): "
              f"{shown}: {c['fuel_cs_l_per_100km']:.3f} l/100 km CS, {c['battery_kwh']:.1f} kWh, "
              f"{c['component_mass_kg']:.0f} kg, {c['component_cost_eur']:.0f} EUR"
              + (f"; written to {args.out_toml}" if args.out_toml else ""))
    return 0
