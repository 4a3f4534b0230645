"""The validator on real input.

- No error on any IPC 2020 domain/problem pair (PANDA accepts them all: a false error there is a
  bug).  Pairing: ``<stem>-domain.hddl`` or ``domain-<name>`` with its problem when present,
  else the folder's ``domain.hddl`` with every other top-level ``.hddl`` file; domains without any
  problem (feature tests) are validated alone.
- The six model outputs in vision2htn/outputs-sample, against the study's PDDL domains: the real
  mistakes are found, nothing else is an error.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

import hddl
from hddl.parsing import load
from tests.conftest import corpora_root, require_corpora

pytestmark = pytest.mark.corpus


def _pairs() -> list[tuple[str, str | None]]:
    root = corpora_root()
    if root is None:
        return []
    out: list[tuple[str, str | None]] = []
    base = root / "ipc2020"
    for folder in sorted(p for p in base.glob("*/*") if p.is_dir()):
        files = sorted(folder.glob("*.hddl"))
        used: set[Path] = set()
        for f in files:
            if "domain" in f.name:
                continue
            for d in (folder / f"{f.stem}-domain.hddl", folder / f"domain-{f.name}", folder / "domain.hddl"):
                if d.exists():
                    out.append((str(d.relative_to(root)), str(f.relative_to(root))))
                    used.add(d)
                    break
        for d in files:
            if "domain" in d.name and d not in used:
                out.append((str(d.relative_to(root)), None))
    return out


PAIRS = _pairs()
_BIG = 1 << 20  # problems over 1 MiB (Minecraft) take seconds to parse: marked slow


def _params() -> list[object]:
    root = corpora_root()
    out: list[object] = []
    for d, p in PAIRS:
        big = root is not None and p is not None and (root / p).stat().st_size > _BIG
        out.append(pytest.param(d, p, id=p or d, marks=[pytest.mark.slow] if big else []))
    return out or [pytest.param("<no corpora>", None, id="none")]


@functools.lru_cache(maxsize=8)
def _domain(rel: str) -> hddl.Domain:
    parsed = load(require_corpora() / rel, kind="domain")
    assert parsed.report.ok and isinstance(parsed.node, hddl.Domain), parsed.report.to_text()
    return parsed.node


def test_pairing_covers_the_corpus() -> None:
    require_corpora()
    assert len(PAIRS) > 1000
    assert any(p and p.endswith("p-pcp01.hddl") for _, p in PAIRS)
    assert any(d.endswith("empty-methods2-domain.hddl") and p is None for d, p in PAIRS)


@pytest.mark.parametrize(("domain", "problem"), _params())
def test_no_error_on_ipc2020(domain: str, problem: str | None) -> None:
    root = require_corpora()
    dom = _domain(domain)
    prob = None
    if problem is not None:
        parsed = load(root / problem, kind="problem")
        assert parsed.report.ok, parsed.report.to_text()
        prob = parsed.node
    report = hddl.validate(dom, prob)
    assert report.ok, report.to_text(min_severity=hddl.Severity.ERROR)
    assert "H999" not in report.codes()


def test_barman_bdi_is_refinable() -> None:
    """HDDL-Parser wrongly warns here: a method decomposes a task straight into an action."""
    root = require_corpora()
    for order in ("total-order", "partial-order"):
        report = hddl.validate(root / "ipc2020" / order / "Barman-BDI" / "domain.hddl")
        assert "H603" not in report.codes() and "H602" not in report.codes(), report.to_text()


# ------------------------------------------------------------------------- model outputs

SAMPLE = "vision2htn/outputs-sample"
PDDL = {
    "blocksworld": "vision2htn/planning_files/blocksworld/blocksworld_domain.pddl",
    "overcooked": "vision2htn/planning_files/overcooked/overcooked_domain.pddl",
}


def _sample(name: str) -> hddl.Report:
    root = require_corpora()
    return hddl.validate(root / SAMPLE / name, against=root / PDDL[name.split("_")[0]])


def _found(report: hddl.Report) -> set[tuple[str, int]]:
    return {(d.code, d.span.line) for d in report if d.span is not None and d.severity is not hddl.Severity.INFO}


def test_claude_overcooked_root_task_arity() -> None:
    """The root task takes one parameter, its three methods pass three arguments."""
    report = _sample("overcooked_null_claude_noTask_noExample.hddl")
    errors = {(d.code, d.span.line) for d in report.errors if d.span}
    assert errors == {("H203", 538), ("H203", 581), ("H203", 614)}, report.to_text()
    assert all("root_deliver_dish" in d.message for d in report.errors)
    # three helper tasks are never used from the root; the actions match the PDDL domain
    unreachable = sorted(d.message.split("'")[1] for d in report if d.code == "H604")
    assert unreachable == ["fetch_ingredient_from_pile", "fetch_ingredient_from_table", "pass_item_via_table"]
    assert not [d for d in report if d.code.startswith("H80") and d.severity is not hddl.Severity.INFO]


def test_openai_overcooked_rewrote_the_type_hierarchy() -> None:
    """It flattened the PDDL's typed list: location/status/count are no longer locatable, table
    became one; t-get-item is unused."""
    report = _sample("overcooked_basic_openai_withTask_withExample.hddl")
    assert report.ok, report.to_text()
    retyped = sorted(d.message.split("'")[1] for d in report if d.code == "H808")
    assert retyped == ["count", "holdable", "location", "status", "table"]
    assert [d.message.split("'")[1] for d in report if d.code == "H604"] == ["t-get-item"]
    assert not [d for d in report if d.code in ("H801", "H802", "H803", "H804", "H805", "H806")]


def test_openai_blocksworld_unused_task() -> None:
    report = _sample("blocksworld_hard_openai_noTask_noExample.hddl")
    assert report.ok, report.to_text()
    assert _found(report) >= {("H604", 31)}
    assert [d.message.split("'")[1] for d in report if d.code == "H604"] == ["put_on_block"]


@pytest.mark.parametrize(
    "name",
    [
        "blocksworld_intermediate_gemini_withTask_noExample.hddl",
        "blocksworld_null_claude_noTask_noExample.hddl",
        "overcooked_intermediate_gemini_withTask_noExample.hddl",
    ],
)
def test_clean_samples(name: str) -> None:
    """No error, the actions equal the PDDL domain's; the missing :method-preconditions
    requirement is the only warning."""
    report = _sample(name)
    assert report.ok, report.to_text()
    assert {d.code for d in report.warnings} == {"H502"}, report.to_text()
    assert not [d for d in report if d.code.startswith("H80") and d.code not in ("H807", "H810")]


def test_sample_prompt_groups_by_declaration() -> None:
    report = _sample("overcooked_null_claude_noTask_noExample.hddl")
    text = report.to_prompt()
    assert "In method root_deliver_dish_single_agent:" in text
    assert "line 538:" in text and "> :task (root_deliver_dish ?a ?d ?del)" in text


def _study_problems() -> list[str]:
    root = corpora_root()
    if root is None:
        return []
    base = root / "vision2htn" / "planning_files"
    return sorted(str(p.relative_to(root)) for p in base.glob("*/pddl_problems/*/*.pddl"))


@pytest.mark.parametrize("rel", _study_problems() or ["<no corpora>"])
def test_study_pddl_problems(rel: str) -> None:
    """The study's PDDL problems against its PDDL domains: four Overcooked problems use an
    undeclared object 'pot2' (a real flaw of the data); everything else is clean."""
    root = require_corpora()
    kind = rel.split("/")[2]
    report = hddl.validate(root / PDDL[kind], root / rel)
    flawed = {
        "hard/prob_onion_tomato_3loc_2connect_2pot_3recipes.pddl",
        "hard/prob_onion_tomato_3loc_3agents_3recipes.pddl",
        "hard/prob_onion_tomato_5loc_2connect_2pot_3recipes.pddl",
        "intermediate/prob_onion_3loc_2connect_2pot_forced_collab.pddl",
    }
    if kind == "overcooked" and "/".join(rel.split("/")[-2:]) in flawed:
        assert [(d.code, "pot2" in d.message) for d in report.errors] == [("H118", True)], report.to_text()
    else:
        assert report.ok, report.to_text()
