"""``hddl check``: compiler-style output, JSON, exit status 0/1/2, external backends."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from test_backends_replay import replay  # noqa: F401  (fixture)

from hddl.cli import main

FIXTURES = Path(__file__).parent / "fixtures" / "validate"


def test_clean_domain_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(FIXTURES / "h201-ok.hddl"), str(FIXTURES / "h201-ok.problem.hddl")]) == 0
    out = capsys.readouterr().out
    assert "0 error(s)" in out


def test_errors_exit_1_with_caret_lines(capsys: pytest.CaptureFixture[str]) -> None:
    path = FIXTURES / "many-errors-one-file.hddl"
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert f"{path}:18:35: error[H201]: predicate 'on' takes 2 arguments, but 1 is given" in out
    assert "   18 |" in out and "^~~~~~~" in out
    assert "5 error(s)" in out.splitlines()[-1]


def test_json_format(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(FIXTURES / "h114-undefined-predicate.hddl"), "--format", "json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] is False and data["errors"] == 1
    [d] = [d for d in data["diagnostics"] if d["severity"] == "error"]
    assert d["code"] == "H114" and d["span"]["line"] == 10 and d["hint"]


def test_strict_fails_on_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(FIXTURES / "h205-supertype-argument.hddl")
    assert main(["check", path]) == 0
    assert main(["check", path, "--strict"]) == 1
    capsys.readouterr()


def test_against_and_plan(capsys: pytest.CaptureFixture[str]) -> None:
    stem = FIXTURES / "h804-action-changed"
    assert main(["check", f"{stem}.hddl", "--against", f"{stem}.against.pddl"]) == 1
    assert "error[H804]" in capsys.readouterr().out
    stem = FIXTURES / "h704-ok"
    assert main(["check", f"{stem}.hddl", f"{stem}.problem.hddl", "--plan", f"{stem}.plan"]) == 0
    capsys.readouterr()


def test_usage_and_io_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(tmp_path / "nope.hddl")]) == 2
    err = capsys.readouterr().err
    assert "nope.hddl" in err and "does not exist" in err and "Traceback" not in err
    assert main(["check", str(FIXTURES / "h704-ok.hddl"), "--plan", str(FIXTURES / "h704-ok.plan")]) == 2
    assert "--plan needs a PROBLEM" in capsys.readouterr().err
    assert main(["check", str(tmp_path)]) == 2
    assert "is not a file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["check", "--format", "xml", "d.hddl"])
    assert e.value.code == 2


def test_syntax_error_is_a_finding(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "broken.hddl"
    p.write_text("(define (domain d)\n  (:predicates (p ?x)\n")
    assert main(["check", str(p)]) == 1
    out = capsys.readouterr().out
    assert f"{p}:" in out and "error[H0" in out


def test_external_backends(replay: Any, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:  # noqa: F811
    """pandaPIparser's recorded answer on the undeclared-subtask case (the stand-in replays it,
    argv checked): one H950 on the method; a missing analyzer is a usage error when asked for by
    name and skipped with "all", where the finding both report is shown once."""
    case = replay("undeclared-subtask").case
    monkeypatch.setenv("HDDL_ANALYZER", str(case / "missing-analyzer"))
    d, p = str(case / "domain.hddl"), str(case / "problem.hddl")
    assert main(["check", d, p, "--backend", "panda"]) == 1
    out = capsys.readouterr().out
    assert f"{d}:17:3: error[H950]: pandaPIparser: There is no declaration of the subtask fly-to in the input" in out
    assert out.count("error[") == 1  # the banner and the restatements are not findings
    # the analyzer is missing: asked for explicitly, that is a usage error; with "all" it is skipped
    assert main(["check", d, p, "--backend", "hddl-parser"]) == 2
    assert "hddl_analyzer not found" in capsys.readouterr().err
    assert main(["check", d, p, "--backend", "all"]) == 1
    out = capsys.readouterr().out
    assert "info[H961]" in out and "(also reported by pandaPIparser)" in out and "H950" not in out
