"""Start-up time of the ``hil-ecu`` command against the interpreter itself, in the same run.

    python benchmarks/bench_cli.py [--repeat 15] [--guest | --guest-only] [--guest-repeat 9] [--guest-can]

Each command is started ``--repeat`` times as a fresh process (interleaved, so load hits every command alike);
medians, best and worst wall seconds are printed, each with its ratio to ``python -c pass`` (the peer: no
command can start faster than the interpreter) and to ``python -c "import can"`` (what a bus command pays for
python-can). Also the modules a command leaves imported: ``--help`` and ``roadload`` must not import python-can,
pandas or asammdf. Goal: ``hil-ecu --help`` within 0.2 s. The last line is ``help_s=`` (median of ``--help``).

``--guest`` first does the same inside ONE qemu guest booted by ``tools/vcan-vm`` (issue 12: the SocketCAN suite
runs there under TCG, where every start-up costs seconds). A small driver, started by the guest's python, starts
``python -c pass`` and ``python -m hil_ecu --help`` (``--guest-can``: also ``python -c 'import can'``) once each in
the fresh guest (``first``: what a lone command in a new guest pays beyond the interpreter that started the driver),
then ``--guest-repeat`` times each, interleaved. Its part ends with ``guest_help_s=`` (median of the repeats); the
host part follows, so ``help_s=`` stays last (``--guest-only`` skips the host part). Goal: ``--help`` in the guest
within 5 s. Where qemu or the guest kernel cannot be had (the tool's exit 3) the guest part says why and is skipped.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HEAVY = ("can", "pandas", "asammdf", "cantools", "numpy")
REPO = Path(__file__).resolve().parents[1]
VCAN_VM = REPO / "tools" / "vcan-vm"
VM_UNAVAILABLE = 3
GUEST_CASES = {
    "python -c pass": ["-c", "pass"],
    "hil-ecu --help": ["-m", "hil_ecu", "--help"],
}
GUEST_CAN = {"python -c 'import can'": ["-c", "import can"]}  # --guest-can: about 30 s a run in the guest
# Runs in the guest. Only os, sys and time (all loaded before any script runs), so the driver warms nothing that
# the commands it times would load; each command is posix_spawn'ed with its output to /dev/null.
GUEST_DRIVER = """
import os, sys, time
cases, repeat = {cases!r}, {repeat!r}
def timed(args):
    t0 = time.perf_counter()
    null = [(os.POSIX_SPAWN_OPEN, fd, os.devnull, os.O_WRONLY, 0) for fd in (1, 2)]
    pid = os.posix_spawn(sys.executable, [sys.executable, *args], os.environ, file_actions=null)
    status = os.waitpid(pid, 0)[1]
    return time.perf_counter() - t0, os.waitstatus_to_exitcode(status)
def report(kind, i, args):
    wall, rc = timed(args)
    print(f"@@bench_cli {{kind}} {{i}} {{wall:.4f}} {{rc}}", flush=True)
for i, args in enumerate(cases):
    report("first", i, args)
for _ in range(repeat):
    for i, args in enumerate(cases):
        report("sample", i, args)
