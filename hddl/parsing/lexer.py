"""The tokenizer and the lexer the LALR drivers read tokens from.

One compiled regular expression splits the whole text into words, parentheses and ``;``
comments (about 15 MB/s); a word's token type is looked up once per distinct spelling (names
repeat a lot).  The Lark lexer then only walks a slice of that token list, adapting keyword
tokens to the parser state the way Lark's contextual lexer does: a word that spells a keyword is
read as ``NAME`` where the keyword cannot appear (a predicate may be called ``domain``), a known
``:keyword`` as ``KEYWORD`` where only a requirement flag fits (``:constraints`` is both), and an
unknown ``:keyword`` close to one the parser accepts (``:parameter``) is read as that keyword
with a warning.

:class:`BlockLexer` holds that logic without Lark (the integer driver of
:mod:`hddl.parsing.driver` uses it on every parse); :class:`TokenLexer`, the same lexer as a Lark
``Lexer`` subclass for Lark's own driver, lives in :mod:`hddl.parsing.lark_build` (it imports
Lark) and is importable from here as before.
"""

from __future__ import annotations

import re
from bisect import bisect_left
from collections.abc import Callable, Iterator
from dataclasses import field
from itertools import accumulate, repeat
from operator import add, sub
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:  # pragma: no cover
    from dataclasses import dataclass

    from lark.lexer import LexerState

    from .lark_build import TokenLexer
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["TOKEN_RE", "Block", "BlockLexer", "Tok", "TokenLexer", "Tokens", "tokenize"]

from .limits import EVERY, TEXT_CHUNK, Budget, budget

#: a '-' glued to the word after it (``?x -Type``) and a '=' glued to a variable (``(=?x ?y)``)
#: are tokens of their own, as in PANDA's lexer (``src/hddl-token.l``: '-' and '=' are
#: single-character tokens and no name or variable starts with them); a negative number
#: (``-1.5``) stays one word
_GLUED = r"-(?=[^\s();\ufeff\d.])|=(?=\?)"
#: words, parentheses and comments; whitespace is skipped by ``finditer``
TOKEN_RE = re.compile(r"[()]|;[^\n]*|" + _GLUED + r"|[^\s();\ufeff]+")
#: a token with the whitespace (and byte-order marks) before it
_PIECE_RE = re.compile(r"[\s\ufeff]*(?:[()]|;[^\n]*|" + _GLUED + r"|[^\s();\ufeff]+)")
_COMMENT_RE = re.compile(r";[^\n]*")
_NUMBER_RE = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?\Z")


class Tok:
    """A token as the Lark parser sees it: ``type`` and ``value``, with character offsets.

    Lighter than :class:`lark.Token`; the attributes Lark reads when it builds its end-of-input
    token (``line`` etc.) are class-level ``None``.
    """

    __slots__ = ("end_pos", "start_pos", "type", "value")
    line: int | None = None
    column: int | None = None
    end_line: int | None = None
    end_column: int | None = None

    def __init__(self, type: str, value: str, start_pos: int, end_pos: int) -> None:
        self.type = type
        self.value = value
        self.start_pos = start_pos
        self.end_pos = end_pos

    def __repr__(self) -> str:
        return f"Tok({self.type}, {self.value!r}, {self.start_pos})"


#: what ``\s`` matches (``str.lstrip`` needs them spelt out to strip a byte-order mark too)
_SPACE = " \t\n\r\f\v\ufeff\x1c\x1d\x1e\x1f\x85\xa0\u1680\u2000\u2001\u2002\u2003\u2004\u2005\u2006\u2007\u2008\u2009\u200a\u2028\u2029\u202f\u205f\u3000"


@dataclass(slots=True)
class Tokens:
    """The tokens of a whole text: parallel lists of values and start offsets; comments apart."""

    values: list[str]
    starts: list[int]
    #: (start offset, text) of each ``;`` comment, in order
    comments: list[tuple[int, str]]


