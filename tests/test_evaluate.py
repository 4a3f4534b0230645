"""vision2htn.evaluate: goal problems, planning, verification, statuses, journal and resume,
the process-pool runner (dead and hung workers), file-name factors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
import vision2htn
from vision2htn.evaluation import (
    Evaluation,
    EvaluationError,
    ProblemResult,
    ProblemStatus,
    _Job,
    _run_jobs,
    _solve,
    discover_domain_files,
    evaluate,
    parse_output_name,
    problem_files,
    read_jsonl,
)

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
FIX = Path(__file__).parent / "fixtures" / "evaluate"


def _basic(tmp_path: Path, names: tuple[str, ...] = ("tower-of-three", "reverse-three",
                                                     "unstack-all")) -> Path:
    """A problem folder with a few basic example problems (fast to solve)."""
    root = tmp_path / "problems"
    (root / "basic").mkdir(parents=True)
    for n in names:
        shutil.copy(BW / "problems" / "basic" / f"{n}.pddl", root / "basic")
    return root


def test_reference_domain_solves_with_task_mapping(tmp_path: Path) -> None:
    out = tmp_path / "eval.jsonl"
    seen: list[ProblemResult] = []
    ev = vision2htn.evaluate(BW / "domain.hddl", _basic(tmp_path), tasks=BW / "tasks.pddl",
                             pddl_domain=BW / "domain.pddl", jobs=2, timeout=None, max_nodes=BUDGET, out=out,
                             on_result=seen.append)
    assert isinstance(ev, Evaluation)
    assert [r.name for r in ev.results] == ["reverse-three", "tower-of-three", "unstack-all"]
    assert all(r.status is ProblemStatus.SOLVED for r in ev.results), ev.table()
    assert all(r.plan_length and r.plan_length > 0 for r in ev.results)
    assert ev.success_rate("basic") == 1.0 and ev.success_rate("hard") is None
    d = ev.domain
    assert d.parsed and d.valid and d.n_tasks and d.n_methods and d.n_actions == 4
    assert d.unused_actions == []
    assert len(seen) == 3
    # the journal ends complete and in the evaluation's order
    lines = read_jsonl(out)
    assert [x["name"] for x in lines] == ["reverse-three", "tower-of-three", "unstack-all"]
    assert all(x["problem"].startswith(str(tmp_path / "problems")) for x in lines)
    # resuming reuses every result: nothing is planned again
    again: list[ProblemResult] = []
    ev2 = evaluate(BW / "domain.hddl", _basic(tmp_path / "x"), tasks=BW / "tasks.pddl",
                   pddl_domain=BW / "domain.pddl", jobs=2, timeout=None, max_nodes=BUDGET, out=out,
                   on_result=again.append)
    # other problem paths: nothing reused
    assert len(again) == 3 and ev2.success_rate("basic") == 1.0
    ev3 = evaluate(BW / "domain.hddl", tmp_path / "problems", tasks=BW / "tasks.pddl",
                   pddl_domain=BW / "domain.pddl", jobs=2, timeout=None, max_nodes=BUDGET, out=out,
                   on_result=again.append)
    assert len(again) == 3
    assert [r.model_dump(exclude={"wall"}) for r in ev3.results] == [
        r.model_dump(exclude={"wall"}) for r in ev.results]
    # the JSON round-trips
    ev.write(tmp_path / "ev.json")
    assert Evaluation.read(tmp_path / "ev.json") == ev


def test_flawed_problems_are_not_counted(tmp_path: Path) -> None:
    root = _basic(tmp_path, ("tower-of-three",))
    shutil.copy(FIX / "undeclared_object.pddl", root / "basic")
    shutil.copy(FIX / "syntax_error.pddl", root / "basic")
    ev = evaluate(BW / "domain.hddl", root, tasks=BW / "tasks.pddl",
                  pddl_domain=BW / "domain.pddl", jobs=2, timeout=None, max_nodes=BUDGET, strict_problems=True)
    by = {r.name: r for r in ev.results}
    assert by["tower-of-three"].status is ProblemStatus.SOLVED
    u = by["undeclared_object"]
    assert u.status is ProblemStatus.FLAWED_PROBLEM
    assert u.diagnostics and u.diagnostics[0].code == "H940" and u.diagnostics[0].line == 5
    assert "ghost" in u.message
    s = by["syntax_error"]
    assert s.status is ProblemStatus.FLAWED_PROBLEM and s.diagnostics[0].code.startswith("H0")
    basic = ev.sets[0]
    assert (basic.problems, basic.counted, basic.solved, basic.flawed) == (3, 1, 1, 2)
    assert basic.success_rate == 1.0
    assert basic.statuses == {"flawed-problem": 2, "solved": 1}


def test_invalid_domain_is_not_planned(tmp_path: Path) -> None:
    root = _basic(tmp_path, ("tower-of-three",))
    shutil.copy(FIX / "undeclared_object.pddl", root / "basic")
    ev = evaluate(FIX / "domain_bad.hddl", root, pddl_domain=BW / "domain.pddl", jobs=1,
                  timeout=None, max_nodes=BUDGET, strict_problems=True)
    assert ev.domain.parsed and not ev.domain.valid and ev.domain.errors >= 1
    assert any(x.severity == "error" for x in ev.domain.diagnostics)
    assert sorted(ev.domain.unused_actions) == ["pickup"]
    by = {r.name: r.status for r in ev.results}
    # the flawed problem stays flawed; the sound one counts against the domain
    assert by == {"tower-of-three": ProblemStatus.INVALID_DOMAIN,
                  "undeclared_object": ProblemStatus.FLAWED_PROBLEM}
    assert ev.success_rate("basic") == 0.0


def test_unparseable_domain(tmp_path: Path) -> None:
    bad = tmp_path / "bad.hddl"
    bad.write_text("(define (domain d) (:action a :parameters (?x)")
    ev = evaluate(bad, _basic(tmp_path, ("tower-of-three",)), jobs=1, timeout=None, max_nodes=BUDGET)
    assert not ev.domain.parsed and ev.domain.n_tasks is None
    assert ev.domain.diagnostics and ev.domain.diagnostics[0].line == 1
    assert ev.results[0].status is ProblemStatus.INVALID_DOMAIN


def test_plan_rejected_by_the_verifier(monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process: a verifier that rejects the plan turns SOLVED into PLAN_REJECTED."""
    from hddl import codes

    job = _Job(index=0, level="basic", problem=str(BW / "problems/basic/tower-of-three.pddl"),
               domain_text=(BW / "domain.hddl").read_text(), domain_file=str(BW / "domain.hddl"),
               digest="d", tasks_text=(BW / "tasks.pddl").read_text(), tasks_file=None,
               pddl_text=None, pddl_file=None, roots="auto", planner="embedded", timeout=None,
               memory_mb=None, check_only=False, key="k", max_nodes=BUDGET)
    assert _solve(job).status is ProblemStatus.SOLVED
    monkeypatch.setattr(hddl, "verify", lambda d, p, plan: hddl.Report(
        [codes.make("H905", "step 1 is not executable")]))
    res = _solve(job)
    assert res.status is ProblemStatus.PLAN_REJECTED
    assert res.plan_length and res.diagnostics[0].code == "H905"


