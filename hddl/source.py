"""Source text and spans: offsets to line/column, caret snippets.

Every AST node and every :class:`~hddl.diagnostics.Diagnostic` points into a
:class:`Source` through a :class:`Span`.  Lines and columns are 1-based.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Source", "Span"]


@dataclass(frozen=True, slots=True)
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
        return f"{self.file or '<string>'}:{self.line}:{self.column}"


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

    def __post_init__(self) -> None:
        starts = [0]
        find = self.text.find
        i = find("\n")
        while i >= 0:
            starts.append(i + 1)
            i = find("\n", i + 1)
        self._line_starts = starts

    @classmethod
    def from_path(cls, path: str | Path) -> Source:
        p = Path(path)
        data = p.read_bytes()
        text = data.decode("utf-8", errors="replace")
        return cls(text, str(path))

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


def caret_snippet(line_text: str, span: Span) -> str:
    """Render `line_text` with `^~~~` under the columns of `span`."""
    expanded = line_text.replace("\t", " ")
    width = 1
    if span.end_line == span.line and span.end_column > span.column:
        width = span.end_column - span.column
    width = max(1, min(width, max(1, len(expanded) - span.column + 1)))
    gutter = f"{span.line:>5} | "
    pad = " " * (len(gutter) - 2) + "| "
    return f"{gutter}{expanded}\n{pad}{' ' * (span.column - 1)}^{'~' * (width - 1)}"
