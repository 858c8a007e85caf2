"""Candump/MF4 -> 1 Hz drive profile: hil_ecu against python-can + cantools and asammdf, side by side.

Two recordings, each written as candump text and the same frames as MF4:

* **uniform**: 6 DBC messages x 100 Hz x 1 h = 2.16 M frames, every line 11-bit and 8 bytes (the best case
  for a text parser: one line length);
* **mixed**: what a vehicle bus records (10 min, ~3.5 M frames): the profile's 4 messages among 196 other
  IDs, 30 % of them 29-bit, DLC 0-8, 10 % CAN FD with 12-64 bytes, 1-100 Hz each (the worst case: dozens of
  line lengths and layouts, and 96 % of the lines belong to messages the profile does not need).

Each contender runs in its own subprocess; frames/s count every frame of the log, peak memory is
``ru_maxrss`` of that subprocess (ours: the largest of the process and the workers it forks). Ours runs
``--repeat`` times per log in fresh subprocesses as the CLI would; best, median and worst are printed.
python-can + cantools runs on a subset and is extrapolated (labelled). asammdf runs
``MDF.extract_bus_logging`` on the MF4, with the full DBC and with a DBC of only the messages the profile
needs. The last line is ``speedup_vs_asammdf=<x>``: the uniform log against the lean asammdf run.

    python benchmarks/bench_convert.py [--seconds 3600] [--mixed-seconds 600] [--repeat 5] [--keep DIR]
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


def _stamp_columns(rows: np.ndarray, ticks_us: np.ndarray) -> None:
    """``(ssssssssss.uuuuuu`` in the first 18 columns of a line matrix."""
    rows[:, 0] = ord("(")
    sec, usec = np.divmod(ticks_us, 1_000_000)
    for k in range(10):
        rows[:, 10 - k] = 48 + (sec // 10**k) % 10
    rows[:, 11] = ord(".")
    for k in range(6):
        rows[:, 17 - k] = 48 + (usec // 10**k) % 10


def candump_lines(ids: np.ndarray, ticks_us: np.ndarray, payload: np.ndarray) -> bytes:
    """Fixed-width ``(ssssssssss.uuuuuu) vcan0 III#DDDDDDDDDDDDDDDD`` lines, built as a byte matrix."""
    n = ids.size
    rows = np.empty((n, 47), dtype=np.uint8)
    _stamp_columns(rows, ticks_us)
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


def _mf4_extend(writer, timestamps_s: np.ndarray, ids: np.ndarray, payload: np.ndarray,
                lengths: np.ndarray | None = None, extended: np.ndarray | None = None,
                fd: np.ndarray | None = None) -> None:
    """What ``MF4Writer.on_message_received`` appends per frame, appended for a whole array at once."""
    from can.io.mf4 import STD_DTYPE
    from can.util import len2dlc

    records = np.zeros(ids.size, dtype=STD_DTYPE)
    records["CAN_DataFrame.ID"] = ids
    lengths = np.full(ids.size, payload.shape[1]) if lengths is None else lengths
    records["CAN_DataFrame.DLC"] = np.array([len2dlc(n) for n in range(65)])[lengths] if fd is not None else lengths
    records["CAN_DataFrame.DataLength"] = lengths
    records["CAN_DataFrame.DataBytes"][:, : payload.shape[1]] = payload
    if extended is not None:
        records["CAN_DataFrame.IDE"] = extended
    if fd is not None:
        records["CAN_DataFrame.EDL"] = fd
    writer._mdf.extend(0, [(timestamps_s - writer._start_time, None), (records, None)])


def _mixed_ids(db, rng: np.random.Generator, others: int = 196) -> list[tuple[int, int, float, bool, bool]]:
    """(id, bytes, rate Hz, extended, FD) per message: the profile's four at their DBC-like rates, then others."""
    from hil_ecu.logs.mapping import resolve_can

    needed = sorted({s.message.frame_id for s in resolve_can(db, {}, DBC.name).values()})
    rates = {0x140: 100.0, 0x160: 100.0}
    table = [(i, 8, rates.get(i, 10.0), False, False) for i in needed]
    used = {m.frame_id for m in db.messages}
    while len(table) < len(needed) + others:
        extended = bool(rng.random() < 0.3)
        ident = int(rng.integers(0x800 if extended else 0, 0x1FFFFFFF if extended else 0x7FF))
        if ident in used:
            continue
        used.add(ident)
        fd = bool(rng.random() < 0.1)
        size = int(rng.choice([12, 16, 20, 24, 32, 48, 64])) if fd else int(rng.integers(0, 9))
        table.append((ident, size, float(rng.choice([1, 2, 5, 10, 20, 50, 100])), extended, fd))
    return table


def mixed_lines(ticks_us: np.ndarray, ids: np.ndarray, lengths: np.ndarray, extended: np.ndarray, fd: np.ndarray,
                payload: np.ndarray) -> bytes:
    """``(ssssssssss.uuuuuu) can0 ID#DATA`` / ``ID##<flags>DATA`` lines of varying length, as a masked byte matrix."""
    n = ids.size
    width = 25 + 8 + 3 + 2 * 64 + 1
    rows = np.zeros((n, width), dtype=np.uint8)
    _stamp_columns(rows, ticks_us)
    rows[:, 18:25] = np.frombuffer(b") can0 ", dtype=np.uint8)
    id_len = np.where(extended, 8, 3)
    r = np.arange(n)
    for k in range(8):
        digit = k < id_len
        rows[r[digit], (25 + id_len - 1 - k)[digit]] = HEX[(ids[digit] >> (4 * k)) & 0xF]
    hash_at = 25 + id_len
    rows[r, hash_at] = ord("#")
    rows[r[fd], hash_at[fd] + 1] = ord("#")
    rows[r[fd], hash_at[fd] + 2] = ord("1")  # bit-rate switch
    data0 = hash_at + 1 + 2 * fd
    for k in range(payload.shape[1]):
        has = k < lengths
        rows[r[has], data0[has] + 2 * k] = HEX[payload[has, k] >> 4]
        rows[r[has], data0[has] + 2 * k + 1] = HEX[payload[has, k] & 0xF]
    end = data0 + 2 * lengths
    rows[r, end] = ord("\n")
    return rows[np.arange(width)[None, :] <= end[:, None]].tobytes()


def generate_mixed(work: Path, seconds: int, chunk_s: int = 30) -> dict:
    import can
    import cantools

    db = cantools.database.load_file(str(DBC))
    rng = np.random.default_rng(11)
    table = _mixed_ids(db, rng)
    log_path, mf4_path = work / "mixed.log", work / "mixed.mf4"
    mf4 = can.MF4Writer(str(mf4_path), compression_level=0)
    frames = 0
    phase = rng.random(len(table))
    with open(log_path, "wb") as log:
        for start in range(0, seconds, chunk_s):
            stop = min(seconds, start + chunk_s)
            parts = []
            for k, hz in enumerate(e[2] for e in table):
                t = np.arange(np.ceil((start - phase[k] / hz) * hz), np.ceil((stop - phase[k] / hz) * hz)) / hz
                t = t + phase[k] / hz
                t = t[(t >= start) & (t < stop)]
                jitter = rng.integers(0, 150, t.size)
                parts.append((np.round(t * 1e6).astype(np.int64) + jitter, np.full(t.size, k)))
            t_us = np.concatenate([p[0] for p in parts]) + T0 * 1_000_000
            which = np.concatenate([p[1] for p in parts])
            order = np.argsort(t_us, kind="stable")
            t_us, which = t_us[order], which[order]
            ids = np.array([e[0] for e in table], dtype=np.int64)[which]
            lengths = np.array([e[1] for e in table], dtype=np.int64)[which]
            extended = np.array([e[3] for e in table], dtype=bool)[which]
            fd = np.array([e[4] for e in table], dtype=bool)[which]
            payload = rng.integers(0, 256, size=(which.size, 64), dtype=np.uint8)
            payload[np.arange(64)[None, :] >= lengths[:, None]] = 0
            log.write(mixed_lines(t_us, ids, lengths, extended, fd, payload))
            _mf4_extend(mf4, t_us / 1e6, ids, payload, lengths, extended, fd)
            frames += which.size
    mf4.stop()
    return {"log": str(log_path), "mf4": str(mf4_path), "frames": frames, "ids": len(table),
            "log_mb": log_path.stat().st_size / 1e6}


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


def _peak_rss_kb() -> int:
    """This process's own high-water mark (``VmHWM``: ``ru_maxrss`` would carry over the launcher's through
    exec) and the largest of the workers it forked."""
    import resource

    own = 0
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                own = int(line.split()[1])
    return max(own, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)


def _child(name: str, args: dict) -> None:
    out = {"ours": contender_ours, "pycan": contender_pycan, "asammdf": contender_asammdf}[name](args)
    out["peak_rss_mb"] = _peak_rss_kb() / 1024
    print(json.dumps(out))


def run_repeated(name: str, args: dict, repeat: int) -> tuple[dict, list[float]]:
    """``repeat`` fresh runs; the run with the median time, and all times sorted (a busy machine skews single runs)."""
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
    p.add_argument("--seconds", type=int, default=3600, help="length of the uniform log")
    p.add_argument("--messages", type=int, default=6)
    p.add_argument("--rate-hz", type=int, default=100)
    p.add_argument("--mixed-seconds", type=int, default=600, help="length of the mixed log")
    p.add_argument("--pycan-frames", type=int, default=200_000, help="subset for python-can + cantools")
    p.add_argument("--repeat", type=int, default=5, help="runs of ours per log; best, median and worst are printed")
    p.add_argument("--keep", type=Path, default=None, help="directory to keep the generated logs in")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = a.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        gen = generate(work, a.seconds, a.messages, a.rate_hz)
        print(f"uniform: {gen['frames']:,} frames ({a.messages} messages x {a.rate_hz} Hz x {a.seconds} s), "
              f"candump {gen['log_mb']:.0f} MB, in {time.perf_counter() - t:.1f} s")
        t = time.perf_counter()
        mix = generate_mixed(work, a.mixed_seconds)
        print(f"mixed: {mix['frames']:,} frames ({mix['ids']} IDs, 11/29-bit, DLC 0-8, CAN FD to 64 bytes, "
              f"{a.mixed_seconds} s), candump {mix['log_mb']:.0f} MB, in {time.perf_counter() - t:.1f} s")
        print(f"machine: {cores()} usable cores ({os.cpu_count()} online), load average "
              f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}"
              + ("; PYTHONDONTWRITEBYTECODE set: each run compiles the modules it imports late, as a checkout "
                 "without __pycache__ does" if sys.flags.dont_write_bytecode else ""))
        import cantools

        from hil_ecu.logs.mapping import resolve_can

        needed = sorted({s.message.name for s in resolve_can(cantools.database.load_file(str(DBC)), {}, DBC.name)
                         .values()})
        lean_dbc = str(reduced_dbc(work, needed))
        base = {"log": gen["log"], "mf4": gen["mf4"], "frames": gen["frames"]}
        mixed = {"log": mix["log"], "mf4": mix["mf4"], "frames": mix["frames"]}
        ours, times = run_repeated("ours", base, a.repeat)
        ours_mixed, times_mixed = run_repeated("ours", mixed, a.repeat)
        pycan = run_child("pycan", {**base, "subset": min(a.pycan_frames, gen["frames"])})
        pycan_mixed = run_child("pycan", {**mixed, "subset": min(a.pycan_frames, mix["frames"])})
        full = run_child("asammdf", {**base, "dbc": str(DBC)})
        lean = run_child("asammdf", {**base, "dbc": lean_dbc})
        lean_mixed = run_child("asammdf", {**mixed, "dbc": lean_dbc})

    def spread(ts: list[float]) -> str:
        return f"best {ts[0]:.3f}, median {statistics.median(ts):.3f}, worst {ts[-1]:.3f} s of {len(ts)} runs"

    def extrapolated(r: dict, total: int) -> str:
        return f"subset of {r['frames']:,} frames, extrapolated: {total / (r['frames'] / r['seconds']):.0f} s"

    rows = [
        ("uniform: hil_ecu (candump text -> 1 Hz profile)", ours, gen["frames"] / ours["seconds"], spread(times)),
        ("uniform: python-can LogReader + cantools decode", pycan, pycan["frames"] / pycan["seconds"],
         extrapolated(pycan, gen["frames"])),
        ("uniform: asammdf extract_bus_logging, full DBC", full, gen["frames"] / full["seconds"],
         f"{full['channels']} channels"),
        (f"uniform: asammdf extract_bus_logging, {len(needed)} needed msgs", lean, gen["frames"] / lean["seconds"],
         f"{lean['channels']} channels"),
        ("mixed: hil_ecu (candump text -> 1 Hz profile)", ours_mixed, mix["frames"] / ours_mixed["seconds"],
         spread(times_mixed)),
        ("mixed: python-can LogReader + cantools decode", pycan_mixed, pycan_mixed["frames"] / pycan_mixed["seconds"],
         extrapolated(pycan_mixed, mix["frames"])),
        (f"mixed: asammdf extract_bus_logging, {len(needed)} needed msgs", lean_mixed,
         mix["frames"] / lean_mixed["seconds"], f"{lean_mixed['channels']} channels"),
    ]
    print(f"{'contender':58s} {'seconds':>9s} {'frames/s':>14s} {'peak RSS MB':>12s}  note")
    for name, r, fps, note in rows:
        total = mix["frames"] if name.startswith("mixed") else gen["frames"]
        print(f"{name:58s} {total / fps:9.2f} {fps:14,.0f} {r['peak_rss_mb']:12.0f}  {note}")
    print(f"ours: {ours['rows']} and {ours_mixed['rows']} profile rows; decoded messages: {', '.join(needed)}; "
          f"{cores()} cores")
    print(f"ours_frames_per_s_best={gen['frames'] / times[0]:.0f}")
    print(f"ours_frames_per_s_worst={gen['frames'] / times[-1]:.0f}")
    print(f"ours_mixed_frames_per_s_best={mix['frames'] / times_mixed[0]:.0f}")
    print(f"ours_mixed_frames_per_s_worst={mix['frames'] / times_mixed[-1]:.0f}")
    print(f"ours_mixed_frames_per_s={mix['frames'] / ours_mixed['seconds']:.0f}")
    print(f"ours_frames_per_s_median={gen['frames'] / ours['seconds']:.0f}")
    print(f"speedup_vs_asammdf_mixed={lean_mixed['seconds'] / ours_mixed['seconds']:.2f}")
    print(f"speedup_vs_asammdf_full_dbc={full['seconds'] / ours['seconds']:.2f}")
    print(f"speedup_vs_asammdf={lean['seconds'] / ours['seconds']:.2f}")


if __name__ == "__main__":
    main()