def tokenize(text: str) -> Tokens:
    """Split ``text`` into tokens (values and offsets) and comments.

    The per-token work runs in C: one ``findall`` of "whitespace + token" pieces, their end
    offsets by ``accumulate``, the tokens by ``str.lstrip``.
    """
    limits = budget()
    if limits is None or len(text) <= TEXT_CHUNK:
        pieces = _PIECE_RE.findall(text)
        ends = list(accumulate(map(len, pieces)))
        values = list(map(str.lstrip, pieces, repeat(_SPACE)))
        starts = list(map(sub, ends, map(len, values)))
    else:
        values, starts = _chunked(text, limits)
    comments: list[tuple[int, str]] = []
    if ";" in text:
        keep_v: list[str] = []
        keep_s: list[int] = []
        last = 0
        for c, m in enumerate(_COMMENT_RE.finditer(text), 1):
            if limits is not None and not c % EVERY:
                limits.work(EVERY)
            k = bisect_left(starts, m.start(), last)
            if k < len(starts) and starts[k] == m.start():
                keep_v.extend(values[last:k])
                keep_s.extend(starts[last:k])
                comments.append((m.start(), values[k]))
                last = k + 1
        if comments:
            keep_v.extend(values[last:])
            keep_s.extend(starts[last:])
            values, starts = keep_v, keep_s
    # whitespace after the last token is matched by no piece; a lone trailing piece of pure
    # whitespace cannot occur (every piece ends with a token)
    return Tokens(values, starts, comments)


#: where a chunk of the text may end: a character that ends any word (a ";" starts a comment)
_DELIMITER = re.compile(r"[\s();\ufeff]")


def _chunked(text: str, limits: Budget) -> tuple[list[str], list[int]]:
    """The tokens of ``text`` (values, starts) as :func:`tokenize` finds them, split a chunk
    of about :data:`TEXT_CHUNK` characters at a time, each reported to ``limits``.

    A chunk ends before a delimiter (whitespace or a parenthesis: no token spans one, and the
    lookaheads of :data:`_GLUED` see one there either way), or at the end of its line when a
    ``;`` before it on that line opened a comment (a comment ends at the newline only)."""
    values: list[str] = []
    starts: list[int] = []
    n = len(text)
    a = 0
    while a < n:
        b = a + TEXT_CHUNK
        line = text.rfind("\n", a, b) + 1 or a  # a is never inside a comment
        if b >= n:
            b = n
        elif text.find(";", line, b) >= 0:
            nl = text.find("\n", b)
            b = n if nl < 0 else nl
        else:
            m = _DELIMITER.search(text, b)
            b = n if m is None else m.start()
        pieces = _PIECE_RE.findall(text, a, b)
        ends = list(accumulate(map(len, pieces), initial=a))
        del ends[0]
        vals = list(map(str.lstrip, pieces, repeat(_SPACE)))
        values += vals
        starts += map(sub, ends, map(len, vals))
        limits.work(len(vals))
        a = b
    return values, starts


@dataclass(slots=True)
class Block:
    """What one Lark parse reads: tokens ``lo..hi`` of ``tokens`` plus ``close`` synthetic
    ``)`` at offset ``close_at`` (recovery of a form left open)."""

    tokens: Tokens
    lo: int
    hi: int
    close: int = 0
    close_at: int = 0
    #: called as ``on_typo(token_index, written, read_as)`` when a keyword typo is recovered
    on_typo: Callable[[int, str, str], None] | None = None
    #: index of the token the lexer is at (for error messages)
    index: int = field(default=-1)


