"""Reading HDDL: domains, problems, annotated task files, IPC 2020 plans, model replies.

>>> import hddl
>>> d = hddl.parse('(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x)))')
>>> d.name, [a.name for a in d.actions]
('d', ['a'])
>>> r = hddl.load("(define (domain d) (:predicates (p ?x))")
>>> r.node is not None, r.report.codes()
(True, ['H009'])

``load`` never raises on bad input; the ``parse*`` functions return the node and raise
:class:`hddl.ParseError` (carrying every diagnostic of the file) when the text has errors.
"""

from __future__ import annotations

import errno
import os
from contextlib import nullcontext
from pathlib import Path
from typing import Literal

from .. import ast as A
from ..diagnostics import ParseError, Severity
from ..runtime import Budget, under_limits
from ..source import Source
from .core import Parsed, grammar_text, lark_parser, parse_source
from .extract import extract
from .plan import load_plan, parse_plan

__all__ = [
    "Parsed",
    "extract",
    "grammar_text",
    "lark_parser",
    "load",
    "load_plan",
    "parse",
    "parse_domain",
    "parse_plan",
    "parse_problem",
    "parse_tasks",
    "to_source",
]

Kind = Literal["domain", "problem", "tasks"]
TextOrPath = str | os.PathLike[str]


def to_source(source: TextOrPath | Source, filename: str | None = None) -> Source:
    """A :class:`~hddl.source.Source` from text, a path, or a ``str`` naming an existing file.

    A ``str`` is a path when it holds no ``(`` and names an existing file, or ends in
    ``.hddl``/``.pddl``: then a missing file is :class:`FileNotFoundError` naming it (a mistyped
    path is not parsed as HDDL text).  Files are decoded as :func:`hddl.source.decode` says.

    >>> to_source("examples/blocksworld/domian.hddl")
    Traceback (most recent call last):
    ...
    FileNotFoundError: [Errno 2] No such file or directory: 'examples/blocksworld/domian.hddl'
    """
    if isinstance(source, Source):
        return source
    if isinstance(source, os.PathLike):
        return Source.from_path(Path(source))
    if "(" not in source and "\n" not in source and source.strip():
        try:
            p = Path(source)
            if p.is_file():
                return Source.from_path(p)
        except (OSError, ValueError):
            pass
        if source.strip().lower().endswith((".hddl", ".pddl")):
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), source)
    return Source(source, filename)


def load(
    source: TextOrPath | Source,
    *,
    kind: Kind | None = None,
    filename: str | None = None,
    limits: Budget | None = None,
) -> Parsed:
    """Parse a domain, problem or task file and return the node with every diagnostic.

    Never raises on bad input: ``Parsed.node`` is what could be recovered (``None`` when
    nothing could), ``Parsed.report`` holds all diagnostics with the source for snippets.
    I/O errors (a missing file given as a path) propagate as ``OSError``.

    ``limits`` (a :class:`hddl.planner.limits.Limits`: deadline, memory budget) bounds the
    reading and the parsing: every loop of the parser reports to it
    (:mod:`hddl.parsing.limits`), and a limit that is hit raises
    :class:`hddl.planner.limits.Stop` with its ``outcome`` (``"timeout"``, ``"memout"``).

    >>> r = load("(define (tasks t) (:task go :parameter (?x)))")
    >>> [d.code for d in r.report], r.node.tasks[0].parameters
    (['H006'], (?x,))
    """
    with nullcontext() if limits is None else under_limits(limits):
        src = to_source(source, filename)
        return parse_source(src, kind)


def _node(parsed: Parsed) -> A.Domain | A.Problem | A.TaskAnnotations:
    if parsed.node is None or any(d.severity is Severity.ERROR for d in parsed.report):
        raise ParseError(parsed.report.diagnostics, parsed.report.sources)
    node = parsed.node
    assert not isinstance(node, A.Plan)
    return node


def parse(
    source: TextOrPath | Source, *, filename: str | None = None, limits: Budget | None = None
) -> A.Domain | A.Problem | A.TaskAnnotations:
    """Parse a domain, a problem or an annotated task file (told apart by ``(define (KIND``);
    ``limits`` as for :func:`load`.

    >>> parse("(define (problem p) (:domain d) (:init (on a b)))").init
    ((on a b),)
    """
    return _node(load(source, filename=filename, limits=limits))


def parse_domain(
    source: TextOrPath | Source, *, filename: str | None = None, limits: Budget | None = None
) -> A.Domain:
    """Parse an HDDL or PDDL domain; :class:`hddl.ParseError` when it has syntax errors;
    ``limits`` as for :func:`load` (:class:`hddl.planner.limits.Stop` when one is hit).

    >>> parse_domain("(define (domain d) (:types block))").types[0].name
    'block'
    """
    node = _node(load(source, kind="domain", filename=filename, limits=limits))
    assert isinstance(node, A.Domain)
    return node


def parse_problem(
    source: TextOrPath | Source, *, filename: str | None = None, limits: Budget | None = None
) -> A.Problem:
    """Parse an HDDL or PDDL problem.

    >>> parse_problem("(define (problem p) (:domain d) (:objects a b - block))").objects[1]
    b - block
    """
    node = _node(load(source, kind="problem", filename=filename, limits=limits))
    assert isinstance(node, A.Problem)
    return node


def parse_tasks(
    source: TextOrPath | Source, *, filename: str | None = None, limits: Budget | None = None
) -> A.TaskAnnotations:
    """Parse an HTN-Maker annotated task file ``(define (tasks NAME) (:task ...) ...)``.

    Recoverable slips (``:parameter``) are warnings: the recovered node is returned; use
    :func:`load` to see them.

    >>> parse_tasks("(define (tasks t) (:task go :parameters (?x) :effect (at ?x)))").tasks[0].effect
    (at ?x)
    """
    node = _node(load(source, kind="tasks", filename=filename, limits=limits))
    assert isinstance(node, A.TaskAnnotations)
    return node
