"""The one diagnostic type of the toolkit, and :class:`Report`, a list of them.

Diagnostics are returned, not raised.  The only exception that carries them is
:class:`ParseError`, raised when no AST at all can be built.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .frozen import finish as _finish_classes
from .source import Source, Span, caret_snippet, printable

if TYPE_CHECKING:
    from dataclasses import dataclass as frozen_dataclass
else:  # see hddl.frozen
    from .frozen import dataclass as frozen_dataclass

__all__ = ["Diagnostic", "ParseError", "Related", "Report", "Severity"]


class Severity(str, enum.Enum):
    ERROR = "error"
    WARNING = "warning"
    INFO = "info"

    @property
    def rank(self) -> int:
        return {"error": 0, "warning": 1, "info": 2}[self.value]


@frozen_dataclass(frozen=True, slots=True)
class Related:
    """A secondary location of a diagnostic ("declared here")."""

    span: Span
    message: str

    def __post_init__(self) -> None:
        safe = printable(self.message)
        if safe is not self.message:
            object.__setattr__(self, "message", safe)


@frozen_dataclass(frozen=True, slots=True)
class Diagnostic:
    """One finding: a registered code, a severity, a message and where.

    >>> from hddl.source import Span
    >>> d = Diagnostic("H101", Severity.ERROR, "duplicate task 'move'", Span("d.hddl", 4, 3, 4, 7))
    >>> str(d)
    "d.hddl:4:3: error[H101]: duplicate task 'move'"
    """

    code: str
    severity: Severity
    message: str
    span: Span | None = None
    related: tuple[Related, ...] = ()
    hint: str | None = None
    #: the declaration the finding belongs to, e.g. "method m-drive" (groups `to_prompt`)
    context: str | None = None

    def __post_init__(self) -> None:
        # what a file holds reaches terminals and prompts through messages: escaped and cut
        # (a name with ESC[2J must not clear the screen, 5 MB of '(' must not fill stderr)
        for name in ("message", "hint", "context"):
            value = getattr(self, name)
            if value is not None:
                safe = printable(value)
                if safe is not value:
                    object.__setattr__(self, name, safe)

    def __str__(self) -> str:
        where = f"{self.span}: " if self.span is not None else ""
        return f"{where}{self.severity.value}[{self.code}]: {self.message}"

    def to_dict(self) -> dict[str, Any]:
        def span_dict(s: Span | None) -> dict[str, Any] | None:
            if s is None:
                return None
            return {
                "file": s.file,
                "line": s.line,
                "column": s.column,
                "end_line": s.end_line,
                "end_column": s.end_column,
            }

        return {
            "code": self.code,
            "severity": self.severity.value,
            "message": self.message,
            "span": span_dict(self.span),
            "related": [{"span": span_dict(r.span), "message": r.message} for r in self.related],
            "hint": self.hint,
            "context": self.context,
        }


def _sort_key(d: Diagnostic) -> tuple[str, int, int, int, str, str]:
    s = d.span
    return (
        (s.file or "") if s else "~",
        s.line if s else 0,
        s.column if s else 0,
        d.severity.rank,
        d.code,
        d.message,
    )


@dataclass(slots=True)
class Report:
    """The diagnostics of one run, sorted by file, line and column.

    >>> r = Report([])
    >>> r.ok, len(r.errors)
    (True, 0)
    """

    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: source texts by file name, for snippets (filled by whoever parsed the files)
    sources: dict[str, Source] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.diagnostics = sorted(dict.fromkeys(self.diagnostics), key=_sort_key)

    def __iter__(self) -> Iterator[Diagnostic]:
        return iter(self.diagnostics)

    def __len__(self) -> int:
        return len(self.diagnostics)

    def extend(self, diagnostics: Iterable[Diagnostic]) -> None:
        self.diagnostics = sorted(
            dict.fromkeys([*self.diagnostics, *diagnostics]), key=_sort_key
        )

    def merge(self, other: Report) -> Report:
        merged = Report([*self.diagnostics, *other.diagnostics], {**self.sources, **other.sources})
        return merged

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity is Severity.WARNING]

    @property
    def infos(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.severity is Severity.INFO]

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings and infos allowed)."""
        return not self.errors

    def codes(self) -> list[str]:
        return [d.code for d in self.diagnostics]

    def _snippet(self, span: Span | None) -> str | None:
        if span is None or span.file is None:
            src = self.sources.get("<string>") if span is not None else None
        else:
            src = self.sources.get(span.file)
        if span is None or src is None:
            return None
        return caret_snippet(src.line_text(span.line), span)

    def to_text(self, *, min_severity: Severity = Severity.INFO, summary: bool = True) -> str:
        """Compiler-style lines with source snippets, then a summary line."""
        out: list[str] = []
        for d in self.diagnostics:
            if d.severity.rank > min_severity.rank:
                continue
            out.append(str(d))
            snip = self._snippet(d.span)
            if snip:
                out.append(snip)
            for r in d.related:
                out.append(f"  note: {r.message} at {r.span}")
            if d.hint:
                out.append(f"  hint: {d.hint}")
        if summary:
            out.append(
                f"{len(self.errors)} error(s), {len(self.warnings)} warning(s), {len(self.infos)} info(s)"
            )
        return "\n".join(out)

    def to_prompt(self, *, include_info: bool = False) -> str:
        """A compact rendering for a language model: errors and warnings grouped by declaration,
        each with its line number and the offending source line."""
        groups: dict[str, list[Diagnostic]] = {}
        for d in self.diagnostics:
            if d.severity is Severity.INFO and not include_info:
                continue
            groups.setdefault(d.context or "file", []).append(d)
        if not groups:
            return "No errors."
        out: list[str] = []
        for ctx, items in groups.items():
            out.append(f"In {ctx}:")
            for d in items:
                line = f"line {d.span.line}: " if d.span else ""
                out.append(f"- {d.severity.value} {d.code}: {line}{d.message}")
                if d.span is not None:
                    src = self.sources.get(d.span.file or "<string>")
                    if src is not None:
                        text = src.line_text(d.span.line).strip()
                        if text:
                            out.append(f"    > {printable(text)}")
                if d.hint:
                    out.append(f"    hint: {d.hint}")
        return "\n".join(out)

    def to_json(self) -> str:
        import json

        return json.dumps(
            {
                "ok": self.ok,
                "errors": len(self.errors),
                "warnings": len(self.warnings),
                "diagnostics": [d.to_dict() for d in self.diagnostics],
            },
            indent=2,
        )


class ParseError(Exception):
    """Raised only when no AST can be built; carries the diagnostics that say why.

    >>> import hddl
    >>> try:
    ...     hddl.parse("(define (domain d)")
    ... except hddl.ParseError as e:
    ...     print(e.diagnostics[0].code)
    H009
    """

    def __init__(self, diagnostics: Iterable[Diagnostic], sources: dict[str, Source] | None = None):
        self.diagnostics = list(diagnostics)
        self.report = Report(self.diagnostics, dict(sources or {}))
        first = self.report.diagnostics[0] if self.report.diagnostics else None
        super().__init__(str(first) if first else "parse error")

    def __str__(self) -> str:
        return self.report.to_text(summary=False)


def _report_repr_html(self: Report) -> str:
    """The notebook view: a table of the first findings (``hddl.view.report_html(report,
    limit=None)`` shows all)."""
    from .view import report_html

    return report_html(self)


# attached, not declared, so the dataclass's fields and text repr stay as they are
setattr(Report, "_repr_html_", _report_repr_html)  # noqa: B010


# the generated methods of this module's classes, in one compilation (see hddl.frozen)
_finish_classes()
