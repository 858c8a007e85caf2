"""Size the series hybrid from measured profiles and evaluate the strategy on each, as Section IV does."""

from __future__ import annotations

from typing import Any

import pandas as pd

from hil_ecu.analysis.sizing import SizingResult, size_powertrain, sized_config
from hil_ecu.ems import make_strategy
from hil_ecu.plant.params import PowertrainConfig
from hil_ecu.sim.replay import conventional_fuel_l, replay_profile


def evaluate_profile(df: pd.DataFrame, config: PowertrainConfig, strategy: str = "paper") -> tuple[dict[str, Any], pd.DataFrame]:
    result, history = replay_profile(df, make_strategy(strategy), config)
    conv_l, conv_source = conventional_fuel_l(df, config)
    hy = result.as_dict()
    km = max(result.distance_km, 1e-9)
    conv_l100 = 100.0 * conv_l / km
    usable_kwh = config.battery.capacity_kwh * (config.battery.soc_max - config.battery.soc_min)
    kwh_100 = hy["electric_kwh_per_100km"]
    out = {
        "profile": df.attrs.get("name", "profile"),
        "distance_km": round(result.distance_km, 4),
        "duration_s": round(result.duration_s, 2),
        "mean_speed_kmh": round(result.distance_km / (result.duration_s / 3600.0), 3) if result.duration_s else 0.0,
        "conventional": {"fuel_l_per_100km": round(conv_l100, 4), "source": conv_source},
        "series_hybrid": hy,
        "hybrid_range_km": round(100.0 * usable_kwh / kwh_100, 2) if kwh_100 > 1e-6 else None,
        "fuel_saving_pct": round(100.0 * (conv_l100 - hy["fuel_l_per_100km"]) / conv_l100, 3) if conv_l100 > 0 else None,
    }
    return out, history


def size_and_evaluate(profiles: list[pd.DataFrame], config: PowertrainConfig, strategy: str = "paper",
                      dod: float = 0.5) -> tuple[SizingResult, PowertrainConfig, list[dict[str, Any]], list[pd.DataFrame]]:
    swings = [replay_profile(df, make_strategy(strategy), config)[0].extra["energy_swing_kwh"] for df in profiles]
    sizing = size_powertrain(profiles, config, max(swings, default=0.0), dod=dod)
    sized = sized_config(config, sizing)
    evaluations, histories = [], []
    for df in profiles:
        e, h = evaluate_profile(df, sized, strategy)
        evaluations.append(e)
        histories.append(h)
    return sizing, sized, evaluations, histories


def format_table6(s: SizingResult) -> str:
    rows = [
        ("ICE displacement", "cm3", f"{s.ice_displacement_cm3} ({s.ice_name})"),
        ("ICE peak power / engine speed", "kW/RPM", f"{s.ice_peak_kw:g}/{s.ice_peak_rpm}"),
        ("ICE peak torque / engine speed", "N·m/RPM", f"{s.ice_torque_nm:g}/{s.ice_torque_rpm}"),
        ("EG nominal power", "kW", f"{s.eg_nominal_kw:g} (needs {s.eg_required_kw:.1f})"),
        ("TEM nominal power / motor speed", "kW/RPM", f"{s.tem_nominal_kw:g}/{s.tem_rpm:g}"),
        ("TEM peak power / motor speed", "kW/RPM", f"{s.tem_peak_kw:g}/{s.tem_rpm:g} for {s.tem_peak_s:g} s"),
        ("HVB capacity", "kWh", f"{s.hvb_kwh:g}"),
        ("HVB capacity", "Ah", f"{s.hvb_ah:g} (by {s.hvb_ah_by})"),
        ("HVB nominal voltage", "V", f"{s.hvb_voltage_v:g}"),
        ("HVB nominal discharge rate", "C", f"{s.hvb_nominal_c:g}"),
        ("HVB peak discharge rate (30 s)", "C", f"{s.hvb_peak_c:g}"),
        ("design points (85 %)", "kW", f"{s.design_100_kw:.1f} @ 100 km/h, {s.design_130_kw:.1f} @ 130 km/h"),
    ]
    width = max(len(r[0]) for r in rows)
    lines = ["Table 6 (sized from the profiles)"] + [f"  {a:<{width}}  {b:<8} {c}" for a, b, c in rows]
    return "\n".join(lines)


def format_evaluation(evaluations: list[dict[str, Any]]) -> str:
    head = f"{'profile':<22}{'km':>8}{'km/h':>7}{'conv l/100':>11}{'hyb l/100':>10}{'kWh/100':>9}{'range km':>9}{'saving %':>9}"
    lines = [head]
    for e in evaluations:
        h = e["series_hybrid"]
        rng = f"{e['hybrid_range_km']:.0f}" if e["hybrid_range_km"] else "-"
        sav = f"{e['fuel_saving_pct']:.1f}" if e["fuel_saving_pct"] is not None else "-"
        lines.append(f"{e['profile'][:21]:<22}{e['distance_km']:>8.2f}{e['mean_speed_kmh']:>7.1f}"
                     f"{e['conventional']['fuel_l_per_100km']:>11.3f}{h['fuel_l_per_100km']:>10.3f}"
                     f"{h['electric_kwh_per_100km']:>9.2f}{rng:>9}{sav:>9}")
    return "\n".join(lines)