class BlockLexer:
    """The lexer over a :class:`Block`, given the grammar's keywords (the lower-cased text of
    each string terminal -> its terminal name); Lark-free.  :meth:`lex` is what Lark's driver
    calls (through :class:`TokenLexer`); the integer driver calls :meth:`base_type` and
    :meth:`adapt` itself."""

    def __init__(self, keywords: dict[str, str]) -> None:
        self.keywords: dict[str, str] = dict(keywords)
        self.word_keywords = frozenset(
            n for v, n in self.keywords.items() if v[0].isalpha()
        )
        self.colon_keywords = {n: v for v, n in self.keywords.items() if v[0] == ":"}
        self.type_cache: dict[str, str] = {}

    def base_type(self, v: str) -> str:
        """The token type of a word before the parser state is taken into account."""
        t = self.type_cache.get(v)
        if t is None:
            c = v[0]
            kw = self.keywords.get(v.lower())
            if kw is not None:
                t = kw
            elif c == "?":
                t = "VAR"
            elif c == ":":
                t = "KEYWORD"
            elif _NUMBER_RE.match(v):
                t = "NUMBER"
            else:
                t = "NAME"
            if len(self.type_cache) < 200_000:
                self.type_cache[v] = t
        return t

    def lex(self, lexer_state: LexerState, parser_state: Any) -> Iterator[Any]:
        block = cast(Block, lexer_state.text)
        limits = budget()
        if limits is None:
            return self._lex(block, block.lo, block.hi, parser_state)
        return self._lex_in_slabs(block, parser_state, limits)

    def _lex_in_slabs(self, block: Block, parser_state: Any, limits: Budget) -> Iterator[Any]:
        """The tokens of :meth:`_lex`, made and handed out a slab of :data:`EVERY` × 4 at a
        time, each reported to ``limits`` (a form of millions of tokens with a syntax error
        is read by Lark's driver too)."""
        lo, hi = block.lo, block.hi
        step = EVERY * 4
        for a in range(lo, hi, step):
            b = min(hi, a + step)
            yield from self._lex(block, a, b, parser_state, last=b == hi)
            limits.work(b - a)
        if hi <= lo:
            yield from self._lex(block, lo, hi, parser_state)

    def _lex(self, block: Block, lo: int, hi: int, parser_state: Any, *, last: bool = True) -> Iterator[Any]:
        """Tokens ``lo..hi`` of ``block``; then, if ``last``, its synthetic ')'s."""
        toks = block.tokens
        vals = toks.values[lo:hi]
        starts = toks.starts[lo:hi]
        get = self.type_cache.get
        base_type = self.base_type
        # Base types and tokens are built for the whole form at C speed (comprehension, map);
        # runs of tokens whose type cannot depend on the parser state (parentheses, names,
        # variables: most of them) are then handed to the parser with `yield from` a slice,
        # and only keywords, numbers and symbols are looked at one by one.
        types = [get(v) or base_type(v) for v in vals]
        out = list(map(Tok, types, vals, starts, map(add, starts, map(len, vals))))
        fixed = _FIXED
        states = parser_state.parse_conf.states
        stack = parser_state.state_stack
        pos = 0
        for i in [i for i, t in enumerate(types) if t not in fixed]:
            t = types[i]
            if i > pos:
                yield from out[pos:i]
            accepts = states[stack[-1]]
            if t not in accepts:
                block.index = lo + i
                out[i].type = self.adapt(t, vals[i], lo + i, accepts, block)
            yield out[i]
            pos = i + 1
        if pos < len(out):
            yield from out[pos:]
        if not last:
            return
        block.index = hi
        at = block.close_at
        for _ in range(block.close):
            yield Tok("RPAR", ")", at, at)

    def adapt(self, t: str, v: str, k: int, accepts: dict[str, Any], block: Block) -> str:
        """The type a token takes where its base type ``t`` is not accepted."""
        if t in self.word_keywords or t == "NUMBER":
            if "NAME" in accepts:
                return "NAME"
        elif t == "KEYWORD" or t in self.colon_keywords:
            if "KEYWORD" in accepts:
                return "KEYWORD"
            options = {self.colon_keywords[a]: a for a in accepts if a in self.colon_keywords}
            import difflib  # only for a ':keyword' the state does not take

            match = difflib.get_close_matches(v.lower(), list(options), n=2, cutoff=0.8)
            if len(match) == 1 or (match and _prefix_related(v.lower(), match[0])):
                if block.on_typo is not None:
                    block.on_typo(k, v, match[0])
                return options[match[0]]
        return t


def _prefix_related(a: str, b: str) -> bool:
    return a.startswith(b) or b.startswith(a)


#: token types never adapted to the parser state
_FIXED = frozenset({"LPAR", "RPAR", "VAR", "NAME"})


# ------------------------------------------------------------------------------ PANDA's spelling

#: a variable as PANDA's lexer reads it (and as the PDDL BNF defines ``<name>``): '?', a letter,
#: then letters, digits, '-' and '_' (ASCII only); a name may also hold '|' and start with '|'
#: or '_' and a letter (found by running pandaPIparser: tests/test_parse_panda_variants.py)
_PANDA_VAR_RE = re.compile(r"\?[A-Za-z][A-Za-z0-9_-]*\Z")
_PANDA_NAME_RE = re.compile(r"(?:[A-Za-z|]|_[A-Za-z])[A-Za-z0-9_|-]*\Z")
#: words PANDA reads only in lower case (our grammar reads every keyword in any case)
_PANDA_LOWER = frozenset({"define", "domain", "problem", "and", "or", "not", "imply", "exists",
                          "forall", "when", "either"})
