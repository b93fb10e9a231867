"""The ``simt`` command: ``simt <command> --help`` for each.

Commands that need no server (``process``, ``synth``, ``evaluate``, ``calibrate``, ``locate``…)
are the embedded default; ``serve``, ``worker``, ``db``, ``submit`` and ``demo`` run the platform.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

#: one module per command group, each with ``register(subparsers)``
COMMAND_MODULES = ("process", "synth", "evaluate", "calibrate", "platform")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="simt",
        description="SIMT — vehicle trajectories and safety analytics from traffic video (scanline method).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"simt.commands.{name}")
        except ModuleNotFoundError as exc:  # an optional command group not installed
            if exc.name != f"simt.commands.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        code = args.handler(args)
    except KeyboardInterrupt:
        print("simt: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    raise SystemExit(main())
