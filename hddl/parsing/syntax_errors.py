"""Syntax errors in words: what Lark's driver raised at a form that does not parse, reported
as a diagnostic that names what was found, what was expected there (in words, not terminal
names) and, where a typical mistake matches, a hint.

Only a form with an error comes here (Lark's driver parses it again to raise the
``UnexpectedToken`` with its parser state), so this module imports Lark freely.
"""

from __future__ import annotations

import difflib
from bisect import bisect_left
from typing import TYPE_CHECKING, Any

from lark import Lark
from lark.exceptions import UnexpectedToken

from ..source import Source
from .lexer import Block, Tok, tokenize
from .limits import Stop
from .reader import _ITEM_RULE, TOP_LEVEL

if TYPE_CHECKING:  # pragma: no cover
    from .reader import _Reader
    from .transform import Builder

__all__ = ["example_label", "expected_words", "syntax_error"]

# ------------------------------------------------------------------------------ words for errors

_TERMINAL_WORDS = {
    "LPAR": "'('",
    "RPAR": "')'",
    "NAME": "a name",
    "VAR": "a variable (?x)",
    "NUMBER": "a number",
    "KEYWORD": "a requirement flag (:typing)",
    "$END": "the end of the text",
}


def _terminal_word(name: str, lark: Lark) -> str:
    w = _TERMINAL_WORDS.get(name)
    if w is not None:
        return w
    for t in lark.terminals:
        if t.name == name:
            return f"'{t.pattern.value}'"
    return name.lower()


def _token_word(tok: Any) -> str:
    t = tok.type
    if t == "$END":
        return "the end of the form"
    v = tok.value
    if t in ("LPAR", "RPAR"):
        return f"'{v}'"
    if t == "VAR":
        return f"variable '{v}'"
    if t == "NAME":
        return f"name '{v}'"
    if t == "NUMBER":
        return f"number '{v}'"
    return f"'{v}'"


#: what a NAME is, by the nearest keyword before it
_NAME_ROLE = {
    ":predicates": "a predicate name",
    ":precondition": "a predicate name",
    ":effect": "a predicate name",
    ":goal": "a predicate name",
    ":init": "a predicate name",
    "and": "a predicate name",
    "or": "a predicate name",
    "not": "a predicate name",
    ":task": "a task name",
    ":action": "an action name",
    ":method": "a method name",
    ":subtasks": "a task name or a subtask id",
    ":tasks": "a task name or a subtask id",
    ":ordered-subtasks": "a task name",
    ":ordered-tasks": "a task name",
    ":ordering": "a subtask id",
    ":types": "a type name",
    ":objects": "an object name",
    ":constants": "a constant name",
    ":domain": "the domain's name",
    "-": "a type name",
    "<": "a subtask id",
    ">": "a subtask id",
    "define": "'domain', 'problem' or 'tasks'",
}



# ------------------------------------------------------------------------------ the diagnostic


def syntax_error(r: _Reader, e: UnexpectedToken, block: Block, start: str, context: str | None) -> None:
    """Report the syntax error ``e`` of Lark's driver in ``block`` (parsed with rule ``start``):
    H001, H005 (a keyword out of place) or H008 (not a top-level form), with the expected
    tokens in words and a hint."""
    tok = e.token
    if isinstance(tok, Tok):
        k = bisect_left(r.tokens.starts, tok.start_pos, block.lo, block.hi)
        if k < block.hi and r.tokens.starts[k] != tok.start_pos:
            k = block.hi
    else:
        k = block.hi
    r.last_error = k
    if tok.type == "$END" or k >= block.hi:
        # the synthetic ')' or the end of the form: point just after the last token
        k = block.hi
        span = r.span_of(block.hi - 1) if block.hi > block.lo else r.span_of(block.lo)
        if block.hi > block.lo:
            end = span.end
            span = r.source.span(end, end)
    else:
        span = r.span_of(k)
    expected = sorted(_accepts(e))
    words = expected_words(r, expected, k, block)
    got = _token_word(tok)
    hint: str | None = None
    code = "H001"
    if tok.type == "KEYWORD" or (isinstance(tok, Tok) and tok.value[:1] == ":" and tok.type not in expected):
        code = "H005"
        options = [
            lark_terminal_value(r.lark, x) for x in expected if lark_terminal_value(r.lark, x)[:1] == ":"
        ]
        if start in _ITEM_RULE.values() and k == block.lo + 1:
            code = "H008"
            kind = next(kk for kk, rr in _ITEM_RULE.items() if rr == start)
            options = list(TOP_LEVEL[kind])
            allowed = ", ".join(options)
            msg = (
                f"'{tok.value}' is not a top-level form of a {kind} file; "
                f"expected one of {allowed}"
            )
        else:
            msg = f"unexpected {got}; expected {words}"
        written = tok.value.lower()
        close = [o for o in options if len(written) > 2 and o.startswith(written)][:1] or \
            difflib.get_close_matches(written, options, n=1, cutoff=0.6)
        if close:
            hint = f"did you mean '{close[0]}'?"
        r.add(code, msg, span, hint=hint, context=context)
        return
    if tok.type == "$END":
        msg = f"unexpected end of the form; expected {words}"
    else:
        msg = f"unexpected {got}; expected {words}"
    prev = r.tokens.values[k - 1] if block.lo < k <= block.hi else ""
    lexer = r.lexer
    if prev and lexer.base_type(prev) in lexer.word_keywords and k - 2 >= block.lo \
            and r.tokens.values[k - 2] == "(":
        hint = f"'{prev}' cannot appear here, so it was read as a name"
    if hint is None:
        hint = example_label(e, start, r.lark, r.builder)
    r.add(code, msg, span, hint=hint, context=context)


