"""The ``hil-ecu`` command: one module per subcommand under ``hil_ecu.commands``.

Each command module exposes ``add_parser(subparsers)`` and ``run(args) -> int``; this file only
dispatches and turns ``HilEcuError`` into a one-line message with a non-zero exit.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from hil_ecu import __version__
from hil_ecu.errors import HilEcuError

COMMANDS: tuple[str, ...] = ("roadload", "simulate", "size", "report", "elm327", "log", "run", "serve")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil-ecu", description="Series-hybrid powertrain HIL ECU emulator")
    parser.add_argument("--version", action="version", version=f"hil-ecu {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"hil_ecu.commands.{name}").add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HilEcuError as exc:
        print(f"hil-ecu: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hil-ecu: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
