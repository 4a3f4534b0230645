"""The LALR tables as plain data: what the integer driver runs on, kept between processes.

Lark builds the LALR automaton of ``grammars/hddl.lark``; :meth:`Tables.from_lark` takes from it
what :class:`hddl.parsing.driver.Driver` needs — the actions of every state keyed by small
integers, each rule's length, nonterminal and callback, the start and end states, the grammar's
keywords — as lists, dicts, strings and numbers.  A rule's callback is described, not stored: the
:class:`~hddl.parsing.transform.Builder` method Lark looks up by name, Lark's wrappers around it
(``ExpandSingleChild``, ``ChildFilterLALR_NoPlaceholders`` with its child indices) and the list
helpers of the tuning (:class:`Seq`, :func:`append`, :func:`same`, :func:`generic`); the child
filters are compiled into one code object.  :meth:`Tables.callbacks` rebuilds the same callables
around a builder, so a process whose tables come from the cache (:func:`load`) parses valid input
without importing Lark; Lark is loaded only for a form with an error (its driver says why) or when
the cache is cold.

The cache file (``tables-*.marshal`` beside Lark's own cache, see :mod:`hddl.parsing.cache`) is a
``marshal`` of the data under an identity — this module's format, the Python and ``marshal``
versions, the Lark version, the builder's callback names, a checksum of the code that makes the
tables and the grammar text itself — and a CRC of the data: a file of another grammar, Lark,
Python or hddl is not read, and one that is corrupt, truncated or of an unknown shape is rebuilt.
"""

from __future__ import annotations

import marshal
import os
import sys
from collections.abc import Callable
from types import CodeType
from typing import Any

__all__ = ["FORMAT", "Seq", "Tables", "Unstorable", "append", "generic", "identity", "same"]

#: bumped when what is stored changes shape or meaning
FORMAT = "hddl-tables-1"


class Unstorable(Exception):
    """The tables hold a callback that is not described as data (a Lark of a new shape)."""


# ------------------------------------------------------------------------------ list helpers
# what the tuning (hddl.parsing.lark_build.tune) puts in place of Lark's trees for the helper
# rules that are inlined into their parent (``x*``, ``_names``)


class Seq:
    """What an inlined list rule (``x*``, ``_names``) gives its parent: just ``children``."""

    __slots__ = ("children",)

    def __init__(self, children: list[Any]) -> None:
        self.children = children


def append(c: list[Any]) -> Any:
    seq = c[0]
    seq.children.append(c[1])
    return seq


def same(c: list[Any]) -> Any:
    return c[0]


def generic(inc: list[tuple[int, bool]]) -> Callable[[list[Any]], Seq]:
    """The inlined rule that keeps children ``inc`` (index, expand) as a :class:`Seq`."""

    def cb(c: list[Any]) -> Seq:
        out: list[Any] = []
        for i, expand in inc:
            if expand:
                out.extend(c[i].children)
            else:
                out.append(c[i])
        return Seq(out)

    cb.to_include = list(inc)  # type: ignore[attr-defined]  # read back by Tables.from_lark
    return cb


# ------------------------------------------------------------------------------ the tables

#: a rule's callback as data: ("m", name) the builder's method, ("d", name) its __default__,
#: ("x1", spec) Lark's ExpandSingleChild, ("f", n, [[index, expand], ...], spec) Lark's child
#: filter (compiled as function n), ("seq",), ("append",), ("same",), ("gen", [[i, e], ...]),
#: ("raw", i) a callable of another shape (not storable)
Spec = tuple[Any, ...]
_KINDS = frozenset({"m", "d", "x1", "f", "seq", "append", "same", "gen", "raw"})


