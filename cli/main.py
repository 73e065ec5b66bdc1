"""The `lazyrig` command: parses arguments and wires library calls; no method logic here."""
from __future__ import annotations

import argparse
import importlib
import sys

from lazyrig import __version__
from lazyrig.errors import LazyrigError

# Each module defines `register(subparsers)`, adding its sub-commands with `func` set.
COMMAND_MODULES = (
    "lazyrig.cli.cmd_sample",
    "lazyrig.cli.cmd_motion",
    "lazyrig.cli.cmd_mesh",
    "lazyrig.cli.cmd_rig",
    "lazyrig.cli.cmd_meshlab",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lazyrig", description=__doc__)
    parser.add_argument("--version", action="version", version=f"lazyrig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue  # command module not present in this build
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except LazyrigError as exc:
        print(f"lazyrig: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("lazyrig: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
