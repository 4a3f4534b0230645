"""The rule callbacks, applied inside the LALR parser: grammar rules to AST nodes.

One instance is built with the parser (once per process); the file being parsed is given by
:meth:`Builder.begin` (spans need its line index).  Declarations come out as AST nodes; the
sections of a file (``(:predicates ...)``, ``(:init ...)``) as :class:`Section` values that
:mod:`hddl.parsing.core` assembles.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .. import ast as A
from .. import codes
from ..diagnostics import Diagnostic
from ..source import Source, Span
from .lexer import Tok

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Builder", "Section"]


@dataclass(frozen=True, slots=True)
class Section:
    """A part of a declaration or a file: ``kind`` (``"parameters"``, ``"predicates"``, ...),
    its value, the span of the part and of its keyword."""

    kind: str
    value: Any
    span: Span
    keyword: Span | None = None


_new = object.__new__
_SET = tuple(Span.__dict__[f].__set__ for f in ("file", "line", "column", "end_line", "end_column", "start", "end"))


def new_span(file: str | None, line: int, column: int, end_line: int, end_column: int,
             start: int, end: int) -> Span:
    """``Span(...)`` without the frozen dataclass ``__init__`` (7 ``object.__setattr__`` calls
    by name): the slots are written through their descriptors, about twice as fast.  The
    parser builds a span per token, so this matters; the result is an ordinary ``Span``."""
    o: Span = _new(Span)
    sf, sl, sc, sel, sec, ss, se = _SET
    sf(o, file)
    sl(o, line)
    sc(o, column)
    sel(o, end_line)
    sec(o, end_column)
    ss(o, start)
    se(o, end)
    return o


def _make_spanner(source: Source) -> Callable[[int, int], Span]:
    line_starts = source._line_starts
    path = source.path
    n = len(line_starts)
    mk = new_span
    sf, sl, sc, sel, sec, ss, se = _SET

    def span(a: int, b: int) -> Span:
        la = bisect_right(line_starts, a)
        if la == n or b < line_starts[la]:
            # the common case: the region ends on the line it starts on (new_span, inlined)
            base = line_starts[la - 1]
            o: Span = _new(Span)
            sf(o, path)
            sl(o, la)
            sc(o, a - base + 1)
            sel(o, la)
            sec(o, b - base + 1)
            ss(o, a)
            se(o, b)
            return o
        lb = bisect_right(line_starts, b)
        return mk(path, la, a - line_starts[la - 1] + 1, lb, b - line_starts[lb - 1] + 1, a, b)

    return span


def maker(cls: type) -> Callable[..., Any]:
    """A constructor of the frozen, slotted AST class ``cls`` taking every field positionally,
    in declaration order: the slots are written through their descriptors instead of the
    dataclass ``__init__``'s ``object.__setattr__`` by name (about twice as fast; the parser
    builds a node per atom and per argument).  Only for classes without ``__post_init__``; the
    result is an ordinary instance, equal to ``cls(*values)``."""
    import dataclasses

    names = [f.name for f in dataclasses.fields(cls)]
    if hasattr(cls, "__post_init__") or sorted(names) != sorted(getattr(cls, "__slots__", ())):
        return cls  # pragma: no cover - not a plain frozen slotted dataclass: use it as is
    scope: dict[str, Any] = {"_new": _new, "_cls": cls}
    scope.update({f"_s{i}": cls.__dict__[n].__set__ for i, n in enumerate(names)})
    args = ", ".join(f"a{i}" for i in range(len(names)))
    body = "".join(f"    _s{i}(o, a{i})\n" for i in range(len(names)))
    exec(f"def make({args}):\n    o = _new(_cls)\n{body}    return o\n", scope)
    fn: Callable[..., Any] = scope["make"]
    fn.__doc__ = f"{cls.__name__}({', '.join(names)}), built slot by slot"
    return fn


_Var = maker(A.Var)
_Const = maker(A.Const)
_Atom = maker(A.Atom)
_Parameter = maker(A.Parameter)
_Subtask = maker(A.Subtask)
_Ordering = maker(A.Ordering)
_Not = maker(A.Not)
_And = maker(A.And)


def _number(v: str) -> int | float:
    try:
        return int(v)
    except ValueError:
        return float(v)


_NETWORK_KEYS = {
    "subtasks": False,
    "tasks": False,
    "ordered-subtasks": True,
    "ordered-tasks": True,
}


class Builder:
    """Rule callbacks of the grammar (method name = rule or alias name).

    Lark takes it as its ``transformer`` (it looks the callbacks up by name, as for a
    ``lark.Transformer``, which it is not: importing Lark is left to the parsers that need it).
    """

    def __init__(self) -> None:
        self.span: Callable[[int, int], Span] = _make_spanner(Source(""))
        self.diagnostics: list[Diagnostic] = []
        self.context: str | None = None

    def begin(self, source: Source, diagnostics: list[Diagnostic]) -> None:
        self.span = _make_spanner(source)
        self.diagnostics = diagnostics

    def __default__(self, data: Any, children: list[Any], meta: Any) -> Any:
        """A rule without a callback here (the helper rules of an untuned parser): a Lark
        ``Tree``, as ``lark.Transformer.__default__`` makes."""
        from lark import Tree

        return Tree(data, children, meta)

    # ---------------------------------------------------------------- helpers

    def _term(self, t: Tok) -> A.Term:
        if t.type == "VAR":
            return _Var(t.value, self.span(t.start_pos, t.end_pos))  # type: ignore[no-any-return]
        return _Const(t.value, self.span(t.start_pos, t.end_pos))  # type: ignore[no-any-return]

    def _terms(self, toks: list[Tok]) -> tuple[A.Term, ...]:
        span = self.span
        return tuple([
            _Var(t.value, span(t.start_pos, t.end_pos))
            if t.type == "VAR"
            else _Const(t.value, span(t.start_pos, t.end_pos))
            for t in toks
        ])

    # the flat `(name arg ...)` rules read straight from the token list by the driver's
    # shortcut (hddl/parsing/driver.py, Driver._flat): tokens k..m, m the ')'; the same nodes
    # as atom, fluent and subtask_plain below build from the tokens

    def _flat_terms(self, vals: list[str], starts: list[int], k: int, is_var: list[bool]) -> tuple[A.Term, ...]:
        span = self.span
        out: list[A.Term] = []
        x = k + 2
        for var in is_var:
            v = vals[x]
            s = starts[x]
            out.append((_Var if var else _Const)(v, span(s, s + len(v))))
            x += 1
        return tuple(out)

    def flat_atom(self, vals: list[str], starts: list[int], k: int, m: int, is_var: list[bool]) -> A.Atom:
        return _Atom(vals[k + 1], self._flat_terms(vals, starts, k, is_var), self.span(starts[k], starts[m] + 1))  # type: ignore[no-any-return]

    def flat_fluent(self, vals: list[str], starts: list[int], k: int, m: int, is_var: list[bool]) -> A.FunctionTerm:
        return A.FunctionTerm(vals[k + 1], self._flat_terms(vals, starts, k, is_var), self.span(starts[k], starts[m] + 1))

    def flat_subtask_plain(self, vals: list[str], starts: list[int], k: int, m: int, is_var: list[bool]) -> A.Subtask:
        return _Subtask(vals[k + 1], self._flat_terms(vals, starts, k, is_var), None, self.span(starts[k], starts[m] + 1))  # type: ignore[no-any-return]

    def _outer(self, c: list[Any]) -> Span:
        return self.span(c[0].start_pos, c[-1].end_pos)

    def _tokspan(self, t: Tok) -> Span:
        return self.span(t.start_pos, t.end_pos)

    def _error(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self.diagnostics.append(codes.make(code, message, span, hint=hint, context=self.context))

    # ---------------------------------------------------------------- terms and typed lists

    def either(self, c: list[Any]) -> A.Either:
        return A.Either(tuple(t.value for t in c[2:-1]), self._outer(c))

    @staticmethod
    def _type(t: Any) -> A.TypeRef:
        return t if isinstance(t, A.Either) else t.value

    def var_group(self, c: list[Any]) -> list[A.Parameter]:
        ty = self._type(c[-1])
        span = self.span
        return [_Parameter(t.value, ty, span(t.start_pos, t.end_pos)) for t in c[:-2]]

    name_group = var_group

    def typed_vars(self, c: list[Any]) -> tuple[A.Parameter, ...]:
        out: list[A.Parameter] = []
        span = self.span
        for x in c:
            if type(x) is list:
                out.extend(x)
            else:
                out.append(_Parameter(x.value, None, span(x.start_pos, x.end_pos)))
        return tuple(out)

    typed_names = typed_vars

    # ---------------------------------------------------------------- formulas

    def atom(self, c: list[Any]) -> A.Atom:
        return _Atom(c[1].value, self._terms(c[2:-1]), self.span(c[0].start_pos, c[-1].end_pos))  # type: ignore[no-any-return]

    def fluent(self, c: list[Any]) -> A.FunctionTerm:
        return A.FunctionTerm(c[1].value, self._terms(c[2:-1]), self._outer(c))

    def empty_and(self, c: list[Any]) -> A.And:
        return A.And((), self._outer(c))

    def and_(self, c: list[Any]) -> A.And:
        return _And(tuple(c[2:-1]), self.span(c[0].start_pos, c[-1].end_pos))  # type: ignore[no-any-return]

    def or_(self, c: list[Any]) -> A.Or:
        return A.Or(tuple(c[2:-1]), self._outer(c))

    def not_(self, c: list[Any]) -> A.Not:
        return _Not(c[2], self.span(c[0].start_pos, c[-1].end_pos))  # type: ignore[no-any-return]

    def imply(self, c: list[Any]) -> A.Imply:
        return A.Imply(c[2], c[3], self._outer(c))

    def exists(self, c: list[Any]) -> A.Exists:
        return A.Exists(c[3], c[5], self._outer(c))

    def forall(self, c: list[Any]) -> A.Forall:
        return A.Forall(c[3], c[5], self._outer(c))

    def when(self, c: list[Any]) -> A.When:
        return A.When(c[2], c[3], self._outer(c))

    def equals(self, c: list[Any]) -> A.Equals:
        return A.Equals(self._term(c[2]), self._term(c[3]), self._outer(c))

    def comparison(self, c: list[Any]) -> A.Comparison:
        return A.Comparison(c[1].value, c[2], c[3], self._outer(c))

    def comparison_eq(self, c: list[Any]) -> A.Comparison:
        return A.Comparison("=", c[2], c[3], self._outer(c))

    def sortof(self, c: list[Any]) -> A.Atom:
        # `(sortof ?x - T)` (IPC 2020 feature tests): a constraint that ?x is of type T,
        # kept as the atom (sortof ?x T)
        var, typ = c[2], c[-2]
        return A.Atom(c[1].value, (self._term(var), self._term(typ)), self._outer(c))

    def assign(self, c: list[Any]) -> A.Increase:
        return A.Increase(c[2], c[3], c[1].value.lower(), self._outer(c))

    def number(self, c: list[Any]) -> A.Number:
        t = c[0]
        return A.Number(_number(t.value), self._tokspan(t))

    def binary(self, c: list[Any]) -> A.BinaryOp:
        return A.BinaryOp(c[1].value, c[2], c[3], self._outer(c))

    def _first(self, c: list[Any]) -> Any:
        return c[0]

    comp_op = bin_op = assign_op = define_kind = optimization = _first
    subtasks_key = ordering_key = constraints_key = _first

    # ---------------------------------------------------------------- declarations

    def parameters(self, c: list[Any]) -> Section:
        return Section("parameters", c[2], self.span(c[0].start_pos, c[-1].end_pos), self._tokspan(c[0]))

    def precondition(self, c: list[Any]) -> Section:
        return Section("precondition", c[1], self.span(c[0].start_pos, _end(c[1])), self._tokspan(c[0]))

    def effect(self, c: list[Any]) -> Section:
        return Section("effect", c[1], self.span(c[0].start_pos, _end(c[1])), self._tokspan(c[0]))

    def predicate_decl(self, c: list[Any]) -> A.Predicate:
        return A.Predicate(c[1].value, c[2], self._outer(c))

    def function_decl(self, c: list[Any]) -> A.FunctionDecl:
        return A.FunctionDecl(c[1].value, c[2], None, self._outer(c))

    def function_group(self, c: list[Any]) -> list[A.FunctionDecl]:
        if len(c) >= 2 and isinstance(c[-1], Tok) and isinstance(c[-2], Tok):
            ty = c[-1].value
            return [A.FunctionDecl(f.name, f.parameters, ty, f.span) for f in c[:-2]]
        return list(c)

    def task_def(self, c: list[Any]) -> A.Task:
        name = c[2].value
        self.context = f"task {name}"
        parts = self._parts(c[3:-1], f"task {name}")
        params = parts.get("parameters")
        pre = parts.get("precondition")
        eff = parts.get("effect")
        return A.Task(
            name,
            params.value if params else (),
            pre.value if pre else None,
            eff.value if eff else None,
            self._outer(c),
        )

    def action_def(self, c: list[Any]) -> A.Action:
        name = c[2].value
        self.context = f"action {name}"
        parts = self._parts(c[3:-1], f"action {name}")
        params = parts.get("parameters")
        pre = parts.get("precondition")
        eff = parts.get("effect")
        return A.Action(
            name,
            params.value if params else (),
            pre.value if pre else None,
            eff.value if eff else None,
            self._outer(c),
        )

    def _parts(self, items: list[Section], owner: str) -> dict[str, Section]:
        parts: dict[str, Section] = {}
        for s in items:
            if s.kind in parts:
                self._error(
                    "H010",
                    f"duplicate :{s.kind} in {owner}; the first one is used",
                    s.keyword or s.span,
                )
                continue
            parts[s.kind] = s
        return parts

    def method_head(self, c: list[Any]) -> Section:
        return Section(
            "task", (c[2].value, self._terms(c[3:-1])), self.span(c[0].start_pos, c[-1].end_pos),
            self._tokspan(c[0]),
        )

    def method_def(self, c: list[Any]) -> A.Method:
        name = c[2].value
        owner = f"method {name}"
        self.context = owner
        parts = self._parts([x for x in c[3:-1] if x.kind != "network"], owner)
        network = self._network([x for x in c[3:-1] if x.kind == "network"], owner, self._outer(c))
        params = parts.get("parameters")
        head = parts["task"]
        pre = parts.get("precondition")
        task, args = head.value
        return A.Method(
            name,
            params.value if params else (),
            task,
            args,
            network,
            pre.value if pre else None,
            self._outer(c),
            (),
            head.span,
        )

    def _network(self, items: list[Section], owner: str, span: Span) -> A.TaskNetwork:
        subtasks: tuple[A.Subtask, ...] = ()
        ordering: tuple[A.Ordering, ...] = ()
        constraints: A.Formula | None = None
        ordered = False
        links: tuple[A.CausalLink, ...] = ()
        seen: set[str] = set()
        first: Span | None = None
        for s in items:
            kind, value = s.value
            if first is None:
                first = s.span
            if kind in seen:
                self._error("H010", f"duplicate :{kind} in {owner}; the first one is used", s.keyword)
                continue
            seen.add(kind)
            if kind == "subtasks":
                key, subtasks = value
                # a keyword recovered from a typo (":ordered-subtasks:") keeps its spelling
                ordered = _NETWORK_KEYS.get(key, key.lstrip(":").startswith("ordered"))
            elif kind == "ordering":
                ordering = value
            elif kind == "causallinks":
                links = value
            else:
                constraints = value
        net_span = span if first is None else self.span(first.start, items[-1].span.end)
        return A.TaskNetwork(subtasks, ordering, constraints, ordered, net_span, links)

    # ---------------------------------------------------------------- task networks

    def subtasks(self, c: list[Any]) -> Section:
        key = c[0].value.lower().lstrip(":")
        return Section(
            "network",
            ("subtasks", (key, tuple(c[1]))),
            self.span(c[0].start_pos, _end_list(c[1], c[0])),
            self._tokspan(c[0]),
        )

    def ordering(self, c: list[Any]) -> Section:
        return Section(
            "network",
            ("ordering", tuple(c[1])),
            self.span(c[0].start_pos, _end_list(c[1], c[0])),
            self._tokspan(c[0]),
        )

    def constraints(self, c: list[Any]) -> Section:
        return Section(
            "network", ("constraints", c[1]), self.span(c[0].start_pos, _end(c[1])), self._tokspan(c[0])
        )

    def causal_links(self, c: list[Any]) -> Section:
        return Section(
            "network",
            ("causallinks", tuple(c[1])),
            self.span(c[0].start_pos, _end_list(c[1], c[0])),
            self._tokspan(c[0]),
        )

    def causal_link(self, c: list[Any]) -> A.CausalLink:
        return A.CausalLink(c[1].value, c[2], c[3].value, self._outer(c))

    def empty_list(self, c: list[Any]) -> _Items:
        return _Items([], c[-1].end_pos)

    def one(self, c: list[Any]) -> _Items:
        return _Items([c[0]], c[0].span.end)

    def many(self, c: list[Any]) -> _Items:
        return _Items(c[2:-1], c[-1].end_pos)

    def subtask_plain(self, c: list[Any]) -> A.Subtask:
        return _Subtask(c[1].value, self._terms(c[2:-1]), None, self._outer(c))  # type: ignore[no-any-return]

    def subtask_named(self, c: list[Any]) -> A.Subtask:
        return _Subtask(c[3].value, self._terms(c[4:-2]), c[1].value, self._outer(c))  # type: ignore[no-any-return]

    def order_lt(self, c: list[Any]) -> A.Ordering:
        return _Ordering(c[2].value, c[3].value, self._outer(c))  # type: ignore[no-any-return]

    def order_gt(self, c: list[Any]) -> A.Ordering:
        return _Ordering(c[3].value, c[2].value, self._outer(c))  # type: ignore[no-any-return]

    # ---------------------------------------------------------------- sections of a file

    def define_head(self, c: list[Any]) -> Section:
        return Section("define", (c[3].value.lower(), c[4].value), self._outer(c), self._tokspan(c[1]))

    def requirement(self, c: list[Any]) -> str:
        return str(c[0].value)

    def requirements(self, c: list[Any]) -> Section:
        return Section("requirements", tuple(c[2:-1]), self._outer(c), self._tokspan(c[1]))

    def types(self, c: list[Any]) -> Section:
        decls = tuple(A.TypeDecl(p.name, p.type, p.span) for p in c[2])
        return Section("types", decls, self._outer(c), self._tokspan(c[1]))

    def constants(self, c: list[Any]) -> Section:
        return Section("constants", c[2], self._outer(c), self._tokspan(c[1]))

    def objects(self, c: list[Any]) -> Section:
        return Section("objects", c[2], self._outer(c), self._tokspan(c[1]))

    def predicates(self, c: list[Any]) -> Section:
        return Section("predicates", tuple(c[2:-1]), self._outer(c), self._tokspan(c[1]))

    def functions(self, c: list[Any]) -> Section:
        out: list[A.FunctionDecl] = []
        for g in c[2:-1]:
            out.extend(g)
        return Section("functions", tuple(out), self._outer(c), self._tokspan(c[1]))

    def problem_domain(self, c: list[Any]) -> Section:
        return Section("domain", c[2].value, self._outer(c), self._tokspan(c[1]))

    def htn(self, c: list[Any]) -> Section:
        self.context = "htn"
        items = c[2:-1]
        params: tuple[A.Parameter, ...] = ()
        if items and items[0].kind == "parameters":
            params = items[0].value
            items = items[1:]
        span = self._outer(c)
        network = self._network(items, ":htn", span)
        return Section("htn", A.InitialNetwork(params, network, span), span, self._tokspan(c[1]))

    def init(self, c: list[Any]) -> Section:
        return Section("init", tuple(c[2:-1]), self._outer(c), self._tokspan(c[1]))

    def init_assign(self, c: list[Any]) -> A.NumericAssign:
        return A.NumericAssign(c[2], c[3], self._outer(c))

    def goal(self, c: list[Any]) -> Section:
        return Section("goal", c[2], self._outer(c), self._tokspan(c[1]))

    def metric(self, c: list[Any]) -> Section:
        span = self._outer(c)
        return Section("metric", A.Metric(c[2].value.lower(), c[3], span), span, self._tokspan(c[1]))

    def problem_constraints(self, c: list[Any]) -> Section:
        return Section("constraints", c[2], self._outer(c), self._tokspan(c[1]))

    # whole files (start rule `file`): the sections are assembled by the caller
    def domain(self, c: list[Any]) -> tuple[str, Any]:
        return ("domain", c)

    def problem(self, c: list[Any]) -> tuple[str, Any]:
        return ("problem", c)

    def task_file(self, c: list[Any]) -> tuple[str, Any]:
        return ("tasks", c)

    def file(self, c: list[Any]) -> Any:
        return c[0]


@dataclass(slots=True)
class _Items:
    """A list of subtasks or orderings with the end offset of its text."""

    items: list[Any]
    end: int

    def __iter__(self) -> Any:
        return iter(self.items)


def _end(node: Any) -> int:
    span = getattr(node, "span", None)
    return span.end if span is not None else 0


def _end_list(items: Any, key: Tok) -> int:
    if isinstance(items, _Items):
        return items.end
    return key.end_pos
