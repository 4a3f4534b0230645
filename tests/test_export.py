"""JSON export of AST nodes (hddl.to_dict / hddl.to_json, and `hddl parse --json`)."""

from __future__ import annotations

import json
from pathlib import Path

import hddl
from conftest import EXAMPLES


def test_domain_export_names_kinds_and_keeps_source_order() -> None:
    d = hddl.parse_domain(EXAMPLES / "blocksworld" / "domain.hddl")
    data = json.loads(hddl.to_json(d))
    assert data["kind"] == "Domain" and data["name"] == d.name
    assert [a["name"] for a in data["actions"]] == [a.name for a in d.actions]
    method = data["methods"][0]
    assert method["kind"] == "Method" and method["network"]["kind"] == "TaskNetwork"
    assert "span" not in json.dumps(data)  # spans only on request


def test_spans_on_request_locate_nodes() -> None:
    path = EXAMPLES / "blocksworld" / "domain.hddl"
    d = hddl.parse_domain(path)
    data = hddl.to_dict(d, spans=True)
    first = data["actions"][0]
    assert first["span"]["file"] == str(path)
    assert first["span"]["line"] == d.actions[0].span.line  # type: ignore[union-attr]


def test_parse_command_prints_the_same_json(tmp_path: Path, capsys: object) -> None:
    from hddl.cli import main

    f = EXAMPLES / "blocksworld" / "problems" / "basic" / "two-pairs.pddl"
    assert main(["parse", str(f), "--json"]) == 0
    out = capsys.readouterr().out  # type: ignore[attr-defined]
    assert json.loads(out) == json.loads(hddl.to_json(hddl.parse_problem(f)))
