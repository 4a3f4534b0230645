"""``vision2htn run EXAMPLE -o OUT``: the whole pipeline on an example folder, offline by default.

Exit status: 0 a valid domain was learned and evaluated, 1 the pipeline ran but learning gave no
valid domain, 2 bad input (not an example folder, unreadable demonstrations).
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("example", help="an example folder, e.g. examples/blocksworld")
    parser.add_argument("-o", "--out", required=True, help="output folder (created)")
    parser.add_argument(
        "--model",
        default="htn-maker",
        help="learner or model spec (default: htn-maker, needs no network)",
    )
    parser.add_argument(
        "--levels",
        default="basic",
        help="comma-separated demonstration levels to learn from (default: basic)",
    )
    parser.add_argument("--timeout", type=float, default=60,
                        help="planner seconds per problem (0 with --max-nodes: no deadline)")
    parser.add_argument("--max-nodes", type=int, default=None, metavar="N",
                        help="planner expansions per problem (node-limit when used up)")
    parser.add_argument(
        "--request-timeout", type=float, default=None, metavar="SECONDS",
        help="overall deadline of one model request (default: 600; model learners only)",
    )
    parser.add_argument(
        "--run-timeout", type=float, default=None, metavar="SECONDS",
        help="deadline of all the learning run's model requests (default: none)",
    )
    parser.add_argument("--jobs", type=int, default=None, help="planner processes (default: cores)")
    parser.add_argument("--cache", default=None, help="reply cache file for model learners")
    parser.add_argument(
        "--semantic", action=argparse.BooleanOptionalAction, default=None,
        help="check the learned domain against the demonstrations' traces and problems and repair "
        "what is missing (default: on for model learners)",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from vision2htn.learning import LearnError
    from vision2htn.pipeline import PipelineError, run_example

    def say(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    levels = [lv.strip() for lv in args.levels.split(",") if lv.strip()]
    try:
        result = run_example(
            args.example,
            args.out,
            model=args.model,
            levels=levels,
            timeout=args.timeout if args.timeout > 0 or args.max_nodes is None else None,
            max_nodes=args.max_nodes,
            jobs=args.jobs,
            cache=args.cache,
            request_timeout=args.request_timeout,
            run_timeout=args.run_timeout,
            progress=say,
            semantic=args.semantic,
        )
    except (PipelineError, LearnError) as exc:
        print(f"vision2htn run: {exc}", file=sys.stderr)
        return 2
    if not result.ok:
        print(f"vision2htn run: {result.learn.message}", file=sys.stderr)
        return 1
    print(result.report.markdown if result.report is not None else result.out_dir)
    return 0
