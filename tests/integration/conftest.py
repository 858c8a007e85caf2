"""Fixtures of the integration tests: a unique virtual channel per test, the CLI as a subprocess."""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    return f"it-{request.node.name[:40]}-{uuid.uuid4().hex[:8]}"


def hil_ecu(*argv: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    """``hil-ecu ARGV`` in a fresh process (the installed CLI's parsers and error handling)."""
    proc = subprocess.run([sys.executable, "-m", "hil_ecu.cli", *argv], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"hil-ecu {' '.join(argv)} failed:\n{proc.stderr}"
    return proc
