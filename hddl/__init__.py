"""hddl — a toolkit for the Hierarchical Domain Definition Language.

Parse, write, validate, plan and verify HDDL (and plain PDDL) in pure Python.

>>> import hddl
>>> d = hddl.parse_domain("(define (domain d) (:predicates (p)))")
>>> d.name
'd'

The public API is imported lazily, on first use, so ``import hddl`` stays fast (it imports no
module of the package, and neither lark, networkx nor pydantic); ``dir(hddl)`` lists the public
API, loaded or not.
"""

from __future__ import annotations

import importlib

# not typing.TYPE_CHECKING: importing typing would be most of what `import hddl` costs
TYPE_CHECKING = False
if TYPE_CHECKING:  # pragma: no cover
    from typing import Any

    from .ast import Action as Action
    from .ast import And as And
    from .ast import Atom as Atom
    from .ast import CausalLink as CausalLink
    from .ast import Comparison as Comparison
    from .ast import Const as Const
    from .ast import Decomposition as Decomposition
    from .ast import Domain as Domain
    from .ast import Effect as Effect
    from .ast import Either as Either
    from .ast import Equals as Equals
    from .ast import Exists as Exists
    from .ast import Forall as Forall
    from .ast import Formula as Formula
    from .ast import FunctionDecl as FunctionDecl
    from .ast import FunctionTerm as FunctionTerm
    from .ast import Imply as Imply
    from .ast import Increase as Increase
    from .ast import InitialNetwork as InitialNetwork
    from .ast import Method as Method
    from .ast import Metric as Metric
    from .ast import Node as Node
    from .ast import Not as Not
    from .ast import Number as Number
    from .ast import NumericAssign as NumericAssign
    from .ast import NumericExpr as NumericExpr
    from .ast import Or as Or
    from .ast import Ordering as Ordering
    from .ast import Parameter as Parameter
    from .ast import Plan as Plan
    from .ast import PlanStep as PlanStep
    from .ast import Predicate as Predicate
    from .ast import Problem as Problem
    from .ast import Subtask as Subtask
    from .ast import Task as Task
    from .ast import TaskAnnotations as TaskAnnotations
    from .ast import TaskNetwork as TaskNetwork
    from .ast import Term as Term
    from .ast import TypeDecl as TypeDecl
    from .ast import TypeRef as TypeRef
    from .ast import Var as Var
    from .ast import When as When
    from .diagnostics import Diagnostic as Diagnostic
    from .diagnostics import ParseError as ParseError
    from .diagnostics import Related as Related
    from .diagnostics import Report as Report
    from .diagnostics import Severity as Severity
    from .export import to_dict as to_dict
    from .export import to_json as to_json
    from .files import atomic_write_text as atomic_write_text
    from .goals import GoalProblemError as GoalProblemError
    from .goals import build_goal_problem as build_goal_problem
    from .goals import goal_domain_and_problem as goal_domain_and_problem
    from .goals import goal_problem as goal_problem
    from .parsing import load as load
    from .parsing import parse as parse
    from .parsing import parse_domain as parse_domain
    from .parsing import parse_plan as parse_plan
    from .parsing import parse_problem as parse_problem
    from .parsing import parse_tasks as parse_tasks
    from .parsing.extract import extract as extract
    from .planner import Insertion as Insertion
    from .planner import PlanResult as PlanResult
    from .planner import PlanStatus as PlanStatus
    from .planner import plan as plan
    from .planner.explain import Blocked as Blocked
    from .planner.explain import ExplainResult as ExplainResult
    from .planner.explain import ExplainStatus as ExplainStatus
    from .planner.explain import explain as explain
    from .roots import root_tasks as root_tasks
    from .source import Source as Source
    from .source import Span as Span
    from .validation import validate as validate
    from .validation.coverage import coverage as coverage
    from .verification import verify as verify
    from .writer import dump as dump
    from .writer import dumps as dumps
    from .writer import write_plan as write_plan

