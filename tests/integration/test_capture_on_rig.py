"""The in-process tester on a time-scaled wall-clock rig: capture -> convert equals the plant within a sample."""

from __future__ import annotations

import json

import can
import cantools
import numpy as np
import pytest

from hil_ecu.logs.vcds import read_vcds

from .conftest import REPO, hil_ecu

TRACE = "time_s,speed_kmh\n0,0\n3,0\n20,70\n35,70\n45,30\n55,0\n60,0\n"


def _plant_series(log_path, dbc) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Full-rate signals of the simultaneous CAN log, times relative to its first frame (rig time 0)."""
    series: dict[str, list[tuple[float, float]]] = {"speed": [], "rpm": [], "torque": []}
    t0 = None
    for msg in can.LogReader(str(log_path)):
        t0 = msg.timestamp if t0 is None else t0
        if msg.arbitration_id == dbc.get_message_by_name("VEH_Status").frame_id:
            series["speed"].append((msg.timestamp - t0, dbc.decode_message(msg.arbitration_id, msg.data)["VehicleSpeed"]))
        elif msg.arbitration_id == dbc.get_message_by_name("ECM_Engine").frame_id:
            sig = dbc.decode_message(msg.arbitration_id, msg.data)
            series["rpm"].append((msg.timestamp - t0, sig["EngineSpeed"]))
            series["torque"].append((msg.timestamp - t0, sig["EngineTorque"]))
    return {k: (np.array([t for t, _ in v]), np.array([x for _, x in v])) for k, v in series.items()}


@pytest.mark.slow
def test_capture_then_convert_matches_the_plant(channel: str, tmp_path) -> None:
    trace = tmp_path / "trace.csv"
    trace.write_text(TRACE)
    csv, log, profile = tmp_path / "cap.csv", tmp_path / "run.log", tmp_path / "profile.csv"
    record = json.loads(hil_ecu("run", "--vehicle", "conventional", "--cycle", str(trace), "--clock", "wall",
                                "--time-scale", "10", "--capture", "engine,vehicle", "--capture-out", str(csv),
                                "--capture-rate-hz", "1", "--log", str(log), "--channel", channel, "--json").stdout)
    assert record["capture"]["rows"] >= 50 and record["capture"]["error"] is None
    assert record["wall_s"] < 0.25 * record["simulated_s"]
    hil_ecu("log", "convert", str(csv), "--out", str(profile))
    import pandas as pd

    df = pd.read_csv(profile)
    assert {"speed_kmh", "engine_rpm", "torque_nm", "fuel_lph"} <= set(df.columns)
    raw = read_vcds(csv)
    t0 = float(np.nanmin(raw.fields[0].time_s))  # convert puts the first stamp at 0
    plant = _plant_series(log, cantools.database.load_file(str(REPO / "dbc" / "series_hybrid.dbc")))
    period_s = 1.0
    mismatches = 0
    for column, key, tol in (("speed_kmh", "speed", 0.05), ("engine_rpm", "rpm", 0.5), ("torque_nm", "torque", 0.2)):
        t, v = plant[key]
        for time_s, value in zip(df["time_s"], df[column], strict=True):
            lo, hi = t0 + time_s - period_s, t0 + time_s + 2 * period_s  # the row's period, ± one sample
            window = v[(t >= lo) & (t <= hi)]
            assert window.size, (column, time_s)
            if not (window.min() - tol <= value <= window.max() + tol):
                mismatches += 1
    assert mismatches == 0
    assert df["speed_kmh"].max() == pytest.approx(70.0, abs=2.0)
