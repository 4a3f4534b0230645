"""The ``hddl`` command: ``hddl check | fmt | parse | plan``.

Each subcommand lives beside the stage it drives and is imported only when used; this module
only dispatches.  Exit status: 0 success, 1 findings (errors, unsolved, unformatted), 2 usage or
I/O error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# subcommand -> (module, one-line help); the module provides add_arguments(parser) and run(args)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "check": ("hddl.validation.command", "validate a domain (and problem, plan) and report every mistake"),
    "fmt": ("hddl.parsing.command_fmt", "write files in canonical HDDL"),
    "parse": ("hddl.parsing.command_parse", "parse a file and print its AST as JSON"),
    "plan": ("hddl.planner.command", "solve a problem with the embedded HTN planner"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hddl", description="HDDL toolkit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue  # a subcommand not built yet is not offered
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        mod.add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return 2
    module = importlib.import_module(args._module)
    try:
        return int(module.run(args))
    except KeyboardInterrupt:  # pragma: no cover
        return 130
    except BrokenPipeError:  # pragma: no cover
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
