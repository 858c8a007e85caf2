"""``python -m hil_ecu.rig run|serve ...``: the rig's commands through the ``hil-ecu`` CLI (same errors, same exits)."""

from __future__ import annotations

import sys

from hil_ecu.cli import main

if __name__ == "__main__":
    sys.exit(main())