def _jobs(names: list[str], timeout: float = 60) -> list[_Job]:
    return [_Job(index=i, level="basic", problem=f"/p/{n}.pddl", domain_text="", domain_file=None,
                 digest="", tasks_text=None, tasks_file=None, pddl_text=None, pddl_file=None,
                 roots="auto", planner="embedded", timeout=timeout, memory_mb=None,
                 check_only=False, key="k") for i, n in enumerate(names)]


def test_runner_survives_a_dying_worker(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(FIX))
    import workers

    got: list[str] = []
    res = _run_jobs(_jobs(["a", "crash", "b", "c"]), 2, lambda j, r: got.append(r.name),
                    worker=workers.crash_on_named)
    assert {i: r.status for i, r in res.items()} == {
        0: ProblemStatus.SOLVED, 1: ProblemStatus.ERROR, 2: ProblemStatus.SOLVED,
        3: ProblemStatus.SOLVED}
    assert "died" in res[1].message
    assert sorted(got) == ["a", "b", "c", "crash"]


def test_runner_kills_a_hung_worker(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(FIX))
    import workers

    res = _run_jobs(_jobs(["hang", "a", "b"], timeout=0.5), 2, lambda j, r: None,
                    worker=workers.hang_on_named, grace=10.0)
    assert res[0].status is ProblemStatus.TIMEOUT and "ignored" in res[0].message
    assert res[1].status is res[2].status is ProblemStatus.SOLVED


