"""The parser tunes Lark's internals (issue 12): only on Lark versions it was checked against,
with a plain fallback that gives the same results.  When a new Lark is installed, the first
test says exactly what changed."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import hddl
from hddl.parsing import core
from hddl.parsing import lark_build as lp

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = sorted((ROOT / "examples").rglob("*.hddl")) + sorted((ROOT / "examples").rglob("*.pddl"))


def test_lark_internals_are_what_the_tuning_relies_on() -> None:
    lark, _ = core.build_parser(tune=False)
    version = lp.lark_version()
    problems = lp.tuning_problems(lark)
    if version in lp.TUNED_LARK:
        assert not problems, (
            f"Lark {version} is listed in hddl.parsing.lark_build.TUNED_LARK but its internals changed: "
            + "; ".join(problems)
        )
    elif problems:
        pytest.fail(
            f"Lark {version[0]}.{version[1]} changed what hddl.parsing.lark_build.tune relies on, so the "
            f"parser runs untuned (correct, slower): " + "; ".join(problems)
        )
    else:
        warnings.warn(
            f"Lark {version[0]}.{version[1]} is not in hddl.parsing.lark_build.TUNED_LARK, so the parser "
            "runs untuned; its internals look the same: add it there after the suite passes",
            stacklevel=1,
        )


def test_tuning_is_applied_only_where_it_was_checked(monkeypatch: pytest.MonkeyPatch) -> None:
    lark, _ = core.build_parser(tune=False)
    monkeypatch.setattr(lp, "TUNED_LARK", ((0, 1),))
    assert lp.tune(lark) is False
    monkeypatch.setattr(lp, "TUNED_LARK", (lp.lark_version(),))
    assert lp.tune(lark) is (not lp.tuning_problems(core.build_parser(tune=False)[0]))


def test_plain_parser_gives_the_same_results(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every file under examples/, as written and with a syntax error: the same nodes and the
    same diagnostics from the tuned and the plain parser."""
    tuned_parser = core.parser()
    plain_parser = core.Parser.from_lark(*core.build_parser(tune=False))
    assert SAMPLES
    for path in SAMPLES:
        text = path.read_text(encoding="utf-8")
        broken = text.replace(":parameters", ":parameters )", 1)
        got = []
        for parser in (tuned_parser, plain_parser):
            monkeypatch.setattr(core, "_PARSER", parser)
            good, bad = hddl.load(text, filename=str(path)), hddl.load(broken, filename=str(path))
            got.append((good.node, [(d.code, d.message, d.span) for d in (*good.report, *bad.report)]))
        assert got[0] == got[1], path
