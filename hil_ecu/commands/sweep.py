"""``hil-ecu sweep``: a grid of designs on traces and strategies, one row each, and the Pareto front.

    hil-ecu sweep --vehicle base.toml --grid "battery.capacity_ah=30:80:10,eg.nominal_power_kw=30:60:5" \\
        --strategy paper,ecms --cycles wltc3b,nedc [--profiles 'profiles/**/*.parquet'] --out sweep.parquet \\
        [--scheduler auto|none|local|tcp://HOST:8786] [--json]

Each row: the charge-sustaining fuel (SAE J1711) and the utility-factor weighted fuel and charge-depleting range
(UN R154) of the batched simulator (``hil_ecu.sim.batch``), the ICE starts of the charge-sustaining run, and the
design's constraint checks (``hil_ecu.analysis.sizing.design_checks``), each a column. The front is written beside
the table (``sweep-pareto.csv`` for ``sweep.parquet``) and printed. Both files are written whole or not at all.
"""

from __future__ import annotations

import argparse
import math
import time

from hil_ecu.commands._common import positive_float, positive_int, print_json

TYPE_CHECKING = False  # typing is only for the type checker: ``hil-ecu --help`` starts without it
if TYPE_CHECKING:
    from pathlib import Path
    from typing import Any


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sweep", help="evaluate a grid of designs on cycles/profiles; rows and a Pareto front",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", default=None, metavar="FILE.toml", help="the base design (default: the paper's car)")
    p.add_argument("--grid", required=True,
                   help="PARAM=START:STOP:STEP (stop included) or PARAM=VALUE, comma-separated; PARAM is "
                        "section.field of the vehicle TOML (battery.capacity_ah, eg.nominal_power_kw, vehicle.mass_kg, "
                        "…; ice.max_power_kw picks the catalogue engine) or strategy.field (paper.override_kw, ecms.s0)")
    p.add_argument("--strategy", default="paper", help="comma-separated strategies (default: paper)")
    p.add_argument("--cycles", default=None, help="comma-separated cycles (wltc3b, nedc or trace CSVs); default "
                                                  "wltc3b unless --profiles is given")
    p.add_argument("--profiles", default=None, metavar="GLOB",
                   help="measured profiles (hil-ecu log convert output), a quoted glob; '**' is recursive")
    p.add_argument("--out", required=True, metavar="SWEEP.parquet", help="the table (.parquet or .csv)")
    p.add_argument("--costs", default=None, metavar="FILE.toml",
                   help="component mass and cost table (default: the shipped hil_ecu/data/costs.toml)")
    p.add_argument("--scheduler", default=None, metavar="auto|none|local|tcp://HOST:PORT",
                   help="where the chunks run: auto (default: here, or on a LocalCluster for a big grid), none "
                        "(here), local (a LocalCluster, a worker per core) or the address of any Dask scheduler")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of --scheduler local (default: one per core)")
    p.add_argument("--chunk", type=positive_int, default=None, metavar="N",
                   help="designs per task (default: all of them here, one chunk per local worker, 32 on a "
                        "remote cluster)")
    p.add_argument("--dt-s", type=positive_float, default=1.0, help="time step of the traces (default: 1 s)")
    p.add_argument("--out-toml", default=None, metavar="FILE.toml",
                   help="write the cheapest feasible design of the first strategy's front (for run --vehicle)")
    p.add_argument("--fuel-target", type=positive_float, default=None, metavar="L_PER_100KM",
                   help="with --out-toml: the cheapest front design at or below this charge-sustaining fuel")
    p.add_argument("--json", action="store_true", help="print a summary: rows, feasible, front, wall_s")
    p.set_defaults(func=run)


MAX_LANES = 4096  # designs stepped together at most (memory: a few arrays of this many lanes per step)


def default_chunk(designs: int, scheduler: str | None, workers: int | None) -> int:
    """Designs per task. A batch pays for its numpy calls per step, not per design, so the fewer and larger the
    chunks the better: all the designs here, one chunk per worker on a LocalCluster (``auto`` may become one), and
    32 on a remote cluster (tasks small enough to spread and to rerun when a worker is lost)."""
    if scheduler is None:
        return max(1, min(designs, MAX_LANES))
    if scheduler in ("local", "auto"):
        from hil_ecu.cluster import usable_cores

        return max(1, min(math.ceil(designs / (workers or usable_cores())), MAX_LANES))
    return 32


def pareto_path(out: str | Path) -> Path:
    from pathlib import Path

    out = Path(out)
    return out.with_name(f"{out.stem}-pareto.csv")


def _traces(args: argparse.Namespace) -> list:
    import glob
    from pathlib import Path

    from hil_ecu.analysis.sweep import TraceSpec
    from hil_ecu.cycles import load_cycle
    from hil_ecu.errors import ConfigError

    traces = []
    cycles = args.cycles if args.cycles is not None else (None if args.profiles else "wltc3b")
    for name in [c.strip() for c in (cycles or "").split(",") if c.strip()]:
        cycle = load_cycle(name)  # an unknown name or a bad CSV fails here, before any work
        traces.append(TraceSpec("cycle", name, cycle.name))
    if args.profiles:
        files = sorted(glob.glob(args.profiles, recursive=True))
        files = [f for f in files if Path(f).is_file()]
        if not files:
            raise ConfigError(f"--profiles {args.profiles!r} matches no file")
        from hil_ecu.analysis.profile import check_profile, load_profile

        for f in files:
            check_profile(load_profile(f))
            traces.append(TraceSpec("profile", str(Path(f).resolve()), Path(f).stem))
    if not traces:
        raise ConfigError("nothing to drive: give --cycles or --profiles")
    names = [t.name for t in traces]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"two traces are named {', '.join(twice)}: the rows could not tell them apart")
    return traces


