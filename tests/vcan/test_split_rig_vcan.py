"""The rig split over two processes on vcan0 gives the one-process result on the virtual bus.

tests/rig/test_split_rig.py does this over udp_multicast in a network namespace; here the frames cross
between processes through the kernel's SocketCAN, with the same tolerances. Under qemu's TCG a process
often stalls for tens of milliseconds, past the 30 ms timeout of the 10 ms messages, and every timeout
puts the EMS in its safe state (ICE on at 20 kW), which moves the fuel figure by more than 1 %. So the
split rig runs at a quarter of real time (`--time-scale 0.25`: the same simulated run, with 120 ms of
wall time before a 10 ms message times out). The one-process reference runs in this process while the
two `serve` processes import, so that the split run has the guest's CPUs to itself.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import pytest

from hil_ecu.rig.setup import RigOptions, build_rig, run_built

from .conftest import Background, Proc

pytestmark = pytest.mark.vcan

CHANNEL = "vcan0"
DURATION_S = 25.0
TIME_SCALE = 0.25
LEAD_S = 40.0  # two Python starts and the reference share the guest's CPUs: ready after ~22 s
IDLE_TICKS_PER_S = 5  # CPU clock ticks per second below which a process is waiting for t=0


def reference(out: dict[str, Any]) -> None:
    built = build_rig(RigOptions(channel=f"vcan-ref-{uuid.uuid4().hex[:8]}", duration_s=DURATION_S))
    with built.rig:
        out["record"] = run_built(built)


def cpu_ticks(proc: Proc) -> int:
    fields = Path(f"/proc/{proc.popen.pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def wait_until_waiting(procs: list[Proc], start_at: float) -> dict[str, float]:
    """Seconds each process had to spare: it is set up and sleeping until t=0 once it stops using CPU."""
    margin: dict[str, float] = {}
    last = {p.name: cpu_ticks(p) for p in procs}
    while len(margin) < len(procs) and time.time() < start_at:
        time.sleep(1.0)
        for proc in procs:
            assert proc.alive(), f"{proc.name} exited {proc.popen.returncode} before t=0:\n{proc.stderr[-3000:]}"
            ticks = cpu_ticks(proc)
            if proc.name not in margin and ticks - last[proc.name] < IDLE_TICKS_PER_S:
                margin[proc.name] = start_at - time.time()
            last[proc.name] = ticks
    return margin


def test_split_rig_over_vcan0_matches_one_process(background: Background) -> None:
    start_at = time.time() + LEAD_S
    common = ["--interface", "socketcan", "--channel", CHANNEL, "--duration-s", str(DURATION_S),
              "--start-at", f"{start_at:.3f}", "--time-scale", str(TIME_SCALE), "--no-diag", "--json"]
    front = background.hil_ecu("front", "serve", "--nodes", "vehicle,ems", *common)
    back = background.hil_ecu("back", "serve", "--nodes", "tem,eg,ecm,bms", *common)
    ref: dict[str, Any] = {}
    worker = threading.Thread(target=reference, args=(ref,), name="vcan-split-reference", daemon=True)
    worker.start()
    margin = wait_until_waiting([front, back], start_at)
    assert set(margin) == {"front", "back"}, f"not ready at t=0 (seconds to spare: {margin}): raise LEAD_S"
    worker.join(timeout=DURATION_S / TIME_SCALE + 300)
    assert "record" in ref, "the one-process reference run did not finish"
    for proc in (front, back):
        proc.wait(max(start_at - time.time(), 0) + DURATION_S / TIME_SCALE + 180)
    front_rec, back_rec = json.loads(front.check()), json.loads(back.check())

    assert front_rec["nodes"] == ["VEH", "EMS"] and back_rec["nodes"] == ["TEM", "EG", "ECM", "BMS"]
    assert front_rec["e2e_errors"] == 0 and back_rec["e2e_errors"] == 0
    # frames crossed between the processes: each saw the other's messages
    assert front_rec["frames_by_id"].get("0x150", 0) > 0 and back_rec["frames_by_id"].get("0x160", 0) > 0

    # what to look at when a comparison fails: a timeout means a stall past 3 cycle times (safe state)
    context = {"timeouts": (front_rec["timeouts"], back_rec["timeouts"]), "spare_s": margin,
               "loop": (front_rec["loop"], back_rec["loop"])}
    one = ref["record"]["series_hybrid"]
    split = {**front_rec["series_hybrid"], **back_rec["series_hybrid"]}
    assert split["distance_km"] == pytest.approx(one["distance_km"], rel=0.03), context
    assert split["fuel_l"] == pytest.approx(one["fuel_l"], rel=0.01), context
    used_one = one["soc_start"] - one["soc_end"]
    used_split = back_rec["series_hybrid"]["soc_start"] - back_rec["series_hybrid"]["soc_end"]
    assert used_split == pytest.approx(used_one, rel=0.05), context
