"""``morpho``: the command line of Morphostudio.

Each stage contributes its subcommands from one module in :mod:`app.commands`; this
file only assembles them and turns :class:`~app._errors.CliError` into a one-line message
and an exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from app._errors import EXIT_USAGE, CliError

COMMAND_MODULES = (
    "app.commands.design",
    "app.commands.genome",
    "app.commands.kit",
    "app.commands.simulation",
    "app.commands.train",
    "app.commands.jobs",
    "app.commands.evolve",
    "app.commands.studio",
)
"""Modules that each define ``register(subparsers)``; their order is the help order."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse exits 2 with usage; keep it one line
        self.exit(EXIT_USAGE, f"morpho: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="morpho", description="Evolve freeform robot manipulators from scratch.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        print(f"morpho: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("morpho: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
