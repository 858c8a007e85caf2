"""Fuel models for a diesel engine: the paper's (default) and a BSFC map from a Willans line."""

from __future__ import annotations

from hil_ecu.plant.params import FuelParams


def fuel_rate_lph(fuel: FuelParams, running: bool, power_kw: float, speed_rpm: float) -> float:
    """Fuel flow in l/h for an engine delivering ``power_kw`` at ``speed_rpm``.

    ``paper`` (Section IV): 0.25 l per kWh produced under load, 0.5 l/h at idle; the idle flow is
    the floor while running, and a motored engine (power <= 0 at speed) is on fuel cut.
    ``bsfc``: fuel power = (P + k_f·n) / eta_i, a Willans line, which gives the familiar BSFC
    map shape (poor at low load, best near full load).
    """
    if not running:
        return 0.0
    if fuel.model == "paper":
        if power_kw < -1e-9:
            return 0.0
        return max(fuel.idle_lph, fuel.load_l_per_kwh * power_kw)
    if power_kw < -1e-9:
        return 0.0
    friction_kw = fuel.friction_kw_per_krpm * speed_rpm / 1000.0
    return (max(power_kw, 0.0) + friction_kw) / fuel.indicated_eff / fuel.density_kwh_per_l