def test_problem_files(tmp_path: Path) -> None:
    root = tmp_path / "dom" / "pddl_problems"
    for level, names in {"hard": ["h.pddl"], "basic": ["p10.pddl", "p9.pddl", "p1.pddl", "x.txt"],
                         "intermediate": []}.items():
        (root / level).mkdir(parents=True)
        for n in names:
            (root / level / n).write_text("")
    got = problem_files(tmp_path / "dom")  # finds pddl_problems/
    assert list(got) == ["basic", "intermediate", "hard"]
    assert [p.name for p in got["basic"]] == ["p1.pddl", "p9.pddl", "p10.pddl"]
    assert problem_files({"hard": [root / "hard" / "h.pddl"], "basic": root / "basic"}) == {
        "basic": got["basic"], "hard": got["hard"]}
    with pytest.raises(EvaluationError, match="no such file"):
        problem_files({"basic": tmp_path / "missing"})
    with pytest.raises(EvaluationError, match="no level subfolders"):
        problem_files(root / "basic")
    with pytest.raises(EvaluationError, match="unknown planner"):
        evaluate(BW / "domain.hddl", root, planner="fast-downward")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("blocksworld_hard_openai_noTask_noExample.hddl",
         ("blocksworld", "hard", "openai", "noTask", "noExample")),
        ("blocksworld_intermediate_gemini_withTask_noExample.hddl",
         ("blocksworld", "intermediate", "gemini", "withTask", "noExample")),
        ("blocksworld_null_claude_noTask_noExample.hddl",
         ("blocksworld", "null", "claude", "noTask", "noExample")),
        ("overcooked_basic_openai_withTask_withExample.hddl",
         ("overcooked", "basic", "openai", "withTask", "withExample")),
        ("my_domain_basic_gpt-4o_withTask_withExample.hddl",
         ("my_domain", "basic", "gpt-4o", "withTask", "withExample")),
        ("bw_null_local_qwen_noTask_noExample.hddl", ("bw", "null", "local_qwen", "noTask",
                                                     "noExample")),
    ],
)
def test_parse_output_name(name: str, expected: tuple[str, ...]) -> None:
    parsed = parse_output_name(name)
    assert parsed is not None
    domain, f = parsed
    assert (domain, f["visual"], f["model"], f["tasks"], f["example"]) == expected


@pytest.mark.parametrize("name", ["domain.hddl", "bw_null_claude_noTask.hddl",
                                  "bw_weird_claude_noTask_noExample.hddl",
                                  "bw_null_noTask_noExample.hddl"])
def test_parse_output_name_rejects(name: str) -> None:
    assert parse_output_name(name) is None


def test_discover_domain_files(tmp_path: Path) -> None:
    d = tmp_path / "bw"
    (d / "pddl_problems" / "basic").mkdir(parents=True)
    (d / "bw_domain.pddl").write_text("")
    (d / "bw_predefined_tasks.pddl").write_text("")
    assert discover_domain_files(d) == (d / "bw_predefined_tasks.pddl", d / "bw_domain.pddl")
    assert discover_domain_files(d / "pddl_problems") == (d / "bw_predefined_tasks.pddl",
                                                          d / "bw_domain.pddl")
    assert discover_domain_files(tmp_path) == (None, None)


