"""``vision2htn report``: Markdown and self-contained HTML reports of a run folder.

Examples::

    vision2htn report runs/study             # an experiment's run folder
    vision2htn report eval/ -o /tmp/report   # an evaluate-dir or evaluate output folder

Writes ``report.md`` (linking ``figures/*.png``) and ``report.html`` (figures inline as SVG).
Figures need matplotlib (``pip install 'vision2htn[plots]'``); without it the report has the
tables only.  Exit status: 0 written, 2 nothing to report or I/O error.
"""

from __future__ import annotations

import argparse
import sys

NAME = "vision2htn report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", metavar="RUN_DIR",
                        help="a run folder of experiment, evaluate-dir or evaluate")
    parser.add_argument("--out", "-o", metavar="DIR", help="where to write (default: RUN_DIR)")


def run(args: argparse.Namespace) -> int:
    from ..report import ReportError, write_report

    try:
        files = write_report(args.run_dir, args.out)
    except ReportError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    for note in files.notes:
        print(f"{NAME}: note: {note}", file=sys.stderr)
    print(files.markdown)
    print(files.html)
    for f in files.figures:
        print(f.png)
    return 0
