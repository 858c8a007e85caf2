"""``python -m hil_ecu.rig run|serve ...``: the rig's two commands with the CLI's one-line error handling,
usable before (and independently of) their entries in ``hil_ecu.cli.COMMANDS``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from hil_ecu.errors import HilEcuError


def main(argv: Sequence[str] | None = None) -> int:
    from hil_ecu.commands import run, serve

    parser = argparse.ArgumentParser(prog="python -m hil_ecu.rig")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    run.add_parser(sub)
    serve.add_parser(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HilEcuError as exc:
        print(f"hil-ecu: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
