"""The paper's evaluation: replay a measured power profile through the series hybrid's energy path.

Section IV applies the algorithm "on this set of data": the conventional car's measured engine power
becomes the hybrid's traction demand. Per sample: wheel power = engine power × the conventional
driveline efficiency; decelerations that the engine did not supply are recoverable (m·a·v + road load);
the TEM turns wheel power into DC power; the strategy, genset and battery are the same objects the
simulator and the rig step.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hil_ecu.analysis.profile import row_durations_s
from hil_ecu.ems import EmsInputs, Strategy
from hil_ecu.plant.battery import Battery
from hil_ecu.plant.fuel import fuel_rate_lph
from hil_ecu.plant.genset import Genset, IceMode
from hil_ecu.plant.params import PowertrainConfig
from hil_ecu.plant.vehicle import VehicleBody
from hil_ecu.sim.result import RunResult
from hil_ecu.sim.series import soc_corrected_fuel_l


def conventional_fuel_l(df: pd.DataFrame, config: PowertrainConfig) -> tuple[float, str]:
    """Fuel of the measured car on the trip: its logged fuel rate where present, else the fuel model."""
    t = df["time_s"].to_numpy(float)
    dt = row_durations_s(t)
    if "fuel_lph" in df.columns and df["fuel_lph"].notna().all():
        return float(np.sum(df["fuel_lph"].to_numpy(float) * dt) / 3600.0), "logged fuel rate"
    p = df["power_kw"].to_numpy(float)
    rpm = df["engine_rpm"].to_numpy(float) if "engine_rpm" in df.columns else np.full(len(df), 1500.0)
    fuel = [fuel_rate_lph(config.fuel, True, float(pk), float(r)) for pk, r in zip(p, rpm, strict=True)]
    return float(np.sum(np.asarray(fuel) * dt) / 3600.0), f"{config.fuel.model} fuel model on the measured power"


def replay_profile(df: pd.DataFrame, strategy: Strategy, config: PowertrainConfig,
                   soc_start: float | None = None, conventional_eff: float | None = None) -> tuple[RunResult, pd.DataFrame]:
    vp, tp, bp = config.vehicle, config.tem, config.battery
    eta_conv = conventional_eff or config.conventional.driveline_eff
    body = VehicleBody(vp)
    genset = Genset(config.ice, config.eg, config.fuel)
    battery = Battery(bp)
    if soc_start is not None:
        battery.state.soc = soc_start
    t = df["time_s"].to_numpy(float)
    v = df["speed_kmh"].to_numpy(float) / 3.6
    p_eng = df["power_kw"].to_numpy(float)
    grade = np.radians(df["grade_deg"].fillna(0.0).to_numpy(float)) if "grade_deg" in df.columns else np.zeros(len(df))
    dt = row_durations_s(t)
    accel = np.gradient(v, t)
    chain = tp.gearbox_eff * tp.efficiency
    soc0 = battery.state.soc
    fuel_l = ice_on_s = e_term = e_chem = 0.0
    soc_min_seen = soc0
    rows = []
    for i in range(len(t)):
        if p_eng[i] > 0.0:
            p_wheel = p_eng[i] * eta_conv
        else:
            f_res = body.resistance_n(v[i], grade[i])
            p_wheel = min((vp.mass_kg * accel[i] + f_res) * v[i] / 1000.0, 0.0)
            if v[i] * 3.6 < tp.min_regen_speed_kmh:
                p_wheel = 0.0
        if p_wheel >= 0:
            p_dc = p_wheel / chain
        else:
            p_dc = max(p_wheel * chain, -battery.charge_limit_kw(), -tp.peak_power_kw)
        cmd = strategy.step(EmsInputs(max(p_dc, 0.0), max(-p_dc, 0.0), v[i] * 3.6, battery.state.soc,
                                      genset.max_power_kw(), bp.soc_min, bp.soc_max), float(dt[i]))
        gp = genset.step(cmd.ice_mode, cmd.p_ice_set_kw, float(dt[i]))
        bpw = battery.step(p_dc + vp.aux_power_kw - gp.p_dc_kw, float(dt[i]))
        fuel_l += gp.fuel_lph * dt[i] / 3600.0
        ice_on_s += dt[i] if gp.mode != IceMode.OFF else 0.0
        e_term += bpw.p_terminal_kw * dt[i] / 3600.0
        e_chem += bpw.p_chem_kw * dt[i] / 3600.0
        soc_min_seen = min(soc_min_seen, bpw.soc)
        rows.append((t[i], v[i] * 3.6, p_eng[i], p_dc, int(gp.mode), gp.p_ice_kw, gp.fuel_lph, bpw.soc))
    distance_km = float(np.sum(v * dt) / 1000.0)
    result = RunResult(
        powertrain="series_hybrid", cycle=df.attrs.get("name", "profile"), strategy=strategy.name,
        distance_km=distance_km, duration_s=float(np.sum(dt)), fuel_l=fuel_l, trace_miss_s=0.0,
        soc_start=soc0, soc_end=battery.state.soc, ice_on_s=ice_on_s, ice_starts=genset.state.starts,
        electric_kwh=e_term, fuel_l_soc_corrected=soc_corrected_fuel_l(config, fuel_l, e_chem),
        extra={"soc_min": round(soc_min_seen, 5), "energy_swing_kwh": round((soc0 - soc_min_seen) * bp.capacity_kwh, 4)},
    )
    history = pd.DataFrame(rows, columns=["time_s", "speed_kmh", "p_engine_conv_kw", "tem_dc_kw", "ice_mode",
                                          "p_ice_kw", "fuel_lph", "soc"])
    return result, history