def lark_terminal_value(lark: Lark, name: str) -> str:
    for t in lark.terminals:
        if t.name == name:
            return str(t.pattern.value)
    return ""


def expected_words(r: _Reader, expected: list[str], k: int, block: Block) -> str:
    words: list[str] = []
    for name in expected:
        if name == "NAME":
            words.append(name_role(r, k, block))
        else:
            words.append(_terminal_word(name, r.lark))
    # keywords first in a stable order, then the rest
    words = sorted(dict.fromkeys(words), key=lambda w: (w.startswith("a") or w.startswith("the"), w))
    if len(words) > 6:
        words = [*words[:6], "..."]
    if not words:  # only the end: the form was complete before this token
        return "the end of the form"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def name_role(r: _Reader, k: int, block: Block) -> str:
    v = r.tokens.values
    for i in range(min(k, len(v)) - 1, block.lo - 1, -1):
        role = _NAME_ROLE.get(v[i].lower())
        # a '-' makes the next name a type, not the names after that type
        if role is not None and (v[i] != "-" or i == k - 1):
            return role
    return "a name"


# ------------------------------------------------------------------------------ hints from examples


#: typical mistakes, by the start rule of the form they occur in: Lark's ``match_examples``
#: finds the one whose parser state (and accepted tokens) match an error; its label is the hint
_EXAMPLES: dict[str, dict[str, list[str]]] = {
    "domain_item": {
        "a predicate is declared as (name ?x - type ...)": ["(:predicates (?x))", "(:predicates (p) ?x)"],
        "the parameters are a list in parentheses: :parameters (?x - type ...)": [
            "(:action a :parameters ?x)", "(:task t :parameters ?x)", "(:method m :parameters ?x)",
        ],
        "a method gives its task as :task (task-name ?args ...) after :parameters": [
            "(:method m :parameters (?x) :subtasks ())", "(:method m :parameters (?x) :precondition ())",
        ],
        "a subtask is (id (task ?args ...)) or (task ?args ...)": [
            "(:method m :parameters () :task (t) :subtasks (and ((t1))))",
            "(:method m :parameters () :task (t) :subtasks (and (t1 (t2 ?x) ?y)))",
        ],
        "an ordering is (< id1 id2), several in (and ...)": [
            "(:method m :parameters () :task (t) :subtasks () :ordering (and (t1 t2)))",
            "(:method m :parameters () :task (t) :subtasks () :ordering (t1 t2))",
        ],
        "a typed list is ?x ?y - type: a '-' must be followed by one type": [
            "(:action a :parameters (?x - ))", "(:action a :parameters (?x - - t))", "(:types a - )",
        ],
        "an atom is (predicate ?args ...): a predicate name comes first": [
            "(:action a :precondition (?x))", "(:action a :effect (?x))", "(:action a :precondition (and (?x)))",
        ],
        "the parts of an action are :parameters, :precondition and :effect": [
            "(:action a foo)", "(:action a :parameters () foo)",
        ],
    },
    "problem_item": {
        "an initial fact is (predicate object ...) with no variables": ["(:init (?x))", "(:init ((p)))"],
        "objects are listed as o1 o2 - type": ["(:objects ?x)", "(:objects a - )"],
        "the initial task network lists subtasks: (:htn :subtasks (and (task0 (t o1)) ...))": [
            "(:htn (t))", "(:htn :parameters () (t))",
        ],
    },
}
_EXAMPLE_CACHE: dict[tuple[str, int, int, str], str | None] = {}


def example_label(e: UnexpectedToken, start: str, lark: Lark, builder: Builder) -> str | None:
    """The label of the example mistake that matches error ``e`` (``None`` if none does)."""
    examples = _EXAMPLES.get(start)
    state = getattr(e, "state", None)
    if not examples or state is None:
        return None
    key = (start, len(state.state_stack), state.position, str(e.token.type))
    if key in _EXAMPLE_CACHE:
        return _EXAMPLE_CACHE[key]
    _builder = builder

    def parse_example(text: str) -> Any:
        src = Source(text, "<example>")
        toks = tokenize(text)
        block = Block(toks, 0, len(toks.values))
        saved = (_builder.span, _builder.diagnostics)
        _builder.begin(src, [])
        try:
            return lark.parse(block, start=start)  # type: ignore[arg-type]
        finally:
            _builder.span, _builder.diagnostics = saved

    try:
        label = e.match_examples(parse_example, examples, token_type_match_fallback=True)
    except Stop:
        raise  # a limit of the run
    except Exception:  # pragma: no cover - a broken example must not hide the real error
        label = None
    _EXAMPLE_CACHE[key] = label
    return label


def _accepts(e: UnexpectedToken) -> set[str]:
    """The terminals the parser accepts at the error: Lark's ``accepts()`` (it simulates the
    reductions, so it is exact where LALR merged states make ``expected`` too wide)."""
    ip = getattr(e, "interactive_parser", None)
    if ip is not None:
        try:
            got = {t for t in ip.accepts() if t != "$END"}
            if got:
                return got
        except Stop:
            raise  # a limit of the run
        except Exception:  # pragma: no cover - fall back to the table's view
            pass
    return set(e.expected)

