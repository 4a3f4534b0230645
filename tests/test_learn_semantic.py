"""The semantic stage in the loop, over real HTTP (the loopback fake server): a valid Overcooked
domain that cannot hand items over is sent back with the planner's findings and repaired."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from budgets import BUDGET
from fake_llm_server import FakeLLMServer, text

import hddl
from vision2htn.learning import LearnStatus, learn
from vision2htn.transport import Transport

ROOT = Path(__file__).resolve().parent.parent
OC = ROOT / "examples" / "overcooked"
ENV = {"OPENAI_API_KEY": "sk-semantic-test"}
GOOD = (OC / "domain.hddl").read_text()
HANDOVER = OC / "problems" / "intermediate" / "handover-dish.pddl"


def drop_method(source: str, name: str) -> str:
    """``source`` without the method ``name`` (a balanced-parenthesis cut)."""
    i = source.index(f"(:method {name}\n")
    depth = 0
    for j in range(i, len(source)):
        depth += {"(": 1, ")": -1}.get(source[j], 0)
        if depth == 0:
            return source[:i] + source[j + 1:]
    raise AssertionError(name)


# valid HDDL whose methods never put anything on a table or take it from one
NO_HANDOVER = GOOD
for _m in ("m-bring-handover", "m-fetch-handover", "m-fetch-from-table"):
    NO_HANDOVER = drop_method(NO_HANDOVER, _m)
assert "drop-off-to-table ?" not in NO_HANDOVER.split("(:action")[0]

# the dish hand-over method walks both cooks but never puts the dish on the table or takes it
_STEPS = """      (t1 (go-to ?a ?la))
      (t2 (drop-off-to-table ?a ?t ?la ?d))
      (t3 (go-to ?b ?lb))
      (t4 (pick-up-from-table ?b ?t ?lb ?d))
      (t5 (go-to ?b ?lx))"""
assert _STEPS in GOOD
SKIPS_TABLE = GOOD.replace(_STEPS, """      (t1 (go-to ?a ?la))
      (t3 (go-to ?b ?lb))
      (t5 (go-to ?b ?lx))""")
for _m in ("m-fetch-handover", "m-fetch-from-table"):
    SKIPS_TABLE = drop_method(SKIPS_TABLE, _m)


@pytest.fixture
def server() -> Iterator[FakeLLMServer]:
    with FakeLLMServer() as srv:
        yield srv


def run(srv: FakeLLMServer, tmp_path: Path, **kw: object):  # type: ignore[no-untyped-def]
    t = Transport(cache=tmp_path / "cache.sqlite", env=ENV, base_urls={"openai": srv.base_url()},
                  sleep=lambda s: None)
    kw.setdefault("model", "openai:gpt-4o")
    # verdicts by a node budget, not the clock: the same under any load
    kw.setdefault("semantic_max_nodes", BUDGET)
    try:
        return learn(None, OC / "domain.pddl", tasks=OC / "tasks.pddl", transport=t, **kw)  # type: ignore[arg-type]
    finally:
        t.close()


def test_valid_domain_that_cannot_hand_over_is_repaired_semantically(server: FakeLLMServer, tmp_path: Path) -> None:
    assert hddl.validate(hddl.parse_domain(SKIPS_TABLE)).ok  # syntactically fine
    server.push(text(SKIPS_TABLE), text(GOOD))
    out = tmp_path / "run"
    lines: list[str] = []
    r = run(server, tmp_path, check_problems=[HANDOVER], out_dir=out, progress=lines.append)
    assert r.status is LearnStatus.CONSISTENT and r.valid and r.consistent
    assert [a.kind for a in r.attempts] == ["induction", "semantic-repair"]
    assert [a.status.value for a in r.attempts] == ["valid", "consistent"]
    # the semantic feedback the model got names the problem and the missing action
    prompt = server.requests[1].text
    assert "handover-dish" in prompt and "solved only with 2 inserted action(s)" in prompt
    assert "`(drop-off-to-table alex t1 a2 onion-soup)` after step 15" in prompt
    assert "`(pick-up-from-table bob t1 b1 onion-soup)` after step 15" in prompt
    assert "no method of any task uses `drop-off-to-table`, `pick-up-from-table`" in prompt
    assert "H973" in {d["code"] for d in r.attempts[0].diagnostics}
    first = r.attempts[0].semantic
    assert first is not None and not first.consistent and first.failed == 1
    assert r.attempts[1].semantic is not None and r.attempts[1].semantic.consistent
    assert "semantic" in r.attempts[0].stages and r.semantic_time_s > 0
    # recorded like a syntax repair
    assert (out / "attempts" / "02-semantic-repair.prompt.txt").read_text().count("drop-off-to-table") >= 1
    report = (out / "attempts" / "01-induction.report.txt").read_text()
    assert "semantic checks: 0 of 1 passed" in report and "problem handover-dish: solved with 2 inserted" in report
    saved = json.loads((out / "run.json").read_text())
    assert saved["status"] == "consistent" and saved["semantic_time_s"] > 0
    assert saved["settings"]["check_problems"] == ["handover-dish"]
    assert any("semantic 0/1 passed" in line for line in lines)


def test_semantic_off_and_no_semantic_rounds(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text(NO_HANDOVER))
    r = run(server, tmp_path, check_problems=[HANDOVER], semantic=False)
    assert r.status is LearnStatus.VALID and len(r.attempts) == 1 and r.attempts[0].semantic is None
    # the same induction prompt: its reply comes from the cache, checked this time
    r = run(server, tmp_path, check_problems=[HANDOVER], max_semantic_repairs=0)
    assert r.status is LearnStatus.VALID and len(r.attempts) == 1
    assert r.attempts[0].semantic is not None and not r.attempts[0].semantic.consistent
    assert "semantic check(s) failed" in r.message
    assert len(server.requests) == 1 and r.attempts[0].call is not None and r.attempts[0].call.cached


def test_semantic_repair_that_breaks_the_syntax_keeps_the_valid_domain(server: FakeLLMServer, tmp_path: Path) -> None:
    broken = GOOD.replace("(:task fetch-item :parameters (?a - agent ?i - item))", "")
    server.push(text(NO_HANDOVER), text(broken), text(broken + "\n; still"))
    r = run(server, tmp_path, check_problems=[HANDOVER], max_repairs=1, max_semantic_repairs=1)
    assert [a.kind for a in r.attempts] == ["induction", "semantic-repair", "repair"]
    assert [a.status.value for a in r.attempts] == ["valid", "invalid", "invalid"]
    # the valid (if inconsistent) first domain is the result, not the broken repair
    assert r.status is LearnStatus.VALID
    assert r.domain is not None and r.domain.task("fetch-item") is not None


def test_no_checks_no_semantic_stage(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text(NO_HANDOVER))
    r = run(server, tmp_path)
    assert r.status is LearnStatus.VALID and r.attempts[0].semantic is None and r.semantic_time_s == 0


def test_bad_check_problem_is_an_error_before_any_request(server: FakeLLMServer, tmp_path: Path) -> None:
    from vision2htn.learning import LearnError

    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (problem p) (:domain overcooked) (:objects a - agent")
    with pytest.raises(LearnError, match=r"bad\.pddl"):
        run(server, tmp_path, check_problems=[bad])
    with pytest.raises(LearnError, match=r"no \.pddl file"):
        run(server, tmp_path, check_problems=[tmp_path / "empty-dir"] if (tmp_path / "empty-dir").mkdir() is None else [])
    assert server.requests == []


def test_unsolvable_even_with_insertions_names_the_unused_actions(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text(NO_HANDOVER), text(GOOD))
    r = run(server, tmp_path, check_problems=[HANDOVER])
    assert r.status is LearnStatus.CONSISTENT
    prompt = server.requests[1].text
    assert "H971" in prompt and "unsolvable by the hierarchy (not even with 4 inserted action(s))" in prompt
    assert "no method of any task uses `pick-up-from-table`, `drop-off-to-table`" in prompt


def test_demonstration_trace_drives_a_semantic_repair(server: FakeLLMServer, tmp_path: Path) -> None:
    bw = ROOT / "examples" / "blocksworld"
    good = (bw / "domain.hddl").read_text()
    i = good.index("(:method m-grab-from-block")
    depth, j = 0, i
    for j in range(i, len(good)):
        depth += {"(": 1, ")": -1}.get(good[j], 0)
        if depth == 0:
            break
    lacking = good[:i] + good[j + 1:]
    server.push(text(lacking), text(good))
    video = bw / "demos" / "basic" / "reverse-three" / "demo.mp4"  # trace.json lies beside it
    t = Transport(cache=tmp_path / "c.sqlite", env=ENV, base_urls={"openai": server.base_url()})
    try:
        r = learn([video], bw / "domain.pddl", model="openai:gpt-4o", transport=t, max_frames=3,
                  semantic_max_nodes=BUDGET)
    finally:
        t.close()
    assert r.status is LearnStatus.CONSISTENT
    assert [a.kind for a in r.attempts] == ["induction", "semantic-repair"]
    assert r.settings["traces"] == ["reverse-three"]
    prompt = server.requests[1].text
    assert "H970" in prompt and "demo `reverse-three`" in prompt
    assert "step 4, `(stack B C)`, is not explained" in prompt


def test_flawed_check_problem_is_left_out_with_a_note(server: FakeLLMServer, tmp_path: Path) -> None:
    flawed = tmp_path / "flawed.pddl"
    flawed.write_text(HANDOVER.read_text().replace("(pot-idle pot1)", "(pot-idle pot1) (pot-idle pot9)"))
    server.push(text(GOOD))
    lines: list[str] = []
    r = run(server, tmp_path, check_problems=[flawed, HANDOVER], progress=lines.append)
    assert r.status is LearnStatus.CONSISTENT
    assert r.settings["check_problems"] == ["handover-dish"]
    assert any("flawed.pddl: not used for the semantic checks" in n and "pot9" in n for n in r.input_notes)
    assert any("pot9" in line for line in lines)


def test_undecided_check_is_neither_a_pass_nor_repaired(server: FakeLLMServer, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A planner that runs out of its share of the budget proves nothing: the domain is not
    consistent, but no semantic repair is asked for (no verdict depends on the clock here: the
    planner is replaced by one that always reports a timeout)."""
    monkeypatch.setattr(hddl, "plan", lambda *a, **k: hddl.PlanResult(hddl.PlanStatus.TIMEOUT, message="limit"))
    server.push(text(GOOD))
    r = run(server, tmp_path, check_problems=[HANDOVER])
    assert r.status is LearnStatus.VALID and len(r.attempts) == 1 and len(server.requests) == 1
    sem = r.attempts[0].semantic
    assert sem is not None and not sem.consistent and sem.failed == 0 and sem.undecided == 1
    assert "H972" in {d["code"] for d in r.attempts[0].diagnostics}
    assert "0 of 1 semantic check(s) failed, 1 undecided" in r.message


def test_check_out_of_its_node_budget_is_undecided(server: FakeLLMServer, tmp_path: Path) -> None:
    """The real planner with a node budget too small to decide: undecided, said in nodes."""
    server.push(text(GOOD))
    r = run(server, tmp_path, check_problems=[HANDOVER], semantic_max_nodes=2)
    assert r.status is LearnStatus.VALID and len(server.requests) == 1
    sem = r.attempts[0].semantic
    assert sem is not None and sem.undecided == 1 and sem.failed == 0
    assert sem.lines == ["problem handover-dish: no plan within 2 nodes"]
    assert r.settings["semantic_max_nodes"] == 2
