"""Power profiles: the table ``hil-ecu log convert`` writes and the analysis reads.

Columns (one row per period): ``time_s``, ``speed_kmh``, ``power_kw`` (required), ``engine_rpm``,
``torque_nm``, ``distance_km``, ``grade_deg``, ``fuel_lph`` (optional).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hil_ecu.errors import LogFormatError

REQUIRED = ("time_s", "speed_kmh", "power_kw")


def load_profile(path: str | Path) -> pd.DataFrame:
    """Read a profile CSV or Parquet file and check it; problems name the file and the column."""
    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"profile {p} does not exist")
    try:
        df = pd.read_parquet(p) if p.suffix.lower() in (".parquet", ".pq") else pd.read_csv(p)
    except (ValueError, OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise LogFormatError(f"{p}: not a readable profile ({str(exc).splitlines()[0]})") from exc
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise LogFormatError(f"{p}: profile lacks column(s) {', '.join(missing)} (convert the log with hil-ecu log convert)")
    for column in df.columns:
        if column in REQUIRED or column in ("engine_rpm", "torque_nm", "grade_deg", "distance_km", "fuel_lph"):
            df[column] = pd.to_numeric(df[column], errors="coerce")
    if len(df) < 2:
        raise LogFormatError(f"{p}: a profile needs at least two rows")
    bad = df[list(REQUIRED)].isna().any(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0]) + 2
        raise LogFormatError(f"{p}:{row}: missing or non-numeric value in {', '.join(REQUIRED)}")
    if not np.all(np.diff(df["time_s"].to_numpy()) > 0):
        raise LogFormatError(f"{p}: time_s is not strictly increasing")
    if "grade_deg" not in df.columns:
        df["grade_deg"] = np.nan
    df.attrs["name"] = p.stem
    return df


def row_durations_s(time_s: np.ndarray) -> np.ndarray:
    """How long each profile row stands for: the gap to the next row (the last row repeats the previous gap)."""
    t = np.asarray(time_s, dtype=float)
    return np.diff(t, append=t[-1] + (t[-1] - t[-2]))