class Tables:
    """One LALR automaton with integer symbols: ``act[state][symbol]`` is the next state
    (``>= 0``, a shift or goto) or ``-1 - rule`` (a reduction); ``rules[r]`` is (length,
    nonterminal id, callback name, helper of an inlined list, callback :data:`Spec`)."""

    __slots__ = ("act", "code", "end_states", "keywords", "raw", "rules", "start_states", "symbols")

    def __init__(self, symbols: list[str], act: list[dict[int, int]],
                 rules: list[tuple[int, int, str, bool, Spec]], start_states: dict[str, int],
                 end_states: dict[str, int], keywords: dict[str, str],
                 code: CodeType | None = None, raw: list[Any] | None = None) -> None:
        self.symbols = symbols
        self.act = act
        self.rules = rules
        self.start_states = start_states
        self.end_states = end_states
        self.keywords = keywords
        self.raw: list[Any] = raw or []
        self.code = code if code is not None else compile(_filter_source(rules), "<hddl.parsing.tables: child filters>", "exec")

    # ---------------------------------------------------------------- from Lark

    @classmethod
    def from_lark(cls, lark: Any, builder: Any) -> Tables:
        """The tables of a Lark LALR parser (tuned or not) whose transformer is ``builder``."""
        parser = lark.parser.parser.parser
        table = parser.parse_table
        callbacks = parser.callbacks
        from lark.parsers.lalr_analysis import Shift

        symbols: dict[str, int] = {}
        for acts in table.states.values():
            for sym in acts:
                symbols.setdefault(str(sym), len(symbols))
        rule_ids: dict[int, int] = {}
        rules: list[tuple[int, int, str, bool, Spec]] = []
        raw: list[Any] = []
        filters = [0]
        act: list[dict[int, int]] = [{} for _ in range(max(table.states) + 1)]
        for state, acts in table.states.items():
            row = act[state]
            for sym, (action, arg) in acts.items():
                if action is Shift:
                    row[symbols[str(sym)]] = arg
                    continue
                r = rule_ids.get(id(arg))
                if r is None:
                    r = rule_ids[id(arg)] = len(rules)
                    origin = str(arg.origin.name)
                    if origin not in symbols:  # pragma: no cover - a rule with no goto
                        symbols[origin] = len(symbols)
                    looked_up = str(arg.alias or arg.options.template_source or origin)
                    spec = _spec(callbacks[arg], looked_up, builder, raw, filters)
                    helper = origin.startswith("__") and ("_star" in origin or "_plus" in origin)
                    rules.append((len(arg.expansion), symbols[origin], str(arg.alias or origin), helper, spec))
                row[symbols[str(sym)]] = -1 - r
        names = [""] * len(symbols)
        for s, i in symbols.items():
            names[i] = s
        return cls(names, act, rules, {str(k): v for k, v in table.start_states.items()},
                   {str(k): v for k, v in table.end_states.items()},
                   dict(lark.parser.lexer.keywords), raw=raw)

    # ---------------------------------------------------------------- the callbacks

    def callbacks(self, builder: Any) -> list[Callable[[list[Any]], Any] | None]:
        """Each rule's callback as the driver calls it, around ``builder``: ``None`` for a
        one-child rule that passes its child up (Lark's ``ExpandSingleChild`` of a ``?rule``,
        :func:`same`, the builder's ``_first``)."""
        ns: dict[str, Any] = {}
        exec(self.code, ns)
        out: list[Callable[[list[Any]], Any] | None] = []
        for size, _nt, _name, _helper, spec in self.rules:
            out.append(None if self._passes_child(spec, size, builder) else self._make(spec, builder, ns))
        return out

    def _passes_child(self, spec: Spec, size: int, builder: Any) -> bool:
        if size != 1:
            return False
        kind = spec[0]
        if kind in ("x1", "same"):
            return True
        if kind == "m":
            return getattr(getattr(builder, spec[1]), "__name__", "") in ("_same", "_first")
        if kind == "raw":
            cb = self.raw[spec[1]]
            return type(cb).__name__ == "ExpandSingleChild" or getattr(cb, "__name__", "") in ("_same", "_first")
        return False

    def _make(self, spec: Spec, builder: Any, ns: dict[str, Any]) -> Callable[[list[Any]], Any]:
        kind = spec[0]
        if kind == "m":
            fn: Callable[[list[Any]], Any] = getattr(builder, spec[1])
            return fn
        if kind == "d":
            default, name = builder.__default__, spec[1]
            return lambda c: default(name, c, None)
        if kind == "x1":
            inner = self._make(spec[1], builder, ns)
            return lambda c: c[0] if len(c) == 1 else inner(c)
        if kind == "f":
            ns[f"nb{spec[1]}"] = self._make(spec[3], builder, ns)
            made: Callable[[list[Any]], Any] = ns[f"f{spec[1]}"]
            return made
        if kind == "seq":
            return Seq
        if kind == "append":
            return append
        if kind == "same":
            return same
        if kind == "gen":
            return generic([(int(i), bool(e)) for i, e in spec[1]])
        if kind == "raw":
            got: Callable[[list[Any]], Any] = self.raw[spec[1]]
            return got
        raise ValueError(f"unknown callback kind {kind!r}")

    # ---------------------------------------------------------------- as data

    def data(self) -> bytes:
        """The tables as ``marshal`` bytes (:class:`Unstorable` when a callback is not data)."""
        if self.raw:
            raise Unstorable(f"{len(self.raw)} callback(s) of a shape not described as data")
        return marshal.dumps((FORMAT, self.symbols, self.act, self.rules, self.start_states,
                              self.end_states, self.keywords, self.code))

    @classmethod
    def from_data(cls, data: bytes) -> Tables:
        """The tables stored by :meth:`data`; ``ValueError`` (or another exception) for
        bytes that are not such tables."""
        got = marshal.loads(data)
        if not (isinstance(got, tuple) and len(got) == 8 and got[0] == FORMAT):
            raise ValueError("not hddl parser tables")
        _f, symbols, act, rules, start_states, end_states, keywords, code = got
        if not (isinstance(symbols, list) and all(isinstance(s, str) for s in symbols)
                and isinstance(act, list) and all(isinstance(row, dict) for row in act)
                and isinstance(rules, list) and isinstance(start_states, dict)
                and isinstance(end_states, dict) and isinstance(keywords, dict)
                and isinstance(code, CodeType)):
            raise ValueError("malformed hddl parser tables")
        n_sym, n_rules, n_states = len(symbols), len(rules), len(act)
        for row in act:
            for sym, code_ in row.items():
                if not (type(sym) is int and 0 <= sym < n_sym and type(code_) is int
                        and -n_rules <= code_ < n_states):
                    raise ValueError("malformed parse action")
        for rule in rules:
            if not (isinstance(rule, tuple) and len(rule) == 5 and type(rule[0]) is int
                    and type(rule[1]) is int and 0 <= rule[1] < n_sym and isinstance(rule[2], str)
                    and type(rule[3]) is bool and _valid_spec(rule[4])):
                raise ValueError("malformed rule")
        for states in (start_states, end_states):
            for k, v in states.items():
                if not (isinstance(k, str) and type(v) is int and 0 <= v < n_states):
                    raise ValueError("malformed start or end state")
        return cls(symbols, act, rules, start_states, end_states, keywords, code=code)


