"""The ``getup-bench`` command line. Each command group lives in its own module with ``register``."""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules under getup_bench.cli, each defining register(subparsers) that adds its commands and
# sets ``func`` (called with the parsed args; returns an exit code).
COMMAND_MODULES: tuple[str, ...] = (
    "robots",
    "assets",
    "compare",
    "submit",
    "leaderboard",
    "verify",
    "sweep",
    "run",
    "eval",
    "tasks",
    "banks",
    "zoo",
)


class CliError(Exception):
    """A user-facing error: printed without a traceback, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="getup-bench", description="Benchmark for humanoid fall recovery across morphologies."
    )
    from getup_bench import __version__

    parser.add_argument("--version", action="version", version=f"getup-bench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f"getup_bench.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        print(f"getup-bench: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
