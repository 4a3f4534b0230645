"""The ``vision2htn`` command.

Each subcommand lives beside the stage it drives and is imported only when used; this module
only dispatches.  Exit status: 0 success, 1 the job ran but failed, 2 usage or I/O error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# subcommand -> (module, one-line help); the module provides add_arguments(parser) and run(args)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("vision2htn.commands.run", "the whole pipeline on an example: demos, learning, evaluation, report"),
    "learn": ("vision2htn.commands.learn", "learn an HDDL domain from demonstrations with a model"),
    "demos": ("vision2htn.commands.demos", "regenerate an example's demonstration videos by level"),
    "render": ("vision2htn.commands.render", "render a plan of a problem as a demonstration video"),
    "evaluate": ("vision2htn.commands.evaluate", "evaluate one domain on problem sets"),
    "evaluate-dir": ("vision2htn.commands.evaluate_dir", "evaluate a folder of generated domains"),
    "experiment": ("vision2htn.commands.experiment", "run an experiment grid from a TOML config"),
    "report": ("vision2htn.commands.report", "write Markdown and HTML reports of a run folder"),
    "prompts": ("vision2htn.commands.prompts", "show the prompt templates"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vision2htn", description="Learn HTNs from demonstrations")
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