def _valid_spec(spec: Any) -> bool:
    if not (isinstance(spec, tuple) and spec and spec[0] in _KINDS) or spec[0] == "raw":
        return False
    kind = spec[0]
    if kind in ("m", "d"):
        return len(spec) == 2 and isinstance(spec[1], str)
    if kind == "x1":
        return len(spec) == 2 and _valid_spec(spec[1])
    if kind == "f":
        return len(spec) == 4 and type(spec[1]) is int and _valid_include(spec[2]) and _valid_spec(spec[3])
    if kind == "gen":
        return len(spec) == 2 and _valid_include(spec[1])
    return len(spec) == 1


def _valid_include(inc: Any) -> bool:
    return isinstance(inc, list) and all(
        isinstance(x, list) and len(x) == 2 and type(x[0]) is int and type(x[1]) is bool for x in inc
    )


def _spec(cb: Any, name: str, builder: Any, raw: list[Any], filters: list[int]) -> Spec:
    """The description of Lark's callback ``cb`` of a rule whose callback name is ``name``."""
    kind = type(cb).__name__
    if kind == "ExpandSingleChild" and hasattr(cb, "node_builder"):
        return ("x1", _spec(cb.node_builder, name, builder, raw, filters))
    if kind == "ChildFilterLALR_NoPlaceholders":
        inc = getattr(cb, "to_include", None)
        if isinstance(inc, list) and all(isinstance(x, tuple) and len(x) == 2 for x in inc):
            n = filters[0]
            filters[0] += 1
            pairs = [[int(i), bool(e)] for i, e in inc]
            return ("f", n, pairs, _spec(cb.node_builder, name, builder, raw, filters))
    if cb is Seq:
        return ("seq",)
    if cb is append:
        return ("append",)
    if cb is same:
        return ("same",)
    if getattr(cb, "__qualname__", "") == "generic.<locals>.cb":
        return ("gen", [[int(i), bool(e)] for i, e in cb.to_include])
    from functools import partial

    if (isinstance(cb, partial) and cb.args == (name,) and not cb.keywords
            and getattr(cb.func, "__name__", "") == "default_callback" and hasattr(builder, "__default__")):
        return ("d", name)
    if getattr(cb, "__self__", None) is builder and getattr(builder, name, None) == cb:
        return ("m", name)
    raw.append(cb)
    return ("raw", len(raw) - 1)


