"""The rig's conventional car over WLTC 3b, its CAN log converted and evaluated: the logged fuel rate reproduces
the rig's own fuel figure, and the log holds every frame the rig counted."""

from __future__ import annotations

import json

import pytest

from .conftest import hil_ecu


@pytest.mark.slow
def test_logged_fuel_rate_reproduces_the_rig_fuel_figure(channel: str, tmp_path) -> None:
    log, profile = tmp_path / "x.log", tmp_path / "x.csv"
    run = json.loads(hil_ecu("run", "--vehicle", "conventional", "--cycle", "wltc3b", "--log", str(log), "--json",
                             "--channel", channel).stdout)
    assert run["frames_total"] == sum(1 for line in log.read_text().splitlines() if line.strip())
    hil_ecu("log", "convert", str(log), "--out", str(profile))
    assert "fuel_lph" in profile.read_text().splitlines()[0].split(",")
    size = json.loads(hil_ecu("size", str(profile), "--json").stdout)
    evaluation = size["evaluations"][0]
    assert evaluation["conventional"]["source"] == "logged fuel rate"
    rig_l100 = run["conventional"]["fuel_l_per_100km"]
    assert evaluation["conventional"]["fuel_l_per_100km"] == pytest.approx(rig_l100, rel=0.01)
