"""The fast path for flat problem forms (:objects, :init) gives exactly the nodes of the
grammar, spans included: per corpus domain folder, its smallest problem and its largest below
300 KB; and generated forms (hypothesis), including ones the fast path must hand back."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import corpora_root, require_corpora
from hddl.export import to_dict
from hddl.parsing import core
from hddl.source import Source

LIMIT = 300_000


def _collect() -> list[str]:
    root = corpora_root()
    if root is None:
        return []
    by_dir: dict[Path, list[Path]] = {}
    for p in (root / "ipc2020").rglob("*.hddl"):
        if "domain" in p.name.lower() or "/plans/" in str(p):
            continue
        by_dir.setdefault(p.parent, []).append(p)
    picked: set[Path] = set()
    for files in by_dir.values():
        files.sort(key=lambda f: f.stat().st_size)
        small = [f for f in files if f.stat().st_size <= LIMIT]
        if small:
            picked.update({small[0], small[-1]})
    for p in (root / "vision2htn/planning_files").rglob("*.pddl"):
        if "pddl_problems" in str(p):
            picked.add(p)
    return sorted(str(p.relative_to(root)) for p in picked)


CASES = _collect()


def _both(src: Source) -> tuple[object, object]:
    fast = core.parse_source(src, use_fast=True)
    slow = core.parse_source(src, use_fast=False)
    assert fast.report.diagnostics == slow.report.diagnostics
    return to_dict(fast.node, spans=True), to_dict(slow.node, spans=True)


@pytest.mark.corpus
@pytest.mark.parametrize("rel", CASES or ["<no corpora>"])
def test_fast_path_identical_on_corpus(rel: str) -> None:
    root = require_corpora()
    a, b = _both(Source.from_path(root / rel))
    assert a == b


NAMES = st.sampled_from(["a", "B-1", "and", "domain", "7", "?x", "-", "=", ":init", "x.y", "when"])


@st.composite
def init_forms(draw: st.DrawFn) -> str:
    atoms = []
    for _ in range(draw(st.integers(0, 6))):
        if draw(st.integers(0, 9)) == 0:
            atoms.append(draw(st.sampled_from(["(= (f a) 3)", "(not (p a))", "()", "((p))", "(p (q))"])))
        else:
            words = draw(st.lists(NAMES, min_size=1, max_size=4))
            sep = draw(st.sampled_from([" ", "\n ", "  "]))
            atoms.append("(" + sep.join(words) + ")")
    return "(:init\n " + draw(st.sampled_from([" ", "\n"])).join(atoms) + ")"


@st.composite
def object_forms(draw: st.DrawFn) -> str:
    words = draw(st.lists(st.sampled_from(["a", "b", "-", "t", "(either t u)", "7", "?v", "and"]), max_size=10))
    return "(:objects " + " ".join(words) + ")"


@settings(max_examples=150, deadline=None)
@given(init_forms(), object_forms())
def test_fast_path_identical_on_generated_forms(init: str, objects: str) -> None:
    text = f"(define (problem p) (:domain d)\n {objects}\n {init})"
    a, b = _both(Source(text, "gen.hddl"))
    assert a == b


def _domains() -> list[str]:
    root = corpora_root()
    if root is None:
        return []
    picked: dict[Path, Path] = {}
    for p in sorted((root / "ipc2020").rglob("*.hddl")):
        if "domain" in p.name.lower():
            picked.setdefault(p.parent, p)  # one domain per folder
    files = [*picked.values(), *sorted((root / "vision2htn").rglob("*.hddl"))]
    files += sorted((root / "vision2htn/planning_files").glob("*/*.pddl"))
    return sorted(str(p.relative_to(root)) for p in files)


DOMAINS = _domains()


@pytest.mark.corpus
@pytest.mark.parametrize("rel", DOMAINS or ["<no corpora>"])
def test_whole_file_parse_identical_to_form_by_form(rel: str) -> None:
    root = require_corpora()
    src = Source.from_path(root / rel)
    whole = core.parse_source(src, use_whole=True)
    forms = core.parse_source(src, use_whole=False)
    assert whole.report.diagnostics == forms.report.diagnostics
    assert to_dict(whole.node, spans=True) == to_dict(forms.node, spans=True)