#: spellings reported one by one before the rest are summed up
MAX_SPELLING_WARNINGS = 10


def panda_spellings(text: str, tokens: Tokens) -> list[tuple[int, str, str]]:
    """What this file spells in a way pandaPIparser rejects though the grammar here reads it:
    ``(token index or -1, word, why)``, at most one per distinct word, in file order.

    * a name or variable not of PANDA's characters (``1market``, ``crate.1``, ``?to.x``; see
      :data:`_PANDA_NAME_RE`, :data:`_PANDA_VAR_RE`); numbers and operators excepted;
    * a number declared as an object or constant (``(:objects 42 - location)``);
    * a keyword not in lower case (``:ACTION``, ``(AND``, ``DEFINE``);
    * a ``;`` comment with words in it on the last line and no newline after it (PANDA's
      comment rule needs one: the file is then a syntax error there; a bare ``;`` is fine).

    Each distinct word is looked at once (a big file repeats a few thousand words millions of
    times), so this costs a set of the words, not a pass in Python over every token.
    """
    values = tokens.values
    flagged: dict[str, str] = {}
    words = set(values)
    numbers = False
    for v in words:
        c = v[0]
        if c in "()" or "\ufffd" in v:  # (bytes that are no UTF-8 have their own H040)
            continue
        if c == ":":
            low = v.lower()
            if low != v and _PANDA_VAR_RE.match("?" + low[1:]):
                flagged[v] = f"pandaPIparser reads keywords in lower case only: write '{low}'"
        elif v.lower() in _PANDA_LOWER:
            if v != v.lower() and _after_paren(values, v):
                flagged[v] = f"pandaPIparser reads keywords in lower case only: write '{v.lower()}'"
        elif c == "?":
            if not _PANDA_VAR_RE.match(v):
                flagged[v] = (f"pandaPIparser does not read '{v}' as a variable: a variable is '?', "
                              "a letter, then letters, digits, '-' and '_'")
        elif not _PANDA_NAME_RE.match(v) and v not in _PANDA_OPERATORS:
            if _NUMBER_RE.match(v):
                numbers = True
            else:
                flagged[v] = (f"pandaPIparser does not read '{v}' as a name: a name is a letter, "
                              "then letters, digits, '-', '_' and '|'")
    for k in _declared_objects(values, words) if numbers else ():
        v = values[k]
        if _NUMBER_RE.match(v) and v not in flagged:
            flagged[v] = f"pandaPIparser does not read the number '{v}' as a name: a name starts with a letter"
    found = [(values.index(v), v, why) for v, why in flagged.items()]
    found.sort()
    if tokens.comments:
        offset, comment = tokens.comments[-1]
        # (PANDA takes a last line of only ';' and blanks, not one with a word after them)
        if offset + len(comment) == len(text) and comment.lstrip(";").strip() \
                and (not values or tokens.starts[-1] < offset):
            found.append((-1, comment, "pandaPIparser needs a newline after a comment on the last "
                          "line (without one the file is a syntax error there)"))
    return found


_PANDA_OPERATORS = frozenset({"-", "=", "<", ">", "<=", ">=", "+", "*", "/"})


def _after_paren(values: list[str], word: str) -> bool:
    """Whether ``word`` follows a '(' somewhere (where a keyword stands)."""
    k = values.index(word)
    while True:
        if k and values[k - 1] == "(":
            return True
        try:
            k = values.index(word, k + 1)
        except ValueError:
            return False


def _declared_objects(values: list[str], words: set[str]) -> list[int]:
    """The indices of the words of the ``(:objects ...)`` and ``(:constants ...)`` lists."""
    out: list[int] = []
    for key in (w for w in words if w.lower() in (":objects", ":constants")):
        k = -1
        while True:
            try:
                k = values.index(key, k + 1)
            except ValueError:
                break
            m = k + 1
            while m < len(values) and values[m] not in ("(", ")"):
                out.append(m)
                m += 1
    return out


def __getattr__(name: str) -> Any:
    # TokenLexer subclasses Lark's Lexer, so it is defined where Lark is imported
    if name == "TokenLexer":
        from .lark_build import TokenLexer

        return TokenLexer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
