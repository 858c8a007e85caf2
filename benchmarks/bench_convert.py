"""Candump/MF4 -> 1 Hz drive profile: hil_ecu against python-can + cantools and asammdf, side by side.

Generates one multi-message log (default: 6 DBC messages x 100 Hz x 1 h = 2.16 M frames) as candump
text and the same frames as MF4, then runs each contender in its own subprocess and reports frames/s
and peak resident memory (``ru_maxrss`` of that subprocess). python-can + cantools is run on a subset
and extrapolated (labelled). asammdf runs ``MDF.extract_bus_logging`` on the MF4, once with the full
DBC and once with a DBC of only the messages the profile needs. Ours runs ``--repeat`` times, each in a
fresh subprocess as the CLI would, and the median is reported (the spread of the runs is printed too);
its peak RSS is the largest of the process and the workers it forks. The last line is
``speedup_vs_asammdf=<x>`` against the lean asammdf run.

    python benchmarks/bench_convert.py [--seconds 3600] [--messages 6] [--rate-hz 100] [--repeat 5] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DBC = ROOT / "dbc" / "series_hybrid.dbc"
T0 = 1_700_000_000
HEX = np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8)


def _bench_messages(db, count: int) -> list:
    """The profile's messages first (engine, vehicle), then others of the DBC, all plain 8-byte messages."""
    from hil_ecu.logs.mapping import resolve_can

    needed = {s.message.name for s in resolve_can(db, {}, DBC.name).values()}
    first = [m for m in db.messages if m.name in needed]
    rest = [m for m in db.messages if m.name not in needed and not m.is_multiplexed() and m.length == 8]
    return (first + rest)[:count]