def _format_front(front, names: list[str]) -> str:
    if front.empty:
        return "Pareto front: no feasible design with a charge-sustaining figure on every trace"
    cols = ["strategy", "design", *names, "fuel_cs_l_per_100km", "battery_kwh", "component_mass_kg",
            "component_cost_eur"]
    return "Pareto front (mean charge-sustaining fuel over the traces against battery kWh, component kg and EUR):\n" \
        + front[cols].to_string(index=False, float_format=lambda x: f"{x:.3f}")


def _write_table(df, out: Path) -> None:
    from hil_ecu.outputs import atomic_output, atomic_path

    if out.suffix.lower() == ".csv":
        with atomic_output(out, newline="") as fh:
            df.to_csv(fh, index=False)
    else:
        with atomic_path(out) as tmp:
            df.to_parquet(tmp, index=False)


def summary(df, front, grid, wall_s: float, out: Path, pareto: Path) -> dict[str, Any]:
    designs = df.drop_duplicates("design")
    front_rows = [{k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
                  for row in front.to_dict(orient="records")]
    return {"rows": int(len(df)), "designs": int(len(designs)), "feasible": int(designs["feasible"].sum()),
            "front": front_rows, "wall_s": round(wall_s, 3), "out": str(out), "pareto": str(pareto),
            "grid": {name: list(values) for name, values in grid.axes}}


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from hil_ecu.analysis.sweep import collect, design_config, load_costs, pareto_front, parse_grid, plan
    from hil_ecu.analysis.sweep.evaluate import evaluate
    from hil_ecu.cluster import check_scheduler, map_tasks
    from hil_ecu.ems import make_strategy
    from hil_ecu.errors import ConfigError
    from hil_ecu.outputs import atomic_output, check_output_path
    from hil_ecu.plant.config import load_config

    t0 = time.perf_counter()
    scheduler = {"none": None, None: "auto"}.get(args.scheduler, args.scheduler)
    check_scheduler(scheduler)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    out = Path(args.out)
    if out.suffix.lower() not in (".parquet", ".csv"):
        raise ConfigError(f"--out {args.out}: the table is .parquet or .csv")
    pareto = pareto_path(out)
    check_output_path(out)
    check_output_path(pareto)
    if args.out_toml:
        check_output_path(args.out_toml)
    elif args.fuel_target is not None:
        raise ConfigError("--fuel-target needs --out-toml")
    base = load_config(args.vehicle)
    strategies = [s.strip() for s in args.strategy.split(",") if s.strip()]
    if not strategies:
        raise ConfigError("--strategy is empty")
    for s in strategies:
        make_strategy(s, base)
    grid = parse_grid(args.grid)
    costs = load_costs(args.costs)
    traces = _traces(args)
    designs = grid.designs()
    for d in designs if len(designs) <= 2000 else (designs[0], designs[-1]):
        design_config(base, d)  # a design the vehicle file cannot have fails here, before any work
    chunk = args.chunk or default_chunk(len(designs), scheduler, args.workers)
    tasks = plan(base, grid, traces, strategies, chunk, costs, dt_s=args.dt_s)
    # about 40 ms per design, trace, strategy and repeated run; the procedures repeat a trip about 12 times
    cost_s = 0.5 * chunk * len(traces) * len(strategies)
    chunks = map_tasks(evaluate, tasks, scheduler=scheduler, progress=True, workers=args.workers, cost_s=cost_s,
                       label="chunks")
    df = collect(chunks, grid)
    front = pareto_front(df, list(grid.names))
    chosen = None
    if args.out_toml:
        from hil_ecu.analysis.sweep import cheapest
        from hil_ecu.plant.config import config_to_toml

        best = cheapest(front[front["strategy"] == strategies[0]], args.fuel_target)
        if best is None:
            target = "" if args.fuel_target is None else f" at or below {args.fuel_target:g} l/100 km"
            raise ConfigError(f"--out-toml: no feasible design on the {strategies[0]} front{target}; nothing written")
        chosen = {name: float(best[name]) for name in grid.names}
    with atomic_output(pareto, newline="") as fh:
        front.to_csv(fh, index=False)
    _write_table(df, out)
    if chosen is not None:
        with atomic_output(args.out_toml) as fh:
            fh.write(config_to_toml(design_config(base, chosen)))
    wall_s = time.perf_counter() - t0
    info = summary(df, front, grid, wall_s, out, pareto)
    if chosen is not None:
        info["chosen"] = {"strategy": strategies[0], "design": chosen, "toml": str(args.out_toml)}
    if args.json:
        print_json(info)
        return 0
    print(f"{info['designs']} designs x {len(traces)} trace(s) x {len(strategies)} strategy(ies) = {info['rows']} rows "
          f"in {wall_s:.1f} s; {info['feasible']} design(s) feasible; written to {out} and {pareto}")
    print(_format_front(front, list(grid.names)))
    if chosen is not None:
        shown = ", ".join(f"{k}={v:g}" for k, v in chosen.items())
        print(f"cheapest feasible on the {strategies[0]} front: {shown}; written to {args.out_toml}")
    return 0
