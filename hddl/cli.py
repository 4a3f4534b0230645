"""The ``hddl`` command: ``hddl check | fmt | parse | plan | view | lsp``.

Each subcommand lives beside the stage it drives (its module declares its arguments and imports
the heavy parts only when it runs); this module only dispatches, and imports only the module of
the subcommand that runs (``hddl --help`` imports none).  Exit status: 0 success, 1 findings
(errors, unsolved, unformatted), 2 usage or I/O error.
"""

from __future__ import annotations

import argparse
import importlib
import sys

TYPE_CHECKING = False  # not typing's: `hddl --help` does not import typing
if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Collection, Sequence

# subcommand -> (module, one-line help); the module provides add_arguments(parser) and run(args)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "check": ("hddl.validation.command", "validate a domain (and problem, plan) and report every mistake"),
    "fmt": ("hddl.parsing.command_fmt", "write files in canonical HDDL"),
    "parse": ("hddl.parsing.command_parse", "parse a file and print its AST as JSON"),
    "plan": ("hddl.planner.command", "solve a problem with the embedded HTN planner"),
    "lsp": ("hddl.lsp.command", "the HDDL language server for editors (stdio; needs the [lsp] extra)"),
    "view": ("hddl.view.command", "draw a domain's hierarchy, a plan's tree or a domain diff (SVG/HTML)"),
}


def build_parser(
    prog: str,
    description: str,
    subcommands: dict[str, tuple[str, str]],
    version: str | None = None,
    only: Collection[str] | None = None,
) -> argparse.ArgumentParser:
    """An argparse parser with one subparser per entry of ``subcommands``
    (``name -> (module, help)``); each module provides ``add_arguments(parser)`` and
    ``run(args) -> int``.  The ``vision2htn`` command is built the same way.

    With `only` (subcommand names), only their modules are imported and declare their
    arguments; the others are listed (names and help) but take no arguments -- what
    :func:`run_command` needs to parse one command line.

    >>> p = build_parser("hddl", "HDDL toolkit", SUBCOMMANDS, only={"fmt"})
    >>> p.parse_args(["fmt", "--check", "d.hddl"]).check
    True
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    if version is not None:
        parser.add_argument("--version", action="version", version=f"{prog} {version}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in subcommands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if only is None or name in only:
            importlib.import_module(module).add_arguments(p)
    return parser


def chosen_command(argv: Sequence[str], subcommands: dict[str, tuple[str, str]]) -> str | None:
    """The subcommand a command line runs: its first argument that is not an option, when that
    names a subcommand (the top level has options without values only: ``--help``,
    ``--version``).

    >>> chosen_command(["--version"], SUBCOMMANDS), chosen_command(["plan", "d", "p"], SUBCOMMANDS)
    (None, 'plan')
    """
    for arg in argv:
        if arg == "--":
            continue
        if not arg.startswith("-"):
            return arg if arg in subcommands else None
    return None


def run_command(
    prog: str,
    description: str,
    subcommands: dict[str, tuple[str, str]],
    argv: Sequence[str] | None = None,
    version: str | None = None,
) -> int:
    """Parse ``argv`` and run the chosen subcommand; its return value is the exit status.
    With `version`, ``--version`` prints ``PROG VERSION``."""
    if argv is None:
        argv = sys.argv[1:]
    name = chosen_command(argv, subcommands)
    parser = build_parser(prog, description, subcommands, version, only=() if name is None else (name,))
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return 2
    module = importlib.import_module(args._module)
    _no_collection_at_exit()
    try:
        return int(module.run(args))
    except KeyboardInterrupt:  # pragma: no cover
        return 130
    except BrokenPipeError:  # pragma: no cover - e.g. `hddl parse big.hddl | head`
        return 0


_EXIT_HOOK: list[bool] = []


def _no_collection_at_exit() -> None:
    """At exit, ``gc.freeze()`` before the interpreter's final garbage collection: that pass
    would walk every object of the process (the modules, classes and data of the run) only to
    free memory the process gives back anyway -- 10-50 ms of a short command.  Registered once;
    a process that calls commands in-process (tests) is frozen only at its own exit."""
    if not _EXIT_HOOK:
        import atexit
        import gc

        atexit.register(gc.freeze)
        _EXIT_HOOK.append(True)


def main(argv: Sequence[str] | None = None) -> int:
    from . import __version__

    return run_command("hddl", "HDDL toolkit", SUBCOMMANDS, argv, version=__version__)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