def candump_lines(ids: np.ndarray, ticks_us: np.ndarray, payload: np.ndarray) -> bytes:
    """Fixed-width ``(ssssssssss.uuuuuu) vcan0 III#DDDDDDDDDDDDDDDD`` lines, built as a byte matrix."""
    n = ids.size
    rows = np.empty((n, 47), dtype=np.uint8)
    rows[:, 0] = ord("(")
    sec, usec = np.divmod(ticks_us, 1_000_000)
    for k in range(10):
        rows[:, 10 - k] = 48 + (sec // 10**k) % 10
    rows[:, 11] = ord(".")
    for k in range(6):
        rows[:, 17 - k] = 48 + (usec // 10**k) % 10
    rows[:, 18:26] = np.frombuffer(b") vcan0 ", dtype=np.uint8)
    for k in range(3):
        rows[:, 28 - k] = HEX[(ids >> (4 * k)) & 0xF]
    rows[:, 29] = ord("#")
    rows[:, 30:46:2] = HEX[payload >> 4]
    rows[:, 31:47:2] = HEX[payload & 0xF]
    rows[:, 46] = ord("\n")
    return rows.tobytes()


def generate(work: Path, seconds: int, n_messages: int, rate_hz: int, chunk_s: int = 60) -> dict:
    import can
    import cantools

    db = cantools.database.load_file(str(DBC))
    messages = _bench_messages(db, n_messages)
    ids = np.array([m.frame_id for m in messages], dtype=np.int64)
    rng = np.random.default_rng(7)
    log_path, mf4_path = work / "bench.log", work / "bench.mf4"
    mf4 = can.MF4Writer(str(mf4_path), compression_level=0)
    step_us = 1_000_000 // rate_hz
    with open(log_path, "wb") as log:
        for start in range(0, seconds, chunk_s):
            ticks = np.arange(start * rate_hz, min(seconds, start + chunk_s) * rate_hz, dtype=np.int64)
            t_us = (T0 * 1_000_000 + ticks[:, None] * step_us + 100 * np.arange(ids.size)[None, :]).reshape(-1)
            frame_ids = np.tile(ids, ticks.size)
            payload = rng.integers(0, 256, size=(t_us.size, 8), dtype=np.uint8)
            log.write(candump_lines(frame_ids, t_us, payload))
            _mf4_extend(mf4, t_us / 1e6, frame_ids, payload)
    mf4.stop()
    return {"log": str(log_path), "mf4": str(mf4_path), "frames": seconds * rate_hz * ids.size,
            "messages": [m.name for m in messages], "log_mb": log_path.stat().st_size / 1e6}


def _mf4_extend(writer, timestamps_s: np.ndarray, ids: np.ndarray, payload: np.ndarray) -> None:
    """What ``MF4Writer.on_message_received`` appends per frame, appended for a whole array at once."""
    from can.io.mf4 import STD_DTYPE

    records = np.zeros(ids.size, dtype=STD_DTYPE)
    records["CAN_DataFrame.ID"] = ids
    records["CAN_DataFrame.DLC"] = 8
    records["CAN_DataFrame.DataLength"] = 8
    records["CAN_DataFrame.DataBytes"][:, :8] = payload
    writer._mdf.extend(0, [(timestamps_s - writer._start_time, None), (records, None)])


def contender_ours(args: dict) -> dict:
    from hil_ecu.logs.convert import ConvertOptions, convert

    start = time.perf_counter()
    result = convert([args["log"]], ConvertOptions(dbc=DBC, rate_hz=1.0))
    elapsed = time.perf_counter() - start
    return {"frames_decoded": result.frames, "seconds": elapsed, "rows": len(result.profile)}


def contender_pycan(args: dict) -> dict:
    import itertools

    import can
    import cantools

    db = cantools.database.load_file(str(DBC))
    known = {m.frame_id for m in db.messages}
    subset = args["subset"]
    start = time.perf_counter()
    n = 0
    for msg in itertools.islice(can.LogReader(args["log"]), subset):
        if msg.arbitration_id in known:
            db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)
        n += 1
    return {"frames": n, "seconds": time.perf_counter() - start}


def contender_asammdf(args: dict) -> dict:
    from asammdf import MDF

    start = time.perf_counter()
    with MDF(args["mf4"]) as mdf:
        decoded = mdf.extract_bus_logging({"CAN": [(args["dbc"], 0)]})
        signals = sum(len(g.channels) for g in decoded.groups)
        decoded.close()
    return {"frames": args["frames"], "seconds": time.perf_counter() - start, "channels": signals}


def _child(name: str, args: dict) -> None:
    import resource

    out = {"ours": contender_ours, "pycan": contender_pycan, "asammdf": contender_asammdf}[name](args)
    peak_kb = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    out["peak_rss_mb"] = peak_kb / 1024
    print(json.dumps(out))


def run_repeated(name: str, args: dict, repeat: int) -> tuple[dict, list[float]]:
    """``repeat`` fresh runs; the run with the median time, and all times (a busy machine skews single runs)."""
    runs = sorted((run_child(name, args) for _ in range(max(1, repeat))), key=lambda r: r["seconds"])
    median = dict(runs[len(runs) // 2])
    median["seconds"] = statistics.median(r["seconds"] for r in runs)
    median["peak_rss_mb"] = max(r["peak_rss_mb"] for r in runs)
    return median, [r["seconds"] for r in runs]


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def run_child(name: str, args: dict) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", name, json.dumps(args)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{name} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def reduced_dbc(work: Path, names: list[str]) -> Path:
    import cantools

    db = cantools.database.load_file(str(DBC))
    db.messages[:] = [m for m in db.messages if m.name in names]
    path = work / "needed.dbc"
    cantools.database.dump_file(db, str(path))
    return path


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _child(sys.argv[2], json.loads(sys.argv[3]))
        return
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=int, default=3600)
    p.add_argument("--messages", type=int, default=6)
    p.add_argument("--rate-hz", type=int, default=100)
    p.add_argument("--pycan-frames", type=int, default=200_000, help="subset for python-can + cantools")
    p.add_argument("--repeat", type=int, default=5, help="runs of ours; the median is reported")
    p.add_argument("--keep", type=Path, default=None, help="directory to keep the generated logs in")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = a.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        gen = generate(work, a.seconds, a.messages, a.rate_hz)
        print(f"generated {gen['frames']:,} frames ({a.messages} messages x {a.rate_hz} Hz x {a.seconds} s), "
              f"candump {gen['log_mb']:.0f} MB, in {time.perf_counter() - t:.1f} s")
        print(f"machine: {cores()} usable cores ({os.cpu_count()} online)")
        import cantools

        from hil_ecu.logs.mapping import resolve_can

        needed = sorted({s.message.name for s in resolve_can(cantools.database.load_file(str(DBC)), {}, DBC.name)
                         .values()})
        base = {"log": gen["log"], "mf4": gen["mf4"], "frames": gen["frames"]}
        ours, times = run_repeated("ours", base, a.repeat)
        pycan = run_child("pycan", {**base, "subset": min(a.pycan_frames, gen["frames"])})
        full = run_child("asammdf", {**base, "dbc": str(DBC)})
        lean = run_child("asammdf", {**base, "dbc": str(reduced_dbc(work, needed))})
    spread = ", ".join(f"{t:.3f}" for t in times)
    rows = [
        ("hil_ecu (candump text -> 1 Hz profile)", ours, gen["frames"] / ours["seconds"],
         f"median of {len(times)} runs: {spread} s"),
        ("python-can LogReader + cantools decode", pycan, pycan["frames"] / pycan["seconds"],
         f"subset of {pycan['frames']:,} frames, extrapolated: {gen['frames'] / (pycan['frames'] / pycan['seconds']):.0f} s"),
        ("asammdf extract_bus_logging, full DBC", full, gen["frames"] / full["seconds"], f"{full['channels']} channels"),
        (f"asammdf extract_bus_logging, {len(needed)} needed messages", lean, gen["frames"] / lean["seconds"],
         f"{lean['channels']} channels"),
    ]
    print(f"{'contender':55s} {'seconds':>9s} {'frames/s':>14s} {'peak RSS MB':>12s}  note")
    for name, r, fps, note in rows:
        seconds = gen["frames"] / fps
        print(f"{name:55s} {seconds:9.2f} {fps:14,.0f} {r['peak_rss_mb']:12.0f}  {note}")
    print(f"ours: {ours['rows']} profile rows; decoded messages: {', '.join(needed)}; {cores()} cores")
    print(f"ours_frames_per_s_median={gen['frames'] / ours['seconds']:.0f}")
    print(f"speedup_vs_asammdf_full_dbc={full['seconds'] / ours['seconds']:.2f}")
    print(f"speedup_vs_asammdf={lean['seconds'] / ours['seconds']:.2f}")


if __name__ == "__main__":
    main()
