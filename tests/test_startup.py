"""Start-up: ``--help`` and commands without a bus import no python-can, pandas or asammdf; bus commands import
python-can without its MF4 plug-in's asammdf and pandas, and still write MF4 logs when asked."""

from __future__ import annotations

import json
import subprocess
import sys
import uuid

import pytest

HEAVY = ("can", "pandas", "asammdf")
PROBE = """
import json, sys
from hil_ecu.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print(json.dumps({"code": code, "modules": [m for m in ("can", "pandas", "asammdf", "polars") if m in sys.modules]}),
      file=sys.stderr)
"""


def _probe(*argv: str, cwd=None) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=300, cwd=cwd)
    return json.loads(proc.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["roadload", "--speed-kmh", "100"],
                                  ["log", "--help"], ["serve", "--help"]])
def test_commands_without_a_bus_import_no_python_can_pandas_or_asammdf(argv: list[str]) -> None:
    result = _probe(*argv)
    assert result["code"] in (0, None)
    assert not set(result["modules"]) & set(HEAVY), result["modules"]


def test_a_bus_command_imports_python_can_without_asammdf_or_pandas() -> None:
    result = _probe("run", "--no-log", "--duration-s", "1", "--channel", f"startup-{uuid.uuid4().hex[:8]}")
    assert result["code"] == 0
    assert "can" in result["modules"] and not {"pandas", "asammdf", "polars"} & set(result["modules"])


def test_an_mf4_log_still_works_from_the_command_line(tmp_path) -> None:
    pytest.importorskip("asammdf")
    log = tmp_path / "run.mf4"
    result = _probe("run", "--log", str(log), "--duration-s", "1", "--channel", f"startup-{uuid.uuid4().hex[:8]}")
    assert result["code"] == 0 and "asammdf" in result["modules"]
    import can

    assert sum(1 for _ in can.LogReader(str(log))) > 500


def test_help_imports_neither_typing_dataclasses_nor_pathlib() -> None:
    """In the qemu guest (``benchmarks/bench_cli.py --guest``) typing and dataclasses cost ``--help`` about 0.8 s of
    its 2.2 s, pathlib (with urllib.parse and ipaddress) 0.37 s: annotations name typing's types only for the type
    checker, the dataclasses and paths load with the command that runs. (Modules the interpreter's start-up already
    brought, as setuptools' editable finder does pathlib, are not counted.)"""
    code = ("import sys\nbefore = set(sys.modules)\nfrom hil_ecu.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted({'typing', 'dataclasses', 'pathlib'} & (set(sys.modules) - before)), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr[-2000:]
