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

from typing import TYPE_CHECKING

from .diagnostics import Diagnostic, Related, Severity
from .source import Span

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from .frozen import dataclass

__all__ = ["CODES", "CodeInfo", "make", "markdown"]


@dataclass(frozen=True, slots=True)
class CodeInfo:
    code: str
    severity: Severity
    title: str
    description: str


E, W, INFO = Severity.ERROR, Severity.WARNING, Severity.INFO

_TABLE: list[tuple[str, Severity, str, str]] = [
    # --- H0xx syntax (owner: parsing) -------------------------------------------------------
    ("H001", E, "syntax error", "The text is not valid HDDL/PDDL at this point; the message says what was expected."),
    ("H002", E, "empty input", "The text holds no tokens (only whitespace or comments)."),
    ("H003", E, "missing ')'", "A form is never closed: the file ends, or the next top-level form starts, before its ')'. The form is closed there and parsed."),
    ("H004", E, "extra ')'", "A ')' closes more than was opened, e.g. it closes (define ...) before the last top-level forms."),
    ("H005", E, "unknown keyword", "A ':keyword' that HDDL does not have at this point; the hint names the closest one."),
    ("H006", W, "keyword typo recovered", "A misspelt ':keyword' close to the one expected here (':parameter' for ':parameters') was read as that keyword."),
    ("H007", E, "text after the end", "Tokens follow the ')' that closes (define ...)."),
    ("H008", E, "form not allowed here", "A top-level form that does not belong to this kind of file (':objects' in a domain) or is unknown."),
    ("H009", E, "unexpected end of file", "The text ends inside a declaration."),
    ("H010", E, "duplicate part", "A declaration gives the same part twice (two ':parameters' in one action); the first one is used."),
    ("H011", E, "wrong kind of file", "A domain was asked for and a problem found, or the other way round."),
    ("H012", E, "not a definition", "The text does not start with '(define (domain NAME)', '(define (problem NAME)' or '(define (tasks NAME)'."),
    # H017 (owner: issue 12 §8, recovery)
    ("H017", E, "declaration without a name", "A ':task', ':action' or ':method' with no name after its keyword. Its body is still read and checked; a task or action is read under the one name its uses show (a name methods use that nothing declares, with as many arguments as its parameters), otherwise under 'unnamed-KIND-line-N', so no false 'not declared' or 'unused' finding follows."),
    ("H020", E, "plan syntax error", "A line of an IPC 2020 plan is not a primitive step, a 'root' line or a decomposition 'id task args -> method ids'."),
    ("H021", E, "plan has no '==>'", "The text has no '==>' line starting an IPC 2020 plan."),
    ("H022", W, "plan has no '<=='", "The plan ends without the closing '<==' line (PANDA omits it); the plan is read to the end of the text."),
    ("H023", E, "duplicate plan id", "Two lines of a plan use the same id."),
    ("H030", E, "no HDDL found", "A model reply holds no '(define ...)' block and no '(:task'/'(:method'/'(:predicates'/'(:types'/'(:action' block."),
    # H040-H049: what a file really holds (owner: issue 12, backends and input)
    ("H040", E, "invalid encoding", "Bytes that are not valid UTF-8 (e.g. a Latin-1 file); files are read as UTF-8 with or without a BOM, or UTF-16 with a BOM. The message names line, column and the bytes; they are read as U+FFFD."),
    ("H041", E, "forbidden character in a name", "A name holds a control character, a terminal escape, a bidirectional-text control or '/'; such names cannot be printed safely or passed to planners. The character is shown escaped."),
    # H047 (owner: issue 12 §8, PANDA's lexical rules)
    ("H047", W, "PANDA rejects this spelling", "A word hddl reads but pandaPIparser's lexer does not: a name or variable that is not a letter followed by letters, digits, '-' and '_' (`1market`, `crate.1`, `?to.x`), a keyword not in lower case (`:ACTION`, `(AND`), a number used as an object name, or a ';' comment on the last line with no newline after it. Reported once per word (the first ten, then a count); see docs/grammar.md, 'PANDA's lexical rules'."),
    ("H049", E, "nested too deeply", "A top-level form nests parentheses more than 128 levels deep (`hddl.parsing.reader.MAX_NESTING`; real files stay below 10). The form is reported at the first '(' past the limit and skipped, so no later stage meets a formula it cannot walk."),
    # --- H1xx names (owner: validate) -------------------------------------------------------
    ("H101", W, "duplicate type", "A type is declared twice with the same parent; the second declaration is redundant."),
    ("H102", INFO, "type with several parents", "A type is declared more than once with different parents (PDDL multiple inheritance); it is a subtype of all of them."),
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
    ("H303", INFO, "unused parameter", "A parameter of an action or method is not used anywhere in it."),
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
    ("H605", INFO, "task unreachable from the initial task network", "No decomposition of the problem's `:htn` reaches this compound task."),
    ("H606", INFO, "root tasks", "The tasks the hierarchy starts from (marked by name or a `; ROOT TASK` comment, else tasks that are subtasks of no method)."),
    ("H607", INFO, "recursion", "A group of tasks decomposes (indirectly) into itself; the planner needs a base case to stop."),
    # --- H7xx problems (owner: validate, goals) ---------------------------------------------
    ("H701", W, "problem for another domain", "The problem's `(:domain ...)` differs from the domain's name."),
    ("H702", W, "nothing to do", "The problem has neither an initial task network (`:htn`) nor a `:goal`."),
    ("H703", E, "plan without a problem", "A plan can only be verified against a problem."),
    ("H704", INFO, "plan not verified", "The plan was not verified because the domain or problem has errors."),
    # --- H8xx against a PDDL domain (owner: validate) ---------------------------------------
    ("H801", W, "action dropped", "A primitive action of the given PDDL domain is missing from the HDDL domain."),
    ("H802", E, "action added", "The HDDL domain has a primitive action that the given PDDL domain does not; plans using it are not executable in the original domain."),
    ("H803", E, "action parameters changed", "A primitive action's parameters (number or types) differ from the given PDDL domain."),
    ("H804", E, "action changed", "A primitive action's precondition or effect differs from the given PDDL domain."),
    ("H805", E, "predicate redefined", "A predicate has other parameters (number or types) than in the given PDDL domain."),
    ("H806", W, "predicate dropped", "A predicate of the given PDDL domain is missing."),
    ("H807", INFO, "predicate added", "The HDDL domain declares a predicate the PDDL domain does not have."),
    ("H808", W, "type redefined", "A type has other parents than in the given PDDL domain."),
    ("H809", W, "type dropped", "A type of the given PDDL domain is missing."),
    ("H810", INFO, "type added", "The HDDL domain declares a type the PDDL domain does not have."),
    # --- H9xx plans and external tools (owner: verify, backends) ----------------------------
    # H900-H939: plan verification (owner: verify)
    ("H900", E, "plan unreadable", "The plan is not in the IPC 2020 plan format (`==>`, primitive lines `id name args`, `root ids`, decomposition lines `id task args -> method ids`, `<==`)."),
    ("H901", E, "unknown action in plan", "A primitive plan step names no action of the domain."),
    ("H902", E, "plan step arity", "A primitive plan step passes a different number of arguments than its action declares."),
    ("H903", E, "unknown object in plan", "A plan line uses an argument that is neither an object of the problem nor a constant of the domain."),
    ("H904", E, "plan argument of the wrong type", "A plan step's argument is not of the type of the action parameter it binds."),
    ("H905", E, "action not executable", "A plan step's precondition does not hold in the state reached by the steps before it; the message lists the false parts."),
    ("H906", E, "goal not reached", "The state after the last plan step does not satisfy the problem's `:goal`; the message lists the false parts."),
    ("H907", INFO, "hierarchy not checked", "The plan has no decomposition section, so only executability and the goal were checked, not that it refines the initial task network."),
    ("H908", E, "duplicate plan id", "Two lines of the plan define the same id."),
    ("H909", E, "unknown plan id", "A `root` line or a decomposition line refers to an id that no line of the plan defines."),
    ("H910", E, "unknown method in plan", "A decomposition line names no method of the domain."),
    ("H911", E, "unknown task in plan", "A decomposition line decomposes a name that is no compound task of the domain (it may be an action, which cannot be decomposed)."),
    ("H912", E, "method for another task", "A decomposition line applies a method whose `:task` head is a different task."),
    ("H913", E, "method head mismatch", "The arguments of a decomposition line do not fit the method's `:task` head: a different number, a constant that differs, or one variable bound to two objects."),
    ("H914", E, "decomposition argument of the wrong type", "An object bound to a method parameter (or a task argument) is not of the parameter's type."),
    ("H915", E, "subtasks not matched", "The children of a decomposition line cannot be matched one-to-one to the subtasks of the applied method (a subtask missing, an extra child, or a child with another task or other arguments)."),
    ("H916", E, "plan id used twice", "An id appears more than once among the children of decomposition lines and the `root` line; each task is refined exactly once."),
    ("H917", E, "step outside the decomposition", "A primitive step or decomposition line is reached from no root task, so it is not part of the refinement of the initial task network."),
    ("H918", E, "decomposition cycle", "A task is (indirectly) its own subtask in the plan's decomposition."),
    ("H919", E, "roots do not match the initial network", "The ids on the `root` line cannot be matched one-to-one to the tasks of the problem's initial task network (`:htn`)."),
    ("H920", E, "ordering violated", "A `<` constraint (or `:ordered-subtasks`) of a method or of the initial task network is contradicted by the order of the primitive steps below the two subtasks."),
    ("H921", E, "method precondition violated", "A method's precondition holds in no state where the method can be applied: after everything ordered before the task and before its first primitive step (PANDA semantics)."),
    ("H922", E, "decomposition without root", "The plan has decomposition lines but no `root` line, so the refinement cannot be checked."),
    ("H924", E, "method constraint violated", "The objects bound to a method's (or the initial network's) variables contradict its `:constraints` (`(= ...)`, `(not (= ...))`, `(sortof ?x - T)`)."),
    ("H923", INFO, "rest of plan not simulated", "Simulation stopped at the first step that could not be executed; later steps, the goal and the method preconditions that depend on later states were not checked."),
    # H930-H939: task insertion and explanation of action sequences (owner: planner/insertion, planner/explain)
    ("H930", INFO, "inserted action", "A primitive plan step that no decomposition line lists, accepted as an inserted action because the plan was checked with task insertion (`hddl.verify(..., insertion=True)`, `hddl check --plan PLAN --insert`)."),
    ("H931", E, "action sequence not explained", "The observed actions are not a refinement of the initial task network (or of any sequence of root-task instances): the message gives the longest explained prefix, the first action no decomposition can produce there, and the tasks whose methods could not continue."),
    ("H932", INFO, "action sequence explained", "The observed actions are a refinement of the initial task network (or of a sequence of root-task instances); the decomposition found is given."),
    ("H933", W, "explanation not decided", "The search for a decomposition of the observed actions ran out of its node budget or time before deciding; the longest prefix explained so far is given."),
    ("H934", E, "action sequence unreadable", "The observed actions could not be read: a plan file that does not parse, or a step that names no action of the domain or passes the wrong number of arguments."),
    ("H935", E, "root task cannot be refined", "A root task (or a task of the problem's initial network) has no method, or no method whose subtasks can all be refined into actions, so every problem starting from it is unsolvable; the related location is the H602/H603 finding that says why (from `hddl.coverage`)."),
    # H940-H949: goal problems (owner: goals)
    ("H940", E, "undeclared object in PDDL problem", "The PDDL problem's `:init` or `:goal` uses an object that is neither declared in `:objects` nor a constant of the domain."),
    ("H941", E, "malformed goal", "The PDDL problem's `:goal` is missing or is not a formula over the domain's predicates (e.g. misplaced parentheses)."),
    ("H942", E, "goal predicate unknown", "The PDDL problem's `:init` or `:goal` uses a predicate that the domain does not declare, or with another number of arguments."),
    ("H943", E, "no root tasks", "The domain has no compound task, so no goal problem can be built from it."),
    ("H944", W, "goal atom without a task", "No annotated task has an effect that unifies with this goal atom; the atom is enforced only through the problem's `:goal`."),
    ("H945", E, "PDDL problem unreadable", "The PDDL problem could not be parsed or read."),
    ("H946", W, "object declared implicitly", "The PDDL problem's `:init` or `:goal` uses an object that `:objects` never declares; with `undeclared=\"declare\"` (evaluation's default) it is declared with the most general type that fits every predicate argument it appears in, as PANDA declares such objects implicitly."),
    # H970-H979: semantic checks of a learned domain (owner: vision2htn.learning.semantic)
    ("H970", E, "demonstration not explained", "The hierarchy does not explain a demonstration's action sequence: no decomposition of a root task yields it. The message gives the longest explained prefix, the first unexplained action and the tasks that could not continue."),
    ("H971", E, "demonstration problem unsolvable", "The domain cannot solve a demonstration's problem, not even with the allowed number of inserted actions (or no goal problem can be built for it)."),
    ("H972", W, "demonstration problem undecided", "The planner found no plan for a demonstration's problem within the semantic stage's budget; the domain may be too deep or recursive without a base case."),
    ("H973", E, "problem solved only with inserted actions", "The domain solves a demonstration's problem only when primitive actions are inserted besides those its hierarchy produces; the message names each inserted action and where (task insertion)."),
    ("H975", INFO, "semantic check skipped", "A semantic check could not be made (the toolkit lacks the function, the planner failed, or its plan was rejected); it does not count for or against the domain."),
    # H950-H999: external tools (owner: validate/backends)
    ("H950", E, "pandaPIparser error", "pandaPIparser rejected the input; its message is quoted."),
    ("H951", W, "pandaPIparser message", "pandaPIparser printed a message but accepted the input."),
    ("H952", E, "pandaPIparser syntax error", "pandaPIparser could not parse the file (with the line it names)."),
    # H953-H954, H957-H958: plan verification by pandaPIparser -v (owner: issue 12, backends)
    ("H953", E, "pandaPIparser rejects the plan", "`pandaPIparser -v` printed 'Plan verification result: false'; the failed checks it printed are quoted."),
    ("H954", INFO, "pandaPIparser verdict", "The verdict of `pandaPIparser -v` on the plan (shown beside the native verifier's)."),
    ("H957", E, "verifiers disagree", "The native verifier (`hddl.verify`) and `pandaPIparser -v` reach different verdicts on the same plan: one of them is wrong, worth reporting."),
    ("H958", W, "no PANDA verdict", "`pandaPIparser -v` gave no verdict: it checks no empty plan ('No plan provided'), crashed, timed out or could not open a file; only the native verdict counts."),
    ("H955", E, "hddl_analyzer error", "HDDL-Parser's `hddl_analyzer verify` reported an error (it stops at the first one)."),
    ("H956", W, "hddl_analyzer warning", "HDDL-Parser's `hddl_analyzer verify` reported a warning."),
    ("H960", W, "external tool failed", "An external tool crashed, timed out or printed nothing usable; its findings are missing."),
    ("H961", INFO, "external tool not found", "An external tool was not found on PATH or in its environment variable, so it was skipped."),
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
