"""User-facing diagnostic errors (one line each in the CLI)."""

from __future__ import annotations

from hil_ecu.errors import HilEcuError


class DiagError(HilEcuError):
    """A diagnostic request failed: no answer, a negative answer or an unusable one."""


class NoResponseError(DiagError):
    """The ECU did not answer within the timeout."""
