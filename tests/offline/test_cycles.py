"""The shipped traces against paper-figures.md, and user traces' error messages."""

from __future__ import annotations

import pytest

from hil_ecu.cycles import load_cycle
from hil_ecu.errors import CycleError


def test_wltc_class_3b():
    c = load_cycle("wltc3b")
    assert len(c.time_s) == 1801 and c.time_s[0] == 0 and c.time_s[-1] == 1800
    assert c.max_speed_kmh == pytest.approx(131.3)
    assert c.distance_km == pytest.approx(23.266, abs=0.001)
    assert c.mean_speed_kmh == pytest.approx(46.5, abs=0.05)
    durations = {k: b - a for k, (a, b) in c.phases.items()}
    assert durations == {"low": 589, "middle": 433, "high": 455, "extra_high": 323}
    # the high phase peaks at 97.4 km/h; a corrupted copy of it would not
    lo, hi = c.phases["high"]
    assert c.speed_kmh[lo:hi + 1].max() == pytest.approx(97.4)


def test_nedc():
    c = load_cycle("nedc")
    assert len(c.time_s) == 1180
    assert c.max_speed_kmh == 120.0
    assert c.distance_km == pytest.approx(11.01, abs=0.01)
    assert c.mean_speed_kmh == pytest.approx(33.6, abs=0.05)
    assert sum(b - a for a, b in c.phases.values()) == 1180


def test_user_trace_and_grade(tmp_path):
    p = tmp_path / "trip.csv"
    p.write_text("time_s,speed_kmh,grade_deg\n0,0,0\n10,36,1.5\n20,36,1.5\n")
    c = load_cycle(p)
    assert c.speed_at(5) == pytest.approx(18.0)
    assert c.grade_at(15) == pytest.approx(1.5)
    assert c.distance_km == pytest.approx(0.15)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("time_s,speed_kmh\n0,0\n1,abc\n", ":3: expected numbers"),
        ("time_s,speed_kmh\n0,0\n0,5\n", ":3: time 0.0 s is not after"),
        ("time_s,speed_kmh\n0,0\n1,-4\n", ":3: negative speed"),
        ("t_x,v\n0,0\n", ":1: header must name"),
        ("time_s,speed_kmh\n0,0\n", "at least two samples"),
    ],
)
def test_malformed_trace_names_the_line(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(CycleError, match=message):
        load_cycle(p)


def test_unknown_cycle_name():
    with pytest.raises(CycleError, match="unknown cycle 'ftp75'"):
        load_cycle("ftp75")
