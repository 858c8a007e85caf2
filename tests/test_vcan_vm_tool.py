"""Host-side checks of tools/vcan-vm: its command line contract and one real guest boot."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "vcan-vm"
EXIT_USAGE, EXIT_UNAVAILABLE = 2, 3


def run_tool(*args: str, timeout: float = 60, cwd: Path | None = None,
             env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TOOL), *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, env=env, stdin=subprocess.DEVNULL)


def test_help_describes_usage_and_exit_codes() -> None:
    proc = run_tool("--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: vcan-vm")
    assert "qemu/kernel unavailable" in proc.stdout


@pytest.mark.parametrize("args", [["--no-such-option"], [], ["--timeout", "soon", "--", "true"]])
def test_usage_errors_are_one_line_without_traceback(args: list[str]) -> None:
    proc = run_tool(*args)
    assert proc.returncode == EXIT_USAGE
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vcan-vm: error:"), proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""


@pytest.mark.slow
@pytest.mark.skipif(platform.system() != "Linux" or platform.machine() != "x86_64",
                    reason="the qemu guest is built from Debian's amd64 kernel")
def test_guest_has_vcan0_and_returns_the_command_exit_code(tmp_path: Path) -> None:
    env = dict(os.environ, HIL_ECU_PROBE="passed-through")
    script = ('ip link show vcan0 && echo "cwd=$(pwd) probe=$HIL_ECU_PROBE"'
              ' && echo scratch > written-in-guest && exit 7')
    # Generous: the first call may install qemu and fetch the kernel.
    proc = run_tool("--timeout", "600", "--", "sh", "-c", script, timeout=900, cwd=tmp_path, env=env)
    if proc.returncode == EXIT_UNAVAILABLE:
        pytest.skip(proc.stderr.strip().splitlines()[-1])
    assert proc.returncode == 7, proc.stdout + proc.stderr
    assert "vcan0: <NOARP,UP,LOWER_UP>" in proc.stdout
    assert f"cwd={tmp_path} probe=passed-through" in proc.stdout
    assert "Linux version" not in proc.stdout, "kernel boot messages leaked into the output"
    assert not (tmp_path / "written-in-guest").exists(), "guest writes must stay in its overlay"


@pytest.mark.slow
@pytest.mark.skipif(platform.system() != "Linux" or platform.machine() != "x86_64",
                    reason="the qemu guest is built from Debian's amd64 kernel")
def test_guest_imports_the_project_from_host_compiled_bytecode(tmp_path: Path) -> None:
    """The tool compiles the project's packages on the host and lays the bytecode over the guest's root, so a guest
    command compiles none of them itself, whether or not the host tree has a __pycache__ (python -v names each pyc
    it writes "created")."""
    repo = TOOL.parents[1]
    proc = run_tool("--timeout", "600", "--", "python", "-v", "-c", "import hil_ecu.cli, hil_ecu.errors",
                    timeout=900, cwd=repo)
    if proc.returncode == EXIT_UNAVAILABLE:
        pytest.skip(proc.stderr.strip().splitlines()[-1])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    loaded = [line for line in proc.stdout.splitlines() if line.startswith("# code object from")
              and f"{repo}/hil_ecu/" in line]
    assert len(loaded) >= 3 and all(".pyc" in line for line in loaded), loaded
    created = [line for line in proc.stdout.splitlines() if line.startswith("# created") and "/hil_ecu/" in line]
    assert not created, created
