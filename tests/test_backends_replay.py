"""The adapters against the real tools' recorded output (issue 12).

Stand-ins replay ``$HDDL_CORPORA/../backends/transcripts`` byte for byte, with argv checked
(``tests/replay_tool.py``), so every mapping is tested on what pandaPIparser, pandaPIgrounder,
pandaPIengine and hddl_analyzer really print; the live tests run the shipped pandaPIparser
(``../shared/backends/panda``, on PATH in CI) on the same cases and assert the same findings.
"""

from __future__ import annotations

import json
import os
import stat
import sys
from pathlib import Path
from typing import Any

import pytest

import hddl
from conftest import live_panda_parser, require_transcripts
from hddl.backends import hddl_parser, panda
from hddl.backends.combine import combine
from hddl.backends.panda import Verdict
from hddl.backends.process import RunResult, RunStatus
from hddl.planner.result import PlanStatus

TOOLS = ("pandaPIparser", "pandaPIgrounder", "pandaPIengine", "hddl_analyzer")
REPLAY = Path(__file__).with_name("replay_tool.py")


class Replay:
    """The four stand-ins for one case, and the log of their calls."""

    def __init__(self, case: Path, tmp: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        self.case, self.log = case, tmp / "calls.jsonl"
        bin_dir = tmp / "replay-bin"
        bin_dir.mkdir(exist_ok=True)
        for tool in TOOLS:
            exe = bin_dir / tool
            exe.write_text(
                f"#!{sys.executable}\nimport sys\nsys.path.insert(0, {str(REPLAY.parent)!r})\n"
                "from replay_tool import main\nmain()\n"
            )
            exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
        monkeypatch.setenv("HDDL_REPLAY_CASE", str(case))
        monkeypatch.setenv("HDDL_REPLAY_LOG", str(self.log))
        monkeypatch.setenv("HDDL_PANDA_PARSER", str(bin_dir / "pandaPIparser"))
        monkeypatch.setenv("HDDL_PANDA_GROUNDER", str(bin_dir / "pandaPIgrounder"))
        monkeypatch.setenv("HDDL_PANDA_ENGINE", str(bin_dir / "pandaPIengine"))
        monkeypatch.setenv("HDDL_ANALYZER", str(bin_dir / "hddl_analyzer"))

    def calls(self) -> list[dict[str, Any]]:
        if not self.log.is_file():
            return []
        return [json.loads(x) for x in self.log.read_text().splitlines()]

    def transcripts(self) -> list[str]:
        """The recordings that answered, in call order; fails on any call without one."""
        out = []
        for c in self.calls():
            assert not c["problems"], c
            out.append(c["transcript"])
        return out


def _case(name: str) -> Path:
    case = require_transcripts() / name
    assert case.is_dir(), f"transcript case {name} is missing"
    return case


@pytest.fixture
def replay(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Any:
    def make(name: str) -> Replay:
        return Replay(_case(name), tmp_path, monkeypatch)

    return make


def _view(report: hddl.Report) -> list[tuple[str, int | None, str | None, str]]:
    return [(d.code, d.span.line if d.span else None, d.context, d.message) for d in report]


# ------------------------------------------------------------------------ pandaPIparser (check)

#: case -> findings (code, line, context, a part of the message); [] means accepted silently
PARSE_CASES: dict[str, list[tuple[str, int | None, str, str]]] = {
    "valid-small": [],
    "subtask-arity": [],  # PANDA accepts a subtask of the wrong arity
    "undefined-object": [],  # ... and an undefined object in :htn
    "unreachable-goal": [],
    "unsolvable": [],
    "unsolvable-goal-conflict": [],
    "empty-task": [],
    "empty-task-no-htn": [],
    "timeout": [],
    "ipc-two-snake": [],
    "ipc-two-transport-po": [],
    "analyzer-warning-no-refinement": [],
    "analyzer-warning-unused-action": [],
    "undeclared-subtask": [("H950", 17, "method m-deliver", "There is no declaration of the subtask fly-to")],
    "method-head-arity": [("H950", 17, "method m-deliver", "abstract task deliver has 2 arguments, but 1 are given")],
    "undeclared-predicate": [("H950", 38, "action drive", 'has the predicate "fuelled"')],
    "syntax-missing-paren": [("H952", 46, "pandaPIparser", "unexpected KEY_EFFECT, expecting '(' or ')'")],
    "syntax-garbage": [("H952", 26, "pandaPIparser", "unexpected NAME, expecting '(' or ')'")],
}


def _check_expectations(report: hddl.Report, expected: list[tuple[str, int | None, str, str]]) -> None:
    got = _view(report)
    assert len(got) == len(expected), report.to_text()
    for (code, line, context, message), (ecode, eline, econtext, part) in zip(got, expected, strict=True):
        assert (code, line, context) == (ecode, eline, econtext), report.to_text()
        assert part in message, message
    for d in report:
        for noise in ("configured as follows", "Colors in output", "Parsing ", "\x1b", "likely a modelling error", "Exiting"):
            assert noise not in d.message, d.message


@pytest.mark.parametrize("name", sorted(PARSE_CASES))
def test_parser_findings_from_the_real_output(name: str, replay: Any) -> None:
    r = replay(name)
    case = r.case
    report = panda.check(case / "domain.hddl", case / "problem.hddl")
    _check_expectations(report, PARSE_CASES[name])
    assert r.transcripts() == [next(p.name for p in sorted(case.glob("*-pandaPIparser-parse.json")))]


def test_parser_declarations_are_where_the_case_says(replay: Any) -> None:
    """The lines in PARSE_CASES are the declarations' lines in the case files."""
    for name, expected in PARSE_CASES.items():
        lines = (_case(name) / "domain.hddl").read_text().splitlines()
        for _code, line, context, _part in expected:
            if line is not None and context != "pandaPIparser":
                kind, decl = context.split()
                assert f"(:{kind} {decl}" in lines[line - 1], (name, lines[line - 1])


def test_parser_cannot_open_a_file(replay: Any) -> None:
    r = replay("missing-file")
    report = panda.check(r.case / "domain.hddl", r.case / "no-such-problem.hddl")
    assert report.codes() == ["H960"] and "no-such-problem.hddl" in report.diagnostics[0].message
    assert r.transcripts() == ["01-pandaPIparser-parse-missing-problem.json"]


def test_a_finding_both_validators_report_is_shown_once(replay: Any) -> None:
    r = replay("undeclared-subtask")
    d, p = r.case / "domain.hddl", r.case / "problem.hddl"
    native = hddl.validate(d, p)
    both = combine(native, panda.check(d, p))
    [err] = both.errors
    assert err.code == "H115" and err.message.endswith("(also reported by pandaPIparser)")
    assert len(both.errors) == len(native.errors)


@pytest.mark.live
@pytest.mark.parametrize("name", sorted(PARSE_CASES))
def test_live_parser_gives_the_same_findings(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    exe = live_panda_parser()
    case = _case(name)
    monkeypatch.setenv("HDDL_PANDA_PARSER", exe)
    live = panda.check(case / "domain.hddl", case / "problem.hddl", timeout=120)
    _check_expectations(live, PARSE_CASES[name])
    Replay(case, tmp_path, monkeypatch)
    assert _view(panda.check(case / "domain.hddl", case / "problem.hddl")) == _view(live)


# ------------------------------------------------------------------------ pandaPIparser -v

#: case, plan file, verdict, a part of the message or details
VERIFY_CASES = [
    ("valid-small", "plan.txt", Verdict.VALID, "true"),
    ("ipc-two-snake", "plan.txt", Verdict.VALID, "true"),
    ("ipc-two-transport-po", "plan.txt", Verdict.VALID, "true"),
    ("plan-invalid", "plan-bad-argument.txt", Verdict.INVALID, "Task with id=23 has no matchings for its subtasks."),
    ("plan-invalid", "plan-wrong-order.txt", Verdict.INVALID, "The method enforces 4 < 5"),
    ("unsolvable", "plan.txt", Verdict.UNKNOWN, "No plan provided"),  # a wrong empty plan
    ("empty-task", "plan.txt", Verdict.UNKNOWN, "No plan provided"),  # a right empty plan
    ("subtask-arity", "plan.txt", Verdict.ERROR, "SIGSEGV"),
]


def _verify_case(name: str, plan: str) -> panda.VerifyResult:
    case = _case(name)
    return panda.verify(case / "domain.hddl", case / "problem.hddl", case / plan, timeout=120)


@pytest.mark.parametrize(("name", "plan", "verdict", "part"), VERIFY_CASES)
def test_verifier_verdicts_from_the_real_output(name: str, plan: str, verdict: Verdict, part: str, replay: Any) -> None:
    r = replay(name)
    got = _verify_case(name, plan)
    assert got.verdict is verdict, got
    assert part in got.message + " ".join(got.details)
    assert len(r.transcripts()) == 1


def test_verifier_exit_1_for_a_missing_file_is_no_verdict() -> None:
    rec = json.loads((_case("missing-file") / "02-pandaPIparser-verify-missing-plan.json").read_text())
    r = RunResult(RunStatus.OK, rec["returncode"], rec["stdout"], rec["stderr"], 0.1)
    got = panda.parse_verification(r)
    assert rec["returncode"] == 1 and got.verdict is Verdict.ERROR and "Unable to open" in got.message


def test_verifier_is_never_called_without_its_plan(replay: Any) -> None:
    r = replay("missing-file")
    got = panda.verify(r.case / "domain.hddl", r.case / "problem.hddl", r.case / "no-such-plan.txt")
    assert got.verdict is Verdict.ERROR and r.calls() == []


@pytest.mark.live
@pytest.mark.parametrize(("name", "plan", "verdict", "part"), VERIFY_CASES)
def test_live_verifier_gives_the_same_verdicts(name: str, plan: str, verdict: Verdict, part: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HDDL_PANDA_PARSER", live_panda_parser())
    got = _verify_case(name, plan)
    assert got.verdict is verdict, got
    assert part in got.message + " ".join(got.details)


# ------------------------------------------------------------------------ the planning chain

#: case -> (status, a part of the message, the recordings that must answer, in order)
PLAN_CASES: dict[str, tuple[PlanStatus, str, list[str]]] = {
    "valid-small": (PlanStatus.SOLVED, "", ["01", "03", "04", "05"]),
    "ipc-two-snake": (PlanStatus.SOLVED, "", ["01", "02", "03", "04"]),
    "ipc-two-transport-po": (PlanStatus.SOLVED, "", ["01", "02", "03", "04"]),
    "subtask-arity": (PlanStatus.SOLVED, "", ["01", "03", "04", "05"]),
    "empty-task": (PlanStatus.SOLVED, "", ["01", "02", "03", "04"]),
    # the engine is never started on the grounder's empty output (it would abort with bad_alloc)
    "unreachable-goal": (PlanStatus.UNSOLVABLE, "Goal is unreachable", ["01", "02"]),
    "unsolvable": (PlanStatus.UNSOLVABLE, "proven unsolvable", ["01", "02", "03"]),
    "unsolvable-goal-conflict": (PlanStatus.UNSOLVABLE, "proven unsolvable", ["01", "02", "03"]),
    "undefined-object": (PlanStatus.UNSOLVABLE, "proven unsolvable", ["01", "03", "04"]),
    "empty-task-no-htn": (PlanStatus.ERROR, "pandaPIengine crashed (SIGSEGV)", ["01", "02", "03"]),
    "timeout": (PlanStatus.TIMEOUT, "search time limit (-t 1)", ["01", "02", "03"]),
}


@pytest.mark.parametrize("name", sorted(PLAN_CASES))
def test_chain_statuses_from_the_real_output(name: str, replay: Any) -> None:
    status, part, answered = PLAN_CASES[name]
    r = replay(name)
    seconds = 1 if name == "timeout" else 60
    result = panda.plan(r.case / "domain.hddl", r.case / "problem.hddl", timeout=600, search_seconds=seconds)
    assert result.status is status, result.message
    assert part in result.message
    assert [t[:2] for t in r.transcripts()] == answered
    if status is PlanStatus.SOLVED:
        assert result.plan is not None
        expected = hddl.parse_plan((r.case / "plan.txt").read_text() + "<==\n")
        assert result.plan == expected
        d, p = hddl.parse_domain(r.case / "domain.hddl"), hddl.parse_problem(r.case / "problem.hddl")
        if name != "subtask-arity":  # PANDA "solves" that ill-formed model; hddl.verify does not
            assert hddl.verify(d, p, result.plan).ok, hddl.verify(d, p, result.plan).to_text()


def test_chain_never_converts_without_a_plan(replay: Any) -> None:
    r = replay("unsolvable")
    panda.plan(r.case / "domain.hddl", r.case / "problem.hddl", timeout=600, search_seconds=60)
    assert not any(c["argv"][:1] == ["-c"] for c in r.calls())


def test_chain_deadline_is_wall_clock(replay: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """-t counts search seconds only: an engine still busy at the deadline is stopped."""
    replay("valid-small")
    hang = tmp_path / "hang-engine"
    hang.write_text(f"#!{sys.executable}\nimport time\ntime.sleep(600)\n")
    hang.chmod(0o755)
    monkeypatch.setenv("HDDL_PANDA_ENGINE", str(hang))
    case = _case("valid-small")
    # the deadline leaves the replayed parser and grounder ample time on a loaded machine, so
    # it is the engine that it stops
    result = panda.plan(case / "domain.hddl", case / "problem.hddl", timeout=10, search_seconds=60)
    assert result.status is PlanStatus.TIMEOUT and "pandaPIengine" in result.message


# ------------------------------------------------------------------------ hddl_analyzer

ANALYZER_CASES: dict[str, list[tuple[str, int | None, str]]] = {
    "valid-small": [],
    "analyzer-warning-unused-action": [],
    "unreachable-goal": [],
    "analyzer-warning-no-refinement": [("H956", 16, "compound task patrol does not have a primitive refinement")],
    "undeclared-subtask": [("H955", 23, "subtask fly-to is not defined")],
    "undeclared-predicate": [("H955", 40, "predicate fuelled is not defined")],
    "subtask-arity": [("H955", None, "Task get-to takes 2 parameters, but 1 are given")],
    "syntax-garbage": [("H955", 26, "but found 'Identifier banana'")],
    "undefined-object": [("H955", 11, "object crate9 is not defined")],
    "method-head-arity": [("H955", None, "Task deliver takes 1 parameters, but 2 are given")],
    "syntax-missing-paren": [("H955", 46, "but found 'Keyword :effect'")],
    "unsolvable": [],
    "empty-task-no-htn": [],
    "ipc-two-snake": [],
}


@pytest.mark.parametrize("name", sorted(ANALYZER_CASES))
def test_analyzer_findings_from_the_real_output(name: str, replay: Any) -> None:
    r = replay(name)
    report = hddl_parser.check(r.case / "domain.hddl", r.case / "problem.hddl")
    got = [(d.code, d.span.line if d.span else None, d.message) for d in report]
    expected = ANALYZER_CASES[name]
    assert [g[:2] for g in got] == [e[:2] for e in expected], report.to_text()
    for g, e in zip(got, expected, strict=True):
        assert e[2] in g[2] and "\x1b" not in g[2]
    if name == "undefined-object":  # line 11 of the problem, where crate9 is
        assert report.diagnostics[0].span is not None and report.diagnostics[0].span.file == str(r.case / "problem.hddl")
    assert len(r.transcripts()) == 1


def test_analyzer_missing_file_and_panic_are_tool_failures(replay: Any) -> None:
    r = replay("missing-file")
    report = hddl_parser.check(r.case / "domain.hddl", r.case / "no-such-problem.hddl")
    assert report.codes() == ["H960"] and "os error 2" in report.diagnostics[0].message
    rec = json.loads((_case("undeclared-subtask") / "04-hddl_analyzer-metadata.json").read_text())
    res = RunResult(RunStatus.OK, rec["returncode"], rec["stdout"], rec["stderr"], 0.1)
    [d] = hddl_parser.diagnostics(res, {})
    assert rec["returncode"] == 101 and d.code == "H960" and "fly-to not found" in d.message


def test_replay_refuses_an_unrecorded_call(replay: Any) -> None:
    """The stand-ins are strict: a call the tool was never recorded making is not answered."""
    r = replay("valid-small")
    report = panda.check(r.case / "domain.hddl")  # a generated problem: never recorded
    assert report.codes() == ["H950"] and r.calls()[0]["problems"]
    assert os.path.exists(r.log)


@pytest.mark.live
def test_live_parser_on_asts_and_domain_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """ASTs are written with hddl.dumps; a domain alone gets a generated problem."""
    monkeypatch.setenv("HDDL_PANDA_PARSER", live_panda_parser())
    case = _case("undeclared-subtask")
    report = panda.check(hddl.load(case / "domain.hddl").node, hddl.parse_problem(case / "problem.hddl"))
    [d] = report.diagnostics
    assert d.code == "H950" and d.context == "method m-deliver" and "fly-to" in d.message
    assert d.span is not None and "(:method m-deliver" in report.sources["<domain>"].line_text(d.span.line)
    assert panda.check(_case("valid-small") / "domain.hddl").diagnostics == []
    assert panda.check(hddl.parse_domain(_case("ipc-two-snake") / "domain.hddl")).diagnostics == []


def test_the_same_undeclared_subtask_in_two_methods_is_two_findings() -> None:
    """The recorded stderr of undeclared-subtask, with its method lines repeated for a second
    method: one finding per method, each saying what is wrong (not "declared with 0 parameters")."""
    rec = json.loads((_case("undeclared-subtask") / "01-pandaPIparser-parse.json").read_text())
    lines = rec["stderr"].splitlines()
    second = [x.replace("m-deliver", "m-other") for x in lines if x.startswith("Method m-deliver")]
    diags = panda.parse_messages(rec["stdout"] + "\n".join([*lines, *second]) + "\n", {}, failed=True)
    assert [(d.context, d.message) for d in diags] == [
        ("method m-deliver", "pandaPIparser: There is no declaration of the subtask fly-to in the input"),
        ("method m-other", "pandaPIparser: There is no declaration of the subtask fly-to in the input"),
    ]


def test_both_tools_and_the_native_validator_name_one_finding_once(replay: Any) -> None:
    r = replay("undeclared-subtask")
    d, p = r.case / "domain.hddl", r.case / "problem.hddl"
    report = combine(combine(hddl.validate(d, p), panda.check(d, p)), hddl_parser.check(d, p))
    [err] = report.errors
    assert err.code == "H115" and err.message.endswith("(also reported by pandaPIparser, hddl_analyzer)")


@pytest.mark.live
def test_live_parser_drops_its_own_top_method(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a duplicate task PANDA also complains about "__top_method", its own compiled
    initial network: only the real finding is reported, on the declaration."""
    monkeypatch.setenv("HDDL_PANDA_PARSER", live_panda_parser())
    text = (_case("valid-small") / "domain.hddl").read_text()
    i = text.index("(:task deliver")
    twice = text[:i] + "(:task deliver :parameters (?p - package))\n  " + text[i:]
    report = panda.check(twice)
    assert [(d.code, d.context) for d in report] == [("H950", "task deliver")], report.to_text()
    assert "Duplicate abstract task deliver" in report.diagnostics[0].message
    assert not any("__top" in d.message for d in report)
