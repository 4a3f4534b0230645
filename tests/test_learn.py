"""The learning loop over real HTTP (the loopback fake server): repair, merge, cache, resume."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import threading
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from fake_llm_server import FakeLLMServer, error, text

import hddl
from vision2htn.learning import LearnError, LearnResult, LearnStatus, learn, merge
from vision2htn.transport import Transport

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
SECRET = "sk-learn-test-SECRET-0987654321"
ENV = {"OPENAI_API_KEY": SECRET, "ANTHROPIC_API_KEY": SECRET, "GEMINI_API_KEY": SECRET}
GOOD = (BW / "domain.hddl").read_text()
# drops the declaration of the helper task grab: its methods and its use become errors
BROKEN = GOOD.replace("(:task grab :parameters (?x - block))", "")
assert BROKEN != GOOD


@pytest.fixture
def server() -> Iterator[FakeLLMServer]:
    with FakeLLMServer() as srv:
        yield srv


@pytest.fixture
def demo(tmp_path: Path) -> Path:
    """A frame folder of six distinct images."""
    d = tmp_path / "demo1"
    d.mkdir()
    for i in range(6):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:, : 10 * (i + 1)] = (30 * i, 200 - 20 * i, 90)
        cv2.imwrite(str(d / f"frame_{i:02d}.png"), img)
    return d


def transport(srv: FakeLLMServer, tmp_path: Path, mode: str = "read-write") -> Transport:
    return Transport(
        cache=tmp_path / "cache.sqlite",
        cache_mode=mode,
        env=ENV,
        base_urls={p: srv.base_url(p) for p in ("openai", "anthropic", "gemini", "openai-responses")},
        sleep=lambda s: None,
    )


def run(srv: FakeLLMServer, tmp_path: Path, demos: object = None, **kw: object):  # type: ignore[no-untyped-def]
    kw.setdefault("model", "openai:gpt-4o")
    t = kw.pop("transport", None) or transport(srv, tmp_path, str(kw.pop("mode", "read-write")))
    try:
        return learn(demos, BW / "domain.pddl", transport=t, **kw)  # type: ignore[arg-type]
    finally:
        t.close()


def test_broken_then_fixed_is_repaired_over_http(server: FakeLLMServer, tmp_path: Path, demo: Path) -> None:
    server.push(text("Here is the domain:\n```lisp\n" + BROKEN + "\n```"), text(GOOD))
    out = tmp_path / "run"
    lines: list[str] = []
    r = run(server, tmp_path, [demo], tasks=BW / "tasks.pddl", out_dir=out, progress=lines.append)
    assert r.status is LearnStatus.VALID and r.valid
    assert [a.kind for a in r.attempts] == ["induction", "repair"]
    assert [a.status.value for a in r.attempts] == ["invalid", "valid"]
    # what the server received: the model, the frames, the tasks, then the validator's errors
    first, second = server.requests
    assert first.model == second.model == "gpt-4o"
    assert len(first.images) == 6 and all(img[:2] == b"\xff\xd8" for img in first.images)
    assert "make-on-table" in first.text and "Demonstration 1 (demo1)" in first.text
    assert second.images == []
    assert "H115" in second.text and "'grab' is neither a declared task nor an action" in second.text
    assert "(t3 (grab ?x))" in second.text  # the offending line is quoted
    # the result: the final domain as AST and text, per-call usage, cost, record on disk
    assert isinstance(r.domain, hddl.Domain) and r.domain.task("grab") is not None
    assert hddl.parse_domain(r.domain_text).name == "blocksworld"
    assert r.usage.input_tokens == 2400 and r.cost_usd is not None and r.cost_usd > 0
    assert r.requests_sent == 2 and r.learner == "model" and r.model == "openai:gpt-4o"
    loaded = LearnResult.load(out)
    assert loaded.status is LearnStatus.VALID and loaded.domain == r.domain
    assert loaded.attempts == r.attempts
    saved = json.loads((out / "run.json").read_text())
    assert saved["status"] == "valid" and len(saved["attempts"]) == 2
    assert (out / "domain.hddl").read_text() == r.domain_text
    names = sorted(p.name for p in (out / "attempts").iterdir())
    assert "01-induction.reply.txt" in names and "02-repair.prompt.txt" in names
    assert "[image] Demonstration 1" in (out / "attempts" / "01-induction.prompt.txt").read_text()
    assert any("repair: valid" in line for line in lines)
    assert r.attempts[0].prompt_digest and r.attempts[0].images == 6


def test_rerun_sends_no_request(server: FakeLLMServer, tmp_path: Path, demo: Path) -> None:
    server.push(text(BROKEN), text(GOOD))
    a = run(server, tmp_path, [demo], out_dir=tmp_path / "a")
    b = run(server, tmp_path, [demo], out_dir=tmp_path / "b")
    assert len(server.requests) == 2
    assert a.status is b.status is LearnStatus.VALID
    assert b.requests_sent == 0 and all(x.call and x.call.cached for x in b.attempts)
    assert a.domain_text == b.domain_text
    assert [x.prompt_digest for x in a.attempts] == [x.prompt_digest for x in b.attempts]


KILL_SCRIPT = textwrap.dedent(
    """
    import sys
    from vision2htn.learning import learn
    from vision2htn.transport import Transport
    url, cache, demo, domain, out = sys.argv[1:]
    t = Transport(cache=cache, env={"OPENAI_API_KEY": "sk-kill"}, base_urls={"openai": url})
    learn([demo], domain, model="openai:gpt-4o", transport=t, out_dir=out)
    """
)


def test_killed_run_loses_no_reply_and_rerun_resends_nothing(
    server: FakeLLMServer, tmp_path: Path, demo: Path
) -> None:
    """A real kill: the learner process is killed while its second request is in flight."""
    server.push(text(BROKEN))
    killed = threading.Event()
    proc_box: list[subprocess.Popen[bytes]] = []

    def on_request(rec: object) -> None:
        if len(server.requests) == 2:
            proc_box[0].kill()
            proc_box[0].wait(30)
            killed.set()

    server.on_request = on_request
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", KILL_SCRIPT, server.base_url(), str(tmp_path / "cache.sqlite"), str(demo), str(BW / "domain.pddl"), str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    proc_box.append(proc)
    assert killed.wait(60), proc.stderr.read().decode() if proc.stderr else ""
    proc.wait(30)
    assert proc.returncode != 0
    # the completed first reply is on disk: in the run folder and in the cache
    assert (out / "attempts" / "01-induction.reply.txt").read_text() == BROKEN
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    # the rerun asks only for the repair that never completed
    server.on_request = None
    server.push(text(GOOD))
    before = len(server.requests)
    r = run(server, tmp_path, [demo], out_dir=out)
    assert r.status is LearnStatus.VALID
    assert len(server.requests) - before == 1
    assert r.attempts[0].call is not None and r.attempts[0].call.cached
    assert "H115" in server.requests[-1].text


def test_partial_reply_is_merged_with_the_pddl_domain(server: FakeLLMServer, tmp_path: Path) -> None:
    d = hddl.parse_domain(GOOD)
    only_hierarchy = "\n".join(
        [hddl.dumps(t) for t in d.tasks] + [hddl.dumps(m) for m in d.methods]
    )
    server.push(text(only_hierarchy))
    r = run(server, tmp_path)
    assert r.status is LearnStatus.VALID
    assert r.attempts[0].merge == "partial"
    assert r.domain is not None and [a.name for a in r.domain.actions] == ["pickup", "putdown", "unstack", "stack"]
    assert ":hierarchy" in r.domain.requirements
    # no visual input: no images, and the prompt says so
    assert server.requests[0].images == [] and "No demonstrations" in server.requests[0].text


def test_changed_and_invented_actions_are_reported(server: FakeLLMServer, tmp_path: Path) -> None:
    changed = GOOD.replace(
        ":effect (and (not (holding ?x)) (on-table ?x) (clear ?x) (hand-empty))",
        ":effect (and (not (holding ?x)) (on-table ?x) (hand-empty))",
    ).replace("(t1 (pickup ?x))", "(t1 (teleport ?x))")
    invented = changed.replace(
        "(:action stack", "(:action teleport :parameters (?x - block) :effect (holding ?x))\n  (:action stack"
    )
    server.push(text(invented), text(GOOD))
    r = run(server, tmp_path, max_repairs=1)
    notes = {(n.kind, n.name) for n in r.attempts[0].merge_notes}
    assert ("action-changed", "putdown") in notes and ("action-added", "teleport") in notes
    assert r.attempts[0].status.value == "invalid"  # teleport was removed, its use is an error
    assert "teleport" in server.requests[1].text and "action added" in server.requests[1].text
    assert r.status is LearnStatus.VALID


def test_no_hddl_then_fixed(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text("I cannot see any blocks, sorry."), text(GOOD))
    r = run(server, tmp_path)
    assert [a.status.value for a in r.attempts] == ["no_hddl", "valid"]
    assert "No HDDL domain could be found" in server.requests[1].text
    assert "I cannot see any blocks" in server.requests[1].text


def test_truncated_reply_is_reported_and_repaired(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text(GOOD[: len(GOOD) // 2], truncated=True), text(GOOD))
    r = run(server, tmp_path)
    assert r.attempts[0].truncated and r.attempts[0].status.value == "invalid"
    assert "cut off" in server.requests[1].text
    assert r.status is LearnStatus.VALID


def test_repairs_run_out(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(*[text(BROKEN)] * 3)
    r = run(server, tmp_path, max_repairs=2, out_dir=tmp_path / "out")
    assert r.status is LearnStatus.INVALID and len(r.attempts) == 3
    assert r.domain_text is not None and (tmp_path / "out" / "domain.hddl").exists()
    assert r.attempts[-1].errors > 0
    # attempts 2 and 3 send the same repair prompt: the third is a fresh sample, not the cache
    assert len(server.requests) == 3
    assert len({a.prompt_digest for a in r.attempts}) == 3
    # a later run into the same folder leaves no files of the earlier one behind
    server.push(text(GOOD))
    again = run(server, tmp_path, max_repairs=2, out_dir=tmp_path / "out", mode="off", force=True)
    assert again.status is LearnStatus.VALID
    assert sorted(p.name.split(".")[0] for p in (tmp_path / "out" / "attempts").iterdir()) == ["01-induction"] * 4


def test_quota_error_stops_without_retry(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(error("quota"))
    r = run(server, tmp_path, out_dir=tmp_path / "out")
    assert r.status is LearnStatus.PROVIDER_ERROR and len(server.requests) == 1
    assert r.attempts[0].error and "quota" in r.attempts[0].error
    assert json.loads((tmp_path / "out" / "run.json").read_text())["status"] == "provider_error"


def test_rate_limit_inside_the_loop_is_retried(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(error("rate_limit", retry_after=2), text(GOOD))
    lines: list[str] = []
    r = run(server, tmp_path, progress=lines.append)
    assert r.status is LearnStatus.VALID
    assert any("rate_limit (HTTP 429)" in line and "in 2.0 s" in line for line in lines), lines
    assert r.attempts[0].call is not None and [h.status for h in r.attempts[0].call.http] == [429, 200]


def test_missing_key_is_an_error_before_any_request(server: FakeLLMServer, tmp_path: Path) -> None:
    t = Transport(cache_mode="off", env={}, base_urls={"anthropic": server.base_url()})
    with pytest.raises(LearnError, match="ANTHROPIC_API_KEY is not set"):
        learn(None, BW / "domain.pddl", model="anthropic:claude-sonnet-4-5", transport=t)
    assert server.requests == []


def test_replay_mode_miss_sends_nothing(server: FakeLLMServer, tmp_path: Path) -> None:
    r = run(server, tmp_path, mode="replay")
    assert r.status is LearnStatus.PROVIDER_ERROR and "replay" in (r.attempts[0].error or "")
    assert server.requests == []


@pytest.mark.parametrize("spec", ["anthropic:claude-sonnet-4-5", "gemini:gemini-2.5-pro", "openai-responses:gpt-5"])
def test_other_providers_and_a_separate_repair_model(
    server: FakeLLMServer, tmp_path: Path, demo: Path, spec: str
) -> None:
    server.push(text(BROKEN), text(GOOD))
    r = run(server, tmp_path, [demo], model=spec, repair_model="openai:gpt-4o")
    assert r.status is LearnStatus.VALID
    assert server.requests[0].wire != "openai" and server.requests[1].wire == "openai"
    assert len(server.requests[0].images) == 6
    assert r.attempts[1].model == "openai:gpt-4o"


def test_secrets_never_reach_the_run_folder_or_cache(server: FakeLLMServer, tmp_path: Path, demo: Path) -> None:
    server.push(text(BROKEN), text(GOOD))
    run(server, tmp_path, [demo], out_dir=tmp_path / "out")
    assert server.requests[0].headers["authorization"] == f"Bearer {SECRET}"
    for p in tmp_path.rglob("*"):
        if p.is_file():
            assert SECRET.encode() not in p.read_bytes(), p


def test_bad_inputs_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(LearnError, match="cannot read the PDDL domain"):
        learn(None, tmp_path / "missing.pddl", model="openai:gpt-4o", env=ENV, cache_mode="off")
    with pytest.raises(LearnError, match="unknown model spec"):
        learn(None, BW / "domain.pddl", model="gpt-4o", env=ENV, cache_mode="off")
    with pytest.raises(LearnError, match=r"no such|not found|missing|does not exist"):
        learn([tmp_path / "no-such-demo"], BW / "domain.pddl", model="openai:gpt-4o", env=ENV, cache_mode="off")
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain d) (:action a :parameters (?x)")
    with pytest.raises(LearnError, match="has errors"):
        learn(None, bad, model="openai:gpt-4o", env=ENV, cache_mode="off")


# --- merge -------------------------------------------------------------------------------


PDDL = hddl.parse_domain((BW / "domain.pddl").read_text())


def test_merge_adds_new_predicates_and_keeps_given_ones() -> None:
    reply = hddl.parse_domain(
        """(define (domain whatever)
             (:predicates (on ?a - block) (goal-on ?x - block ?y - block))
             (:task t :parameters (?x - block))
             (:method m :parameters (?x - block) :task (t ?x) :ordered-subtasks (pickup ?x)))"""
    )
    m = merge(reply, PDDL)
    assert m.kind == "partial" and m.domain.name == "blocksworld"
    kinds = {(n.kind, n.name) for n in m.notes}
    assert ("predicate-added", "goal-on") in kinds and ("predicate-changed", "on") in kinds
    assert m.domain.predicate("on") == PDDL.predicate("on")
    assert ("domain-renamed", "whatever") in kinds


def test_merge_full_reply_restores_missing_actions() -> None:
    d = hddl.parse_domain(GOOD)
    no_stack = hddl.Domain(d.name, d.requirements, d.types, d.constants, d.predicates, d.functions, d.tasks, d.methods, d.actions[:3])
    m = merge(no_stack, PDDL)
    assert m.kind == "full"
    assert [(n.kind, n.name) for n in m.notes] == [("action-missing", "stack")]
    assert len(m.domain.actions) == 4
    assert merge(d, PDDL).notes == []  # the reference domain matches its PDDL domain


def test_repeated_repair_prompts_replay_deterministically(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(*[text(BROKEN)] * 4)
    a = run(server, tmp_path, max_repairs=3)
    b = run(server, tmp_path, max_repairs=3)
    assert len(server.requests) == 4 and b.requests_sent == 0
    assert [x.prompt_digest for x in a.attempts] == [x.prompt_digest for x in b.attempts]


def test_flawed_tasks_file_is_reported_not_fatal(server: FakeLLMServer, tmp_path: Path) -> None:
    flawed = tmp_path / "tasks.pddl"
    flawed.write_text((BW / "tasks.pddl").read_text().replace(":parameters", ":parameter", 1))
    server.push(text(GOOD))
    lines: list[str] = []
    r = run(server, tmp_path, tasks=flawed, progress=lines.append)
    assert r.status is LearnStatus.VALID
    assert any("H006" in n for n in r.input_notes) and any("H006" in line for line in lines)
    assert "make-on-table" in server.requests[0].text


def test_importing_submodules_keeps_the_api_functions() -> None:
    """Importing the stages' modules must not hide the API functions of the same names."""
    code = (
        "import vision2htn.learning, vision2htn.evaluation, hddl.validation.command, "
        "hddl.verification, hddl, vision2htn, sys; "
        "sys.exit(0 if all(callable(f) for f in (hddl.validate, hddl.verify, vision2htn.learn, "
        "vision2htn.evaluate)) else 1)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=600).returncode == 0


@pytest.mark.live
def test_external_backend_findings_go_to_repair(
    server: FakeLLMServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The shipped pandaPIparser (issue 12: no stand-in written from documentation) checks a
    reply the native validator accepts: PANDA's grammar has no ``either`` in parameter lists,
    and its finding alone reaches the repair prompt, without its banner."""
    from conftest import live_panda_parser

    monkeypatch.setenv("HDDL_PANDA_PARSER", live_panda_parser())
    either = GOOD.replace("(?x - block)", "(?x - (either block))", 1)
    assert either != GOOD
    server.push(text(either), text(GOOD))
    r = run(server, tmp_path, backends=("native", "panda"))
    assert [a.status.value for a in r.attempts] == ["invalid", "valid"]
    assert [d["code"] for d in r.attempts[0].diagnostics if d["severity"] == "error"] == ["H952"]
    prompt = server.requests[1].text
    assert "pandaPIparser: parse error in line" in prompt and "expecting NAME" in prompt
    for noise in ("configured as follows", "Colors in output", "\x1b"):
        assert noise not in prompt
    assert r.status is LearnStatus.VALID


def test_missing_external_tool_is_an_info(server: FakeLLMServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HDDL_ANALYZER", str(tmp_path / "not-installed"))
    monkeypatch.setenv("PATH", str(tmp_path))
    server.push(text(GOOD))
    r = run(server, tmp_path, backends=("native", "hddl-parser"))
    assert r.status is LearnStatus.VALID
    assert "H961" in {d["code"] for d in r.attempts[0].diagnostics}
    with pytest.raises(LearnError, match="unknown validation backend"):
        run(server, tmp_path, backends=("native", "fast-downward"))


def test_unusable_cache_is_an_error_before_any_request(server: FakeLLMServer, tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    t = Transport(cache=tmp_path / "file" / "c.sqlite", env=ENV, base_urls={"openai": server.base_url()})
    with pytest.raises(LearnError, match="cannot open the reply cache"):
        learn(None, BW / "domain.pddl", model="openai:gpt-4o", transport=t)
    assert server.requests == []
