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
    # --- H2xx arity and types (owner: validate) ---------------------------------------------
    # --- H3xx variables (owner: validate) ---------------------------------------------------
    # --- H4xx orderings (owner: validate) ---------------------------------------------------
    # --- H5xx requirements (owner: validate) ------------------------------------------------
    # --- H6xx hierarchy (owner: validate) ---------------------------------------------------
    # --- H7xx problems (owner: validate, goals) ---------------------------------------------
    # --- H8xx against a PDDL domain (owner: validate) ---------------------------------------
    # --- H9xx plans and external tools (owner: verify, backends) ----------------------------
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
