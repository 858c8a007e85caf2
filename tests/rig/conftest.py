"""Fixtures of the rig tests: a unique virtual channel per test and a CLI runner."""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "dbc" / "series_hybrid.dbc"


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    return f"rig-{request.node.name[:40]}-{uuid.uuid4().hex[:8]}"


def rig_cli(*argv: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    """``hil-ecu run|serve`` through ``python -m hil_ecu.rig`` (same parsers and error handling)."""
    return subprocess.run([sys.executable, "-m", "hil_ecu.rig", *argv], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)
