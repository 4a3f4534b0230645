"""The one registry of diagnostic codes.

Each code has a default severity, a short title and a description; `docs/diagnostics.md` is
generated from this table (``python -m hddl.codes > docs/diagnostics.md``) and a test keeps the two
in step.  Code ranges:

=======  ==========================================
H0xx     syntax (parser, readers, ``extract``)
H1xx     names: duplicates, undefined symbols
H2xx     arity and types
H3xx     variables
H4xx     orderings
H5xx     requirements
H6xx     hierarchy (task decomposition graph)
H7xx     problems
H8xx     comparison against a given PDDL domain
H9xx     plans, verification, external tools
=======  ==========================================
"""

from __future__ import annotations

from dataclasses import dataclass

from .diagnostics import Diagnostic, Related, Severity
from .source import Span

__all__ = ["CODES", "CodeInfo", "make", "markdown"]


@dataclass(frozen=True, slots=True)
class CodeInfo:
    code: str
    severity: Severity
    title: str
    description: str


E, W, I = Severity.ERROR, Severity.WARNING, Severity.INFO

_TABLE: list[tuple[str, Severity, str, str]] = [
    # --- H0xx syntax (owner: parsing) -------------------------------------------------------
    ("H001", E, "syntax error", "The text is not valid HDDL/PDDL at this point; the message says what was expected."),
    # --- H1xx names (owner: validate) -------------------------------------------------------
    ("H101", W, "duplicate type", "A type is declared twice with the same parent; the second declaration is redundant."),
    ("H102", I, "type with several parents", "A type is declared more than once with different parents (PDDL multiple inheritance); it is a subtype of all of them."),
    ("H103", E, "duplicate predicate", "Two predicates share a name (names are case-insensitive)."),
    ("H104", E, "duplicate task", "Two compound tasks share a name."),
    ("H105", E, "duplicate action", "Two primitive actions share a name."),
    ("H106", E, "duplicate method", "Two methods share a name; plans name methods, so names must be unique."),
    ("H107", E, "duplicate parameter", "A parameter list (or quantifier) declares the same variable twice."),
    ("H108", E, "duplicate constant", "A constant is declared twice in `:constants`."),
    ("H109", E, "duplicate object", "An object is declared twice in the problem's `:objects`."),
    ("H110", W, "object redeclares a constant", "A problem object has the name of a domain constant; the two denote the same thing, so the declaration is redundant (or its type conflicts)."),
    ("H111", E, "duplicate subtask id", "Two subtasks of one task network share an id, so orderings cannot tell them apart."),
    ("H112", E, "task and action share a name", "A compound task and a primitive action have the same name; subtasks naming it are ambiguous."),
    ("H113", E, "undefined type", "A parameter, constant, object or type declaration names a type that is not declared in `:types`."),
    ("H114", E, "undefined predicate", "A formula, effect, `:init` or `:goal` uses a predicate that is not declared in `:predicates`."),
    ("H115", E, "undefined task or action", "A subtask (of a method or of the problem's `:htn`) names neither a compound task nor a primitive action."),
    ("H116", E, "method for an undefined task", "A method's `:task` head names no declared compound task."),
    ("H117", E, "method decomposes an action", "A method's `:task` head names a primitive action; only compound tasks have methods."),
    ("H118", E, "undefined constant or object", "A term without `?` is neither a domain constant nor (in a problem) a declared object."),
    ("H119", E, "cyclic type hierarchy", "A type is (indirectly) its own parent."),
    ("H120", E, "undefined function", "A numeric expression uses a function that is not declared in `:functions`."),
    # --- H2xx arity and types (owner: validate) ---------------------------------------------
    ("H201", E, "predicate arity", "A predicate is used with a different number of arguments than it is declared with (in a formula, effect, `:init` or `:goal`)."),
    ("H202", E, "subtask arity", "A subtask passes a different number of arguments than the task or action declares."),
    ("H203", E, "method head arity", "A method's `:task` head passes a different number of arguments than the task declares."),
    ("H204", E, "argument type mismatch", "An argument's type and the expected parameter type have no common object (neither is a subtype of the other and no type is below both), so the call can never be instantiated."),
    ("H205", W, "argument of a more general type", "An argument's type is a supertype of (or only overlaps) the expected type. PANDA accepts this and filters during grounding, so it is a warning; declare the variable with the expected type to be exact."),
    ("H206", E, "function arity", "A numeric function is used with a different number of arguments than declared."),
    # --- H3xx variables (owner: validate) ---------------------------------------------------
    ("H301", E, "undeclared variable", "A variable is used that is neither a parameter of the enclosing action, method or task nor bound by an enclosing quantifier."),
    ("H302", E, "method head variable not a parameter", "A variable in a method's `:task` head is not one of the method's parameters."),
    ("H303", I, "unused parameter", "A parameter of an action or method is not used anywhere in it."),
    ("H304", E, "variable in the problem", "A variable appears where only objects are allowed (`:init`, or `:htn` without `:parameters`)."),
    # --- H4xx orderings (owner: validate) ---------------------------------------------------
    ("H401", E, "ordering on an unknown subtask id", "An `:ordering` constraint names an id that no subtask of the network has."),
    ("H402", E, "ordering cycle", "The ordering constraints of a task network form a cycle, so no linearisation exists."),
    ("H403", W, "ordering on an unnamed network", "`:ordering` is given but the subtasks have no ids, so the constraints cannot refer to them."),
    # --- H5xx requirements (owner: validate) ------------------------------------------------
    ("H501", W, "unknown requirement", "A requirement flag is not one of the PDDL/HDDL flags."),
    ("H502", W, "missing requirement", "A language feature is used without declaring the requirement that enables it."),
    # --- H6xx hierarchy (owner: validate) ---------------------------------------------------
    ("H601", W, "action used by no method", "A primitive action is a subtask of no method (nor of the problem's `:htn`), so no plan can contain it. An error with `--strict`."),
    ("H602", E, "task without methods", "A compound task has no method, so it can never be decomposed."),
    ("H603", E, "task without primitive refinement", "Every method of the task needs a subtask that can never be refined into primitive actions (computed as a fixpoint over the task decomposition graph)."),
    ("H604", W, "task unreachable from the root tasks", "No decomposition of a root task reaches this compound task."),
    ("H605", I, "task unreachable from the initial task network", "No decomposition of the problem's `:htn` reaches this compound task."),
    ("H606", I, "root tasks", "The tasks the hierarchy starts from (marked by name or a `; ROOT TASK` comment, else tasks that are subtasks of no method)."),
    ("H607", I, "recursion", "A group of tasks decomposes (indirectly) into itself; the planner needs a base case to stop."),
    # --- H7xx problems (owner: validate, goals) ---------------------------------------------
    ("H701", W, "problem for another domain", "The problem's `(:domain ...)` differs from the domain's name."),
    ("H702", W, "nothing to do", "The problem has neither an initial task network (`:htn`) nor a `:goal`."),
    ("H703", E, "plan without a problem", "A plan can only be verified against a problem."),
    ("H704", I, "plan not verified", "The plan was not verified because the domain or problem has errors."),
    # --- H8xx against a PDDL domain (owner: validate) ---------------------------------------
    ("H801", W, "action dropped", "A primitive action of the given PDDL domain is missing from the HDDL domain."),
    ("H802", E, "action added", "The HDDL domain has a primitive action that the given PDDL domain does not; plans using it are not executable in the original domain."),
    ("H803", E, "action parameters changed", "A primitive action's parameters (number or types) differ from the given PDDL domain."),
    ("H804", E, "action changed", "A primitive action's precondition or effect differs from the given PDDL domain."),
    ("H805", E, "predicate redefined", "A predicate has other parameters (number or types) than in the given PDDL domain."),
    ("H806", W, "predicate dropped", "A predicate of the given PDDL domain is missing."),
    ("H807", I, "predicate added", "The HDDL domain declares a predicate the PDDL domain does not have."),
    ("H808", W, "type redefined", "A type has other parents than in the given PDDL domain."),
    ("H809", W, "type dropped", "A type of the given PDDL domain is missing."),
    ("H810", I, "type added", "The HDDL domain declares a type the PDDL domain does not have."),
    # --- H9xx plans and external tools (owner: verify, backends) ----------------------------
    # H950-H999: external tools (owner: validate/backends)
    ("H950", E, "pandaPIparser error", "pandaPIparser rejected the input; its message is quoted."),
    ("H951", W, "pandaPIparser message", "pandaPIparser printed a message but accepted the input."),
    ("H952", E, "pandaPIparser syntax error", "pandaPIparser could not parse the file (with the line it names)."),
    ("H955", E, "hddl_analyzer error", "HDDL-Parser's `hddl_analyzer verify` reported an error (it stops at the first one)."),
    ("H956", W, "hddl_analyzer warning", "HDDL-Parser's `hddl_analyzer verify` reported a warning."),
    ("H960", W, "external tool failed", "An external tool crashed, timed out or printed nothing usable; its findings are missing."),
    ("H961", I, "external tool not found", "An external tool was not found on PATH or in its environment variable, so it was skipped."),
    ("H999", E, "internal error", "A check of the toolkit itself failed on this input; please report it with the input attached."),
]