__version__ = "0.1.0"

_LAZY: dict[str, str] = {
    "Action": "hddl.ast",
    "And": "hddl.ast",
    "Atom": "hddl.ast",
    "CausalLink": "hddl.ast",
    "Comparison": "hddl.ast",
    "Const": "hddl.ast",
    "Decomposition": "hddl.ast",
    "Domain": "hddl.ast",
    "Effect": "hddl.ast",
    "Either": "hddl.ast",
    "Equals": "hddl.ast",
    "Exists": "hddl.ast",
    "Forall": "hddl.ast",
    "Formula": "hddl.ast",
    "FunctionDecl": "hddl.ast",
    "FunctionTerm": "hddl.ast",
    "Imply": "hddl.ast",
    "Increase": "hddl.ast",
    "InitialNetwork": "hddl.ast",
    "Method": "hddl.ast",
    "Metric": "hddl.ast",
    "Node": "hddl.ast",
    "Not": "hddl.ast",
    "Number": "hddl.ast",
    "NumericAssign": "hddl.ast",
    "NumericExpr": "hddl.ast",
    "Or": "hddl.ast",
    "Ordering": "hddl.ast",
    "Parameter": "hddl.ast",
    "Plan": "hddl.ast",
    "PlanStep": "hddl.ast",
    "Predicate": "hddl.ast",
    "Problem": "hddl.ast",
    "Subtask": "hddl.ast",
    "Task": "hddl.ast",
    "TaskAnnotations": "hddl.ast",
    "TaskNetwork": "hddl.ast",
    "Term": "hddl.ast",
    "TypeDecl": "hddl.ast",
    "TypeRef": "hddl.ast",
    "Var": "hddl.ast",
    "When": "hddl.ast",
    "Diagnostic": "hddl.diagnostics",
    "ParseError": "hddl.diagnostics",
    "Related": "hddl.diagnostics",
    "Report": "hddl.diagnostics",
    "Severity": "hddl.diagnostics",
    "Source": "hddl.source",
    "Span": "hddl.source",
    "parse": "hddl.parsing",
    "parse_domain": "hddl.parsing",
    "parse_problem": "hddl.parsing",
    "parse_tasks": "hddl.parsing",
    "parse_plan": "hddl.parsing",
    "extract": "hddl.parsing",
    "dumps": "hddl.writer",
    "dump": "hddl.writer",
    "write_plan": "hddl.writer",
    "validate": "hddl.validation",
    "coverage": "hddl.validation.coverage",
    "plan": "hddl.planner",
    "PlanResult": "hddl.planner",
    "PlanStatus": "hddl.planner",
    "Insertion": "hddl.planner",
    "explain": "hddl.planner.explain",
    "ExplainResult": "hddl.planner.explain",
    "ExplainStatus": "hddl.planner.explain",
    "Blocked": "hddl.planner.explain",
    "verify": "hddl.verification",
    "goal_problem": "hddl.goals",
    "goal_domain_and_problem": "hddl.goals",
    "build_goal_problem": "hddl.goals",
    "GoalProblemError": "hddl.goals",
    "root_tasks": "hddl.roots",
    "to_json": "hddl.export",
    "to_dict": "hddl.export",
    "load": "hddl.parsing",
    "atomic_write_text": "hddl.files",
}


#: the modules of the package reachable as attributes (``hddl.ast``) before anything imported them
_SUBMODULES = frozenset({
    "ast", "backends", "cli", "codes", "diagnostics", "export", "files", "frozen", "goals", "lsp",
    "parsing", "planner", "roots", "runtime", "source", "validation", "verification", "view", "writer",
})


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        if name in _SUBMODULES:
            return importlib.import_module(f"hddl.{name}")
        raise AttributeError(f"module 'hddl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    # the public API only: not the helpers of this module (TYPE_CHECKING, importlib, ...)
    return sorted([*__all__, "__version__"])


__all__ = list(_LAZY)
