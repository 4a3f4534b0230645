"""The integer-keyed LALR loop (hddl/parsing/driver.py) over Lark's own table gives exactly what
Lark's driver gives — nodes with their spans, and every diagnostic (the loop hands any error to
Lark's driver) — on the corpus, on every error fixture and on generated text."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import corpora_root, require_corpora
from hddl.export import to_dict
from hddl.parsing import core
from hddl.source import Source

FIX = Path(__file__).parent / "fixtures" / "parse"
ROOT = Path(__file__).resolve().parent.parent


def _both(src: Source) -> tuple[object, object]:
    ours = core.parse_source(src, use_driver=True)
    lark = core.parse_source(src, use_driver=False)
    mine = [(d.code, d.severity, d.message, d.span, d.hint, d.context) for d in ours.report]
    theirs = [(d.code, d.severity, d.message, d.span, d.hint, d.context) for d in lark.report]
    assert mine == theirs
    return to_dict(ours.node, spans=True), to_dict(lark.node, spans=True)


def _corpus() -> list[str]:
    root = corpora_root()
    if root is None:
        return []
    by_dir: dict[Path, list[Path]] = {}
    for p in (root / "ipc2020").rglob("*.hddl"):
        if "/plans/" not in str(p):
            by_dir.setdefault(p.parent, []).append(p)
    picked: set[Path] = set()
    for files in by_dir.values():
        domains = [f for f in files if "domain" in f.name.lower()]
        problems = sorted((f for f in files if f not in domains), key=lambda f: f.stat().st_size)
        picked.update(domains[:2])
        picked.update(problems[:1])
    picked.update((root / "vision2htn").rglob("*.hddl"))
    picked.update((root / "vision2htn/planning_files").glob("*/*.pddl"))
    return sorted(str(p.relative_to(root)) for p in picked)


CORPUS = _corpus()


@pytest.mark.corpus
@pytest.mark.parametrize("rel", CORPUS or ["<no corpora>"])
def test_driver_identical_on_corpus(rel: str) -> None:
    root = require_corpora()
    a, b = _both(Source.from_path(root / rel))
    assert a == b


FILES = sorted(p for p in FIX.rglob("*") if p.suffix in (".hddl", ".pddl")) + sorted(
    (ROOT / "examples").rglob("*.hddl")
)


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(ROOT)) for p in FILES])
def test_driver_identical_on_fixtures_and_examples(path: Path) -> None:
    text = path.read_text(encoding="utf-8", errors="replace")
    for variant in (text, text.replace(":parameters", ":parameters )", 1), text.replace(")", "", 3)):
        a, b = _both(Source(variant, str(path)))
        assert a == b


_WORDS = ["(", ")", "(", ")", "(", ")", "define", "domain", "problem", "tasks", "d", ":predicates",
          ":action", ":method", ":task", ":parameters", ":parameter", ":precondition", ":effect",
          ":subtasks", ":ordered-subtasks", ":ordering", ":init", ":objects", ":htn", ":goal", "and",
          "not", "or", "forall", "exists", "when", "imply", "=", "<", ">", "-", "?x", "?y", "a", "b",
          "1", "2.5", ":typing", "either", "increase", "(total-cost)", ":requirements", ":types",
          ":constants", ":causallinks", "sortof", "t1", "(p ?x)", "(q a b)"]


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(_WORDS), max_size=60), st.sampled_from(["domain", "problem", "tasks"]))
def test_driver_identical_on_generated_text(words: list[str], kind: str) -> None:
    text = f"(define ({kind} x) " + " ".join(words)
    a, b = _both(Source(text, "gen.hddl"))
    assert a == b


_DECLS = [
    "(:action a :parameters (?x ?y - t) :precondition (and (p ?x) (not (= ?x ?y))) :effect (and (q ?x) (not (p ?y))))",
    "(:task t :parameters (?x - (either a b)))",
    "(:method m :parameters (?x) :task (t ?x) :precondition (p ?x) :subtasks (and (s1 (a ?x)) (s2 (t ?x))) :ordering (and (< s1 s2)))",
    "(:method m2 :parameters () :task (t) :ordered-subtasks (and (a) (b)))",
    "(:action w :effect (forall (?z) (when (p ?z) (and (q ?z) (increase (total-cost) 1)))))",
    "(:predicates (p ?x) (q ?x ?y - t) (domain ?x))",
    "(:functions (total-cost) - number (f ?x))",
    "(:types a b - t c)",
]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(_DECLS), min_size=1, max_size=8))
def test_driver_identical_on_generated_domains(decls: list[str]) -> None:
    text = "(define (domain d) (:requirements :typing :hierarchy)\n " + "\n ".join(decls) + ")"
    a, b = _both(Source(text, "gen.hddl"))
    assert a == b
