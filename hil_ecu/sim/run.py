"""The comparison a user runs: both powertrains on one trace, summarised under stable keys."""

from __future__ import annotations

from typing import Any

from hil_ecu.cycles import load_cycle
from hil_ecu.ems import make_strategy
from hil_ecu.errors import ConfigError
from hil_ecu.plant.params import PowertrainConfig, load_config
from hil_ecu.sim.conventional import simulate_conventional
from hil_ecu.sim.result import History
from hil_ecu.sim.series import simulate_series


def with_soc_start(config: PowertrainConfig, soc_start: float | None) -> PowertrainConfig:
    """The configuration with another initial SOC (validated like any battery parameter)."""
    if soc_start is None:
        return config
    import dataclasses

    from hil_ecu.plant.params import validate

    return validate(dataclasses.replace(config, battery=dataclasses.replace(config.battery, soc_initial=soc_start)))


def check_sizing(config: PowertrainConfig, cycle) -> None:
    """Refuse a design whose TEM cannot meet the trace's steady road load anywhere on it."""
    from hil_ecu.plant.vehicle import road_load

    worst_kw, worst_t = 0.0, 0.0
    for t, v, g in zip(cycle.time_s, cycle.speed_kmh, cycle.grade_deg, strict=True):
        p_kw = road_load(config.vehicle, float(v), float(g)).p_wheel_kw / config.tem.gearbox_eff
        if p_kw > worst_kw:
            worst_kw, worst_t = p_kw, float(t)
    if worst_kw > config.tem.peak_power_kw:
        raise ConfigError(
            f"impossible sizing: the trace needs {worst_kw:.1f} kW of steady traction at t={worst_t:g} s, "
            f"above the TEM's {config.tem.peak_power_kw:g} kW peak"
        )


def summarise(conv, series, ledger, dt_s: float, config: PowertrainConfig) -> dict[str, Any]:
    conv_l100 = conv.fuel_l_per_100km
    hy = series.as_dict()
    saving = 100.0 * (conv_l100 - series.fuel_l_per_100km) / conv_l100 if conv_l100 > 0 else 0.0
    saving_corr = 100.0 * (conv_l100 - hy["fuel_l_per_100km_soc_corrected"]) / conv_l100 if conv_l100 > 0 else 0.0
    return {
        "cycle": series.cycle,
        "strategy": series.strategy,
        "distance_km": round(series.distance_km, 4),
        "duration_s": round(series.duration_s, 3),
        "dt_s": dt_s,
        "convention": "physical",
        "efficiency": {"eg": config.eg.efficiency, "tem": config.tem.efficiency},
        "conventional": conv.as_dict(),
        "series_hybrid": hy,
        "fuel_saving_pct": round(saving, 3),
        "fuel_saving_pct_soc_corrected": round(saving_corr, 3),
        "trace_miss_s": round(max(conv.trace_miss_s, series.trace_miss_s), 2),
        "energy_kwh": {k: round(v, 5) for k, v in ledger.as_kwh().items()},
    }


def run_comparison(
    cycle_name: str, strategy_name: str, vehicle_file: str | None = None, dt_s: float = 0.1,
    efficiency: str | None = None, soc_start: float | None = None,
) -> tuple[dict[str, Any], dict[str, History]]:
    strategy = make_strategy(strategy_name)
    config = with_soc_start(load_config(vehicle_file, efficiency), soc_start)
    cycle = load_cycle(cycle_name)
    check_sizing(config, cycle)
    conv, conv_hist, _ = simulate_conventional(cycle, config, dt_s)
    series, series_hist, ledger = simulate_series(cycle, strategy, config, dt_s)
    return summarise(conv, series, ledger, dt_s, config), {"conventional": conv_hist, "series_hybrid": series_hist}


def format_summary(s: dict[str, Any]) -> str:
    c, h = s["conventional"], s["series_hybrid"]
    lines = [
        f"cycle {s['cycle']}: {s['distance_km']:.3f} km in {s['duration_s']:.0f} s, strategy {s['strategy']}, "
        f"dt {s['dt_s']} s, {s['convention']} convention, EG {s['efficiency']['eg']:.0%} / TEM {s['efficiency']['tem']:.0%}",
        f"{'':<34}{'conventional':>14}{'series hybrid':>16}",
        f"{'fuel (l/100 km)':<34}{c['fuel_l_per_100km']:>14.3f}{h['fuel_l_per_100km']:>16.3f}",
        f"{'fuel, SOC-corrected (l/100 km)':<34}{c['fuel_l_per_100km']:>14.3f}{h['fuel_l_per_100km_soc_corrected']:>16.3f}",
        f"{'electric (kWh/100 km)':<34}{'':>14}{h['electric_kwh_per_100km']:>16.3f}",
        f"{'SOC start -> end':<34}{'':>14}{h['soc_start']:>9.3f} -> {h['soc_end']:.3f}",
        f"{'ICE on (s) / starts':<34}{'':>14}{h['ice_on_s']:>10.0f} / {h['ice_starts']}",
        f"fuel saving {s['fuel_saving_pct']:.1f} % (SOC-corrected {s['fuel_saving_pct_soc_corrected']:.1f} %), "
        f"trace missed {s['trace_miss_s']:.1f} s",
    ]
    return "\n".join(lines)
