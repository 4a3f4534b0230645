"""Source text and spans: offsets to line/column, caret snippets.

Every AST node and every :class:`~hddl.diagnostics.Diagnostic` points into a
:class:`Source` through a :class:`Span`.  Lines and columns are 1-based.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field
from itertools import accumulate, repeat
from operator import add
from pathlib import Path
from typing import TYPE_CHECKING

from .frozen import finish as _finish_classes
from .runtime import limits_in_force

if TYPE_CHECKING:
    from dataclasses import dataclass as frozen_dataclass
else:  # see hddl.frozen
    from .frozen import dataclass as frozen_dataclass

__all__ = ["Source", "Span", "decode", "printable"]


@frozen_dataclass(frozen=True, slots=True)
class Span:
    """A region of a source file: 1-based line and column of start and end (end exclusive).

    >>> Span("d.hddl", 3, 5, 3, 9)
    Span(d.hddl:3:5-3:9)
    """

    file: str | None
    line: int
    column: int
    end_line: int
    end_column: int
    start: int = -1  # character offsets, -1 when unknown
    end: int = -1

    def __repr__(self) -> str:
        return f"Span({self.file or '<string>'}:{self.line}:{self.column}-{self.end_line}:{self.end_column})"

    def __str__(self) -> str:
        file = self.file or "<string>"
        if UNSAFE.search(file):
            file = printable(file)
        return f"{file}:{self.line}:{self.column}"


@dataclass(slots=True)
class Source:
    """A source text with a line index.

    >>> s = Source("(define\\n (domain d))", "d.hddl")
    >>> s.span(9, 10).line
    2
    """

    text: str
    path: str | None = None
    _line_starts: list[int] = field(default_factory=list, repr=False)
    #: bytes of the file that are not valid in its encoding: (character offset in ``text``, the
    #: bytes), each replaced by U+FFFD in ``text``; the parser reports them as located errors
    invalid: tuple[tuple[int, bytes], ...] = ()

    def __post_init__(self) -> None:
        # the offset after each newline, at C speed (a file of 10 million newlines is read in
        # a fraction of a second): a line starts where the one before ends, plus its newline
        starts = list(accumulate(map(add, map(len, self.text.split("\n")), repeat(1)), initial=0))
        del starts[-1]  # the last line has no newline after it
        self._line_starts = starts

    @classmethod
    def from_path(cls, path: str | Path) -> Source:
        """Read a file: UTF-8 with or without a BOM, or UTF-16 with a BOM (see :func:`decode`)."""
        p = Path(path)
        text, invalid = decode(p.read_bytes())
        return cls(text, str(path), invalid=invalid)

    @classmethod
    def from_bytes(cls, data: bytes, path: str | None = None) -> Source:
        text, invalid = decode(data)
        return cls(text, path, invalid=invalid)

    def line_col(self, offset: int) -> tuple[int, int]:
        """1-based (line, column) of a character offset."""
        offset = max(0, min(offset, len(self.text)))
        idx = bisect.bisect_right(self._line_starts, offset) - 1
        return idx + 1, offset - self._line_starts[idx] + 1

    def span(self, start: int, end: int) -> Span:
        line, col = self.line_col(start)
        end_line, end_col = self.line_col(end)
        return Span(self.path, line, col, end_line, end_col, start, end)

    def line_text(self, line: int) -> str:
        """The text of a 1-based line, without its newline."""
        if line < 1 or line > len(self._line_starts):
            return ""
        start = self._line_starts[line - 1]
        end = self._line_starts[line] - 1 if line < len(self._line_starts) else len(self.text)
        return self.text[start:end].rstrip("\r")

    @property
    def line_count(self) -> int:
        return len(self._line_starts)

    def snippet(self, span: Span) -> str:
        """The span's first line with a caret line under it (compiler style)."""
        return caret_snippet(self.line_text(span.line), span)


_BOMS = ((b"\xef\xbb\xbf", "utf-8"), (b"\xff\xfe", "utf-16-le"), (b"\xfe\xff", "utf-16-be"))


