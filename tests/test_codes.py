"""The code registry: unique codes in their ranges, a description each, and docs/diagnostics.md
generated from it."""

from __future__ import annotations

import re
from pathlib import Path

from hddl import codes

ROOT = Path(__file__).resolve().parent.parent


def test_docs_match_the_registry() -> None:
    doc = (ROOT / "docs" / "diagnostics.md").read_text()
    assert doc == codes.markdown(), "regenerate with: python -m hddl.codes > docs/diagnostics.md"


def _validator_code(code: str) -> bool:
    n = int(code[1:])
    return 100 <= n < 900 or 950 <= n <= 999


def test_codes_are_well_formed() -> None:
    for code, info in codes.CODES.items():
        assert re.fullmatch(r"H\d{3}", code) and info.code == code
        assert info.title and info.description, code
    for code, info in codes.CODES.items():
        if _validator_code(code):
            assert info.description.endswith((".", ")")), code
            assert "|" not in info.description and "|" not in info.title, code  # Markdown cells


def test_validator_ranges_are_populated() -> None:
    for prefix in ("H1", "H2", "H3", "H4", "H5", "H6", "H7", "H8"):
        assert any(c.startswith(prefix) for c in codes.CODES), prefix
    assert {"H950", "H955", "H960", "H961", "H999"} <= set(codes.CODES)


def test_make_uses_the_default_severity() -> None:
    assert codes.make("H601", "x").severity.value == "warning"
    assert codes.make("H601", "x", severity=codes.E).severity.value == "error"
