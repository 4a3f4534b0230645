"""The study's real model outputs, served as replies: the loop extracts, merges and validates
each without crashing, and what it reports is consistent (one case per corpus file)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fake_llm_server import FakeLLMServer, text

import hddl
from conftest import corpora_root, require_corpora
from vision2htn.learning import LearnStatus, learn
from vision2htn.transport import Transport

_root = corpora_root()
SAMPLES = sorted((_root / "vision2htn" / "outputs-sample").glob("*.hddl")) if _root else []


@pytest.fixture(scope="module")
def server() -> Iterator[FakeLLMServer]:
    with FakeLLMServer() as srv:
        yield srv


@pytest.mark.corpus
@pytest.mark.parametrize("sample", SAMPLES or [None], ids=[p.name for p in SAMPLES] or ["no-corpora"])
def test_study_output_through_the_loop(server: FakeLLMServer, sample: Path | None) -> None:
    root = require_corpora()
    assert sample is not None
    dom = sample.name.split("_")[0]
    pddl_path = root / "vision2htn" / "planning_files" / dom / f"{dom}_domain.pddl"
    server.push(text(sample.read_text()))
    t = Transport(cache_mode="off", env={"OPENAI_API_KEY": "k"}, base_urls={"openai": server.base_url()})
    r = learn(None, pddl_path, model="openai:gpt-4o", transport=t, max_repairs=0)
    t.close()
    assert r.status in (LearnStatus.VALID, LearnStatus.INVALID)
    (att,) = r.attempts
    assert att.merge == "full"  # every sample repeats the actions
    assert not [n for n in att.merge_notes if n.kind.startswith("action")]  # and keeps them
    assert r.domain is not None and r.domain_text is not None
    pddl = hddl.parse_domain(pddl_path.read_text())
    assert [a.name for a in r.domain.actions] == [a.name for a in pddl.actions]
    assert hddl.parse_domain(r.domain_text).name == pddl.name
    assert (r.status is LearnStatus.VALID) == (att.errors == 0)