print("@@bench_cli loadavg", *os.getloadavg(), flush=True)
"""


def _timed(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def _imported(cli_args: list[str]) -> list[str]:
    code = ("import sys\nfrom hil_ecu.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code, *cli_args], capture_output=True, text=True, check=False)
    return [m for m in proc.stderr.strip().splitlines()[-1].split(",") if m] if proc.stderr.strip() else []


def _loadavg() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _guest(repeat: int, with_can: bool, env: list[str]) -> int:
    """The guest part; its exit status (0 where it was skipped because the guest is unavailable)."""
    cases = {**GUEST_CASES, **(GUEST_CAN if with_can else {})}
    names = list(cases)
    code = GUEST_DRIVER.format(cases=list(cases.values()), repeat=repeat)
    env_args = [arg for item in env for arg in ("-e", item)]
    print(f"qemu guest start-up, tools/vcan-vm, one guest, {repeat} runs each after a first run, interleaved "
          f"(wall seconds in the guest; {time.strftime('%Y-%m-%d')}, host load average {_loadavg()})"
          + "".join(f"; -e {item}" for item in env))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, str(VCAN_VM), *env_args, "--", "python", "-c", code], cwd=REPO,
                              capture_output=True, text=True, stdin=subprocess.DEVNULL, check=False)
    except OSError as err:
        print(f"  guest part skipped: cannot run tools/vcan-vm: {err}")
        return 0
    total = time.perf_counter() - t0
    reason = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
    if proc.returncode == VM_UNAVAILABLE:
        print(f"  guest part skipped: qemu or the guest kernel is unavailable ({reason})")
        return 0
    first: dict[str, tuple[float, int]] = {}
    samples: dict[str, list[float]] = {name: [] for name in names}
    failed: set[str] = set()
    guest_load = "?"
    for line in proc.stdout.splitlines():
        fields = line.split()
        if fields[:2] == ["@@bench_cli", "loadavg"]:
            guest_load = " ".join(f"{float(v):.2f}" for v in fields[2:])
        elif len(fields) == 5 and fields[0] == "@@bench_cli":
            name, wall, rc = names[int(fields[2])], float(fields[3]), int(fields[4])
            if rc != 0:
                failed.add(f"{name} (exit {rc})")
            if fields[1] == "first":
                first[name] = (wall, rc)
            else:
                samples[name].append(wall)
    if proc.returncode != 0 or failed or any(len(v) != repeat for v in samples.values()):
        print(f"  guest part failed: tools/vcan-vm exit {proc.returncode}; {', '.join(sorted(failed)) or reason}")
        for line in proc.stdout.strip().splitlines()[-10:]:
            print(f"  | {line}")
        return 1
    base = statistics.median(samples["python -c pass"])
    first_base = first["python -c pass"][0]
    for name in names:
        values = samples[name]
        med = statistics.median(values)
        print(f"  {name:<36} median {med:.2f} s  best {min(values):.2f}  worst {max(values):.2f}  "
              f"{med / base:.1f}x python -c pass  first {first[name][0]:.2f} s ({first[name][0] / first_base:.1f}x)")
    print(f"  boot, runs and power-off: {total:.1f} s wall on the host; guest load average at the end {guest_load}; "
          f"host load average {_loadavg()}")
    help_s = statistics.median(samples["hil-ecu --help"])
    print(f"guest_ratio_vs_python={help_s / base:.2f}")
    print(f"guest_help_first_s={first['hil-ecu --help'][0]:.2f}")
    print(f"guest_help_best_s={min(samples['hil-ecu --help']):.2f}")
    print(f"guest_help_s={help_s:.2f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--guest", action="store_true",
                        help="first time the start-up inside one qemu guest (tools/vcan-vm), then the host as usual")
    parser.add_argument("--guest-only", action="store_true", help="the guest part alone")
    parser.add_argument("--guest-repeat", type=int, default=9, metavar="N", help="runs of each command in the guest")
    parser.add_argument("--guest-can", action="store_true", help="in the guest also python -c 'import can'")
    parser.add_argument("--guest-env", action="append", default=[], metavar="NAME[=VALUE]",
                        help="one more environment variable for the guest (tools/vcan-vm -e), to compare settings")
    args = parser.parse_args(argv)
    status = 0
    if args.guest or args.guest_only:
        status = _guest(args.guest_repeat, args.guest_can, args.guest_env)
        if args.guest_only:
            return status
    py = sys.executable
    cases = {
        "python -c pass": [py, "-c", "pass"],
        "python -c 'import can'": [py, "-c", "import can"],
        "hil-ecu --help": [py, "-m", "hil_ecu", "--help"],
        "hil-ecu run --help": [py, "-m", "hil_ecu", "run", "--help"],
        "hil-ecu roadload --speed-kmh 100": [py, "-m", "hil_ecu", "roadload", "--speed-kmh", "100"],
    }
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for cmd in cases.values():  # warm the file cache once
        _timed(cmd)
    for _ in range(args.repeat):
        for name, cmd in cases.items():
            samples[name].append(_timed(cmd))
    base = statistics.median(samples["python -c pass"])
    can_s = statistics.median(samples["python -c 'import can'"])
    print(f"start-up, {args.repeat} runs each, interleaved (wall seconds; this machine, {time.strftime('%Y-%m-%d')}, "
          f"load average {_loadavg()})")
    if sys.flags.dont_write_bytecode:
        print("  PYTHONDONTWRITEBYTECODE is set: every start compiles the project's modules, as a checkout without "
              "__pycache__ does")
    for name, values in samples.items():
        med = statistics.median(values)
        print(f"  {name:<36} median {med:.3f} s  best {min(values):.3f}  worst {max(values):.3f}  "
              f"{med / base:.1f}x python -c pass  {med / can_s:.2f}x import can")
    for label, cli_args in (("--help", ["--help"]), ("roadload", ["roadload", "--speed-kmh", "100"]),
                            ("run --no-log --duration-s 1", ["run", "--no-log", "--duration-s", "1",
                                                             "--channel", "bench-cli"])):
        print(f"  modules left by hil-ecu {label}: {', '.join(_imported(cli_args)) or 'none of ' + ', '.join(HEAVY)}")
    help_s = statistics.median(samples["hil-ecu --help"])
    print(f"ratio_vs_python={help_s / base:.2f}")
    print(f"help_s={help_s:.3f}")
    return status


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
