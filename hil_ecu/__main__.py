"""``python -m hil_ecu``: the same as the ``hil-ecu`` command."""

from __future__ import annotations

import sys

from hil_ecu.cli import main

if __name__ == "__main__":
    sys.exit(main())