def decode(data: bytes) -> tuple[str, tuple[tuple[int, bytes], ...]]:
    """Text of a file and its undecodable bytes.

    UTF-8 (a BOM is dropped) and UTF-16 with a BOM are decoded; any other byte sequence that is
    not valid UTF-8 (a Latin-1 or CP-1252 file) becomes U+FFFD and is returned with its character
    offset, so the reader can report it with line and column instead of passing it silently.

    >>> decode(b"\\xef\\xbb\\xbf(define)")
    ('(define)', ())
    >>> decode("(d)".encode("utf-16"))
    ('(d)', ())
    >>> decode(b"(caf\\xe9)")
    ('(caf\ufffd)', ((4, b'\\xe9'),))
    """
    encoding = "utf-8"
    for bom, enc in _BOMS:
        if data.startswith(bom):
            data, encoding = data[len(bom):], enc
            break
    limits = limits_in_force()
    if encoding != "utf-8":
        text = data.decode(encoding, errors="replace")
        bad: list[tuple[int, bytes]] = []
        for m in _REPLACED.finditer(text):
            bad.append((m.start(), b""))
            if limits is not None and not len(bad) % 4096:
                limits.work(4096)
        return text, tuple(bad)
    try:
        # valid UTF-8 (nearly every file): no search for bad bytes (a regex over the whole
        # text, 0.1 s a 10 MB file)
        return data.decode("utf-8"), ()
    except UnicodeDecodeError:
        pass
    text = data.decode("utf-8", errors="surrogateescape")  # each bad byte -> U+DC80..U+DCFF
    if not _SURROGATE.search(text):  # pragma: no cover - strict decoding failed, so one is there
        return text, ()
    parts: list[str] = []
    invalid: list[tuple[int, bytes]] = []
    last = 0
    length = 0
    for m in _SURROGATE.finditer(text):
        if limits is not None and not len(invalid) % 4096:
            limits.work(4096)  # the limits of the run reading the file (hddl.runtime)
        parts.append(text[last : m.start()])
        length += m.start() - last
        invalid.append((length, m.group().encode("utf-8", errors="surrogateescape")))
        parts.append("\ufffd")
        length += 1
        last = m.end()
    parts.append(text[last:])
    return "".join(parts), tuple(invalid)


_SURROGATE = re.compile("[\udc80-\udcff]+")
_REPLACED = re.compile("\ufffd")


#: characters never written raw to a terminal: C0/C1 controls (ESC, BEL, NUL, ...), DEL, and the
#: bidirectional-text controls that reorder what a line shows (Trojan Source)
UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069\u2028\u2029]")
#: the widest excerpt of a line a snippet shows, and the longest word a message quotes whole
SNIPPET_WIDTH = 120
WORD_WIDTH = 60
#: the longest message kept whole
MESSAGE_WIDTH = 1000
_LONG_WORD = re.compile("[^\\s'\"]{" + str(WORD_WIDTH + 20) + ",}")


def _escape_char(ch: str) -> str:
    n = ord(ch)
    return f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}"


def printable(text: str) -> str:
    """`text` safe for a terminal and readable: control, escape and bidi characters escaped
    (``\\x1b``, ``\\u202e``), words longer than a line cut with an ellipsis, and the whole cut
    to :data:`MESSAGE_WIDTH` characters.

    >>> printable("unexpected name 'a\\x1b[2Jb'")
    "unexpected name 'a\\\\x1b[2Jb'"
    >>> len(printable("unexpected '" + "(" * 5_000_000 + "'")) < 100
    True
    """
    if UNSAFE.search(text):
        text = UNSAFE.sub(lambda m: _escape_char(m.group()), text)
    if len(text) > WORD_WIDTH + 20 and _LONG_WORD.search(text):
        text = _LONG_WORD.sub(lambda m: f"{m.group()[:WORD_WIDTH]}… ({len(m.group())} characters)", text)
    if len(text) > MESSAGE_WIDTH:
        text = text[: MESSAGE_WIDTH - 30] + f"… ({len(text)} characters)"
    return text


def caret_snippet(line_text: str, span: Span) -> str:
    """Render `line_text` with `^~~~` under the columns of `span`: at most
    :data:`SNIPPET_WIDTH` characters of the line around the span (``…`` where it is cut), unsafe
    characters escaped (the caret stays under the right character)."""
    expanded = line_text.replace("\t", " ")
    col = max(0, span.column - 1)
    width = 1
    if span.end_line == span.line and span.end_column > span.column:
        width = span.end_column - span.column
    width = max(1, min(width, max(1, len(expanded) - col)))
    lo, hi = 0, len(expanded)
    if hi > SNIPPET_WIDTH:
        lo = max(0, min(col - SNIPPET_WIDTH // 3, hi - SNIPPET_WIDTH))
        hi = lo + SNIPPET_WIDTH
    shown: list[str] = ["…"] if lo > 0 else []
    caret_at = len(shown)
    caret_width = 0
    for i in range(lo, min(hi, len(expanded))):
        ch = expanded[i]
        piece = _escape_char(ch) if UNSAFE.match(ch) else ch
        if i == col:
            caret_at = sum(map(len, shown))
        if col <= i < col + width:
            caret_width += len(piece)
        shown.append(piece)
    if col >= min(hi, len(expanded)):
        caret_at = sum(map(len, shown))
    if hi < len(expanded):
        shown.append("…")
    gutter = f"{span.line:>5} | "
    pad = " " * (len(gutter) - 2) + "| "
    caret_width = max(1, caret_width)
    return f"{gutter}{''.join(shown)}\n{pad}{' ' * caret_at}^{'~' * (caret_width - 1)}"


# the generated methods of this module's classes, in one compilation (see hddl.frozen)
_finish_classes()
