"""The state shared by the checks of one run: symbols, collected diagnostics, options, and the
language features seen (for the requirement check)."""

from __future__ import annotations

import os
import re
from dataclasses import field
from typing import TYPE_CHECKING

from .. import codes
from ..ast import Domain, Parameter, Problem
from ..diagnostics import Diagnostic, Related, Severity
from ..source import Source, Span
from .symbols import Symbols

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Checker", "Scope", "related"]

#: variable key -> (declaration, admitted type keys)
Scope = dict[str, tuple[Parameter, tuple[str, ...]]]


def related(span: Span | None, message: str) -> tuple[Related, ...]:
    """A one-element `related` tuple, or () when the span is unknown."""
    return (Related(span, message),) if span is not None else ()


@dataclass(slots=True)
class Checker:
    """Collects diagnostics; every check module receives one."""

    domain: Domain
    symbols: Symbols
    problem: Problem | None = None
    strict: bool = False
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: feature name -> first span where it was used (see requirements.py)
    features: dict[str, tuple[Span | None, str]] = field(default_factory=dict)
    #: source texts by file name (for name spans); files named by spans are read on demand
    sources: dict[str, Source] = field(default_factory=dict)
    _missing: set[str] = field(default_factory=set)

    def name_span(self, node: object) -> Span | None:
        """The span of a declaration's name (``unstack`` in ``(:action unstack``), else the
        declaration's span; needs the source text, which the AST does not keep."""
        span: Span | None = getattr(node, "span", None)
        name = getattr(node, "name", None)
        if span is None or span.start < 0 or not isinstance(name, str):
            return span
        src = self._source(span.file)
        if src is None:
            return span
        m = re.compile(r"\(\s*(?::[\w-]+\s+)?(" + re.escape(name) + r")(?=[\s()]|$)").match(src.text, span.start)
        return src.span(m.start(1), m.end(1)) if m else span

    def _source(self, file: str | None) -> Source | None:
        key_ = file or "<string>"
        src = self.sources.get(key_)
        if src is None and file and file not in self._missing:
            if os.path.isfile(file):
                try:
                    src = self.sources[file] = Source.from_path(file)
                except OSError:
                    self._missing.add(file)
            else:
                self._missing.add(file)
        return src

    def emit(
        self,
        code: str,
        message: str,
        span: Span | None,
        *,
        context: str | None = None,
        related: tuple[Related, ...] = (),
        hint: str | None = None,
        severity: Severity | None = None,
    ) -> None:
        self.diagnostics.append(
            codes.make(code, message, span, related=related, hint=hint, context=context, severity=severity)
        )

    def use(self, feature: str, span: Span | None, context: str) -> None:
        """Record that a language feature occurs (first occurrence kept)."""
        if feature not in self.features:
            self.features[feature] = (span, context)

    def scope(self, params: tuple[Parameter, ...]) -> Scope:
        tk = self.symbols.type_keys
        out: Scope = {}
        for p in params:
            out.setdefault(p.name.casefold(), (p, tk(p.type)))
        return out