def _filter_source(rules: list[tuple[int, int, str, bool, Spec]]) -> str:
    """One function per child filter: what ``ChildFilterLALR_NoPlaceholders.__call__``
    computes, unrolled into one list display (``nbN``, the wrapped callback, is a global)."""
    lines: list[str] = []

    def walk(spec: Spec) -> None:
        if spec[0] == "f":
            parts = ", ".join(f"*c[{i}].children" if expand else f"c[{i}]" for i, expand in spec[2])
            lines.extend([f"def f{spec[1]}(c):", f"    return nb{spec[1]}([{parts}])"])
            walk(spec[3])
        elif spec[0] == "x1":
            walk(spec[1])

    for rule in rules:
        walk(rule[4])
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ the cache key

#: the modules whose code decides what the tables hold (their bytes are part of the identity)
_CODE = ("tables.py", "lark_build.py", "lark_fallback.py")


def identity(grammar: str, callback_names: list[str]) -> str | None:
    """What a cache file of the tables must have been made from to be used here (``None``:
    Lark cannot be found, so no tables are read).  Found without importing Lark: its version
    is read from its ``__init__.py``."""
    lark_id = _lark_identity()
    if lark_id is None:
        return None
    import zlib

    here = os.path.dirname(os.path.abspath(__file__))
    code = 0
    for name in _CODE:
        try:
            with open(os.path.join(here, name), "rb") as f:
                code = zlib.crc32(f.read(), code)
        except OSError:
            return None
    return "\n".join([
        FORMAT,
        f"python {sys.implementation.cache_tag} {sys.version_info[:3]} marshal {marshal.version}",
        f"lark {lark_id}",
        f"code {code:08x}",
        "callbacks " + " ".join(sorted(callback_names)),
        "grammar",
        grammar,
    ])


def _lark_identity() -> str | None:
    mod = sys.modules.get("lark")
    path = getattr(mod, "__file__", None)
    if mod is None or path is None:
        from importlib.machinery import PathFinder

        spec = PathFinder.find_spec("lark")
        path = getattr(spec, "origin", None)
    if not path or not os.path.isfile(path):
        return None
    try:
        st = os.stat(path)
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError):
        return None
    return f"{_version_in(text)} {os.path.abspath(path)} {st.st_size} {st.st_mtime_ns}"


def _version_in(text: str) -> str:
    """The ``__version__ = "X"`` (or ``__version__: str = "X"``) of a module's source, else
    ``"?"`` (the file's size and time still tell versions apart)."""
    for line in text.splitlines():
        if line.startswith("__version__"):
            _, _, value = line.partition("=")
            value = value.strip()
            if len(value) >= 2 and value[0] in "'\"" and value[-1] == value[0]:
                return value[1:-1]
    return "?"