def test_journal_skips_a_torn_line(tmp_path: Path) -> None:
    p = tmp_path / "j.jsonl"
    p.write_text(json.dumps({"a": 1}) + "\n" + '{"b": ')
    assert read_jsonl(p) == [{"a": 1}]
    assert read_jsonl(tmp_path / "none.jsonl") == []


@pytest.mark.corpus
def test_study_flawed_problems_are_reported(tmp_path: Path) -> None:
    """With ``strict_problems``, the study's Overcooked problems that use undeclared objects are
    flawed (located H940), not failures of the domain; this generated domain is invalid, so
    nothing is planned."""
    from conftest import require_corpora

    v = require_corpora() / "vision2htn"
    oc = v / "planning_files" / "overcooked"
    ev = evaluate(v / "outputs-sample" / "overcooked_null_claude_noTask_noExample.hddl",
                  oc / "pddl_problems", pddl_domain=oc / "overcooked_domain.pddl", jobs=2,
                  timeout=None, max_nodes=BUDGET, strict_problems=True)
    assert not ev.domain.valid and ev.domain.n_tasks == 10 and ev.domain.n_methods == 18
    assert {d.code for d in ev.domain.diagnostics if d.severity == "error"} == {"H203"}
    flawed = [r for r in ev.results if r.status is ProblemStatus.FLAWED_PROBLEM]
    assert sorted(r.name for r in flawed) == [
        "prob_onion_3loc_2connect_2pot_forced_collab",
        "prob_onion_tomato_3loc_2connect_2pot_3recipes",
        "prob_onion_tomato_3loc_3agents_3recipes",
        "prob_onion_tomato_5loc_2connect_2pot_3recipes"]
    for r in flawed:
        d = r.diagnostics[0]
        assert d.code == "H940" and d.file == r.problem and d.line and d.column
    assert {r.status for r in ev.results} - {ProblemStatus.FLAWED_PROBLEM} == {
        ProblemStatus.INVALID_DOMAIN}
    assert ev.success == {"basic": 0.0, "intermediate": 0.0, "hard": None}


def _panda_installed() -> bool:
    from hddl.backends import panda

    return all(f() is not None for f in (panda.find_parser, panda.find_grounder,
                                         panda.find_engine))


@pytest.mark.live
def test_verdicts_agree_with_panda(tmp_path: Path) -> None:
    """The embedded planner and PANDA, on the very same goal problems, give the same definitive
    verdicts (solved / unsolvable); every PANDA plan is verified by our verifier."""
    if not _panda_installed():
        pytest.skip("needs PANDA (pandaPIparser, pandaPIgrounder, pandaPIengine on PATH)")
    root = _basic(tmp_path, ("tower-of-three", "reverse-three", "unstack-all", "two-pairs"))
    kw = {"tasks": BW / "tasks.pddl", "pddl_domain": BW / "domain.pddl", "jobs": 2}
    embedded = evaluate(BW / "domain.hddl", root, planner="embedded", timeout=None,  # type: ignore[arg-type]
                        max_nodes=BUDGET, **kw)
    # PANDA has only a wall clock: a generous one (these problems take it well under 1 s)
    panda = evaluate(BW / "domain.hddl", root, planner="panda", timeout=300, **kw)  # type: ignore[arg-type]
    definitive = {ProblemStatus.SOLVED, ProblemStatus.UNSOLVABLE}
    for a, b in zip(embedded.results, panda.results, strict=True):
        assert a.problem == b.problem and b.planner == "panda"
        if a.status in definitive and b.status in definitive:
            assert a.status is b.status, a.name
    assert panda.success_rate("basic") == embedded.success_rate("basic") == 1.0
