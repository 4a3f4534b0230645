"""``vision2htn prompts``: list the prompt templates, show one, or render the induction prompt.

Examples::

    vision2htn prompts list
    vision2htn prompts show repair
    vision2htn prompts show induction --domain examples/blocksworld/domain.pddl \\
        --tasks examples/blocksworld/tasks.pddl --example search_and_rescue
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", nargs="?", choices=["list", "show"], default="list")
    parser.add_argument("name", nargs="?", help="a template name (show: all when omitted)")
    parser.add_argument("--domain", metavar="D.pddl", help="render the induction prompt for this domain")
    parser.add_argument("--tasks", metavar="T", help="annotated tasks for the rendered prompt")
    parser.add_argument("--example", metavar="NAME|FILE", help="few-shot example for the rendered prompt")


def run(args: argparse.Namespace) -> int:
    from ..prompts import TEMPLATES, induction_prompt, load_example, template

    if args.action == "list":
        width = max(map(len, TEMPLATES))
        for name, what in TEMPLATES.items():
            print(f"{name:<{width}}  {what}")
        return 0
    if args.domain:
        if args.name not in (None, "induction"):
            print("vision2htn prompts: --domain renders the induction prompt only", file=sys.stderr)
            return 2
        import hddl

        try:
            text = Path(args.domain).read_text("utf-8")
            tasks = Path(args.tasks).read_text("utf-8") if args.tasks else None
            example = load_example(args.example) if args.example else None
        except OSError as exc:
            print(f"vision2htn prompts: {exc}", file=sys.stderr)
            return 2
        parsed = hddl.load(text, kind="domain", filename=args.domain)
        if not isinstance(parsed.node, hddl.Domain) or not parsed.report.ok:
            print(parsed.report.to_text(), file=sys.stderr)
            return 2
        p = induction_prompt(text, domain_name=parsed.node.name, tasks=tasks, example=example)
        print(f"[system]\n{p.system}\n\n[user]\n{p.render_text()}")
        return 0
    names = [args.name] if args.name else list(TEMPLATES)
    for name in names:
        if name not in TEMPLATES:
            print(f"vision2htn prompts: unknown template {name!r}; known: {', '.join(TEMPLATES)}", file=sys.stderr)
            return 2
    for i, name in enumerate(names):
        if len(names) > 1:
            print(("\n" if i else "") + f"===== {name}: {TEMPLATES[name]} =====")
        print(template(name).rstrip())
    return 0