CODES: dict[str, CodeInfo] = {}
for _code, _sev, _title, _desc in _TABLE:
    if _code in CODES:  # pragma: no cover - guarded by a test as well
        raise RuntimeError(f"diagnostic code {_code} registered twice")
    CODES[_code] = CodeInfo(_code, _sev, _title, _desc)


def make(
    code: str,
    message: str,
    span: Span | None = None,
    *,
    related: tuple[Related, ...] = (),
    hint: str | None = None,
    context: str | None = None,
    severity: Severity | None = None,
) -> Diagnostic:
    """Build a :class:`Diagnostic` for a registered code (its default severity unless given).

    >>> make("H001", "unexpected ')'").severity.value
    'error'
    """
    info = CODES[code]  # KeyError on an unregistered code is a programming error
    return Diagnostic(code, severity or info.severity, message, span, related, hint, context)


def markdown() -> str:
    """The text of docs/diagnostics.md."""
    lines = [
        "# Diagnostic codes",
        "",
        "Generated from `hddl/codes.py` by `python -m hddl.codes`; do not edit by hand.",
        "",
        "| code | severity | title | description |",
        "| --- | --- | --- | --- |",
    ]
    for info in sorted(CODES.values(), key=lambda c: c.code):
        lines.append(f"| {info.code} | {info.severity.value} | {info.title} | {info.description} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(markdown(), end="")
