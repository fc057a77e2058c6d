"""`sfe` command line (contract: docs/INTERFACES.md). Each subcommand is its own module in
`server/commands/` exposing `register(subparsers)`; the module sets `func` on its parser.

Start-up cost: a command module imports its numerics (numpy, numba, scipy, fastapi, ...) inside
`run`, and only the named command's module is imported at all, so `sfe bank` or `sfe limits --help`
does not pay for the others."""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from core.runtime_env import configure_process

COMMANDS = ["trim", "bank", "simulate", "identify", "serve", "limits", "damage", "envelope", "view", "db"]


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser for `argv`: with only the subcommand argv names (its first non-option word), or
    with every subcommand when it names none of them (overview, unknown command)."""
    parser = argparse.ArgumentParser(prog="sfe", description="On-line safe flight envelope tools")
    sub = parser.add_subparsers(dest="command", required=True)
    named = next((a for a in argv or [] if not a.startswith("-")), None)
    for name in [named] if named in COMMANDS else COMMANDS:
        importlib.import_module(f"server.commands.{name}").register(sub)
    return parser


def join_negative_values(argv: list[str]) -> list[str]:
    """`--gamma-deg -10:10:21` -> `--gamma-deg=-10:10:21`: argparse would take a value that starts
    with '-' for an option unless it is a plain number."""
    out: list[str] = []
    for token in argv:
        if re.match(r"^-[0-9.]", token) and out and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def main(argv: list[str] | None = None) -> int:
    configure_process()  # before a command imports numba, and before any worker process starts
    argv = join_negative_values(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as err:  # core.scenario.ScenarioError included
        print(f"sfe {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
