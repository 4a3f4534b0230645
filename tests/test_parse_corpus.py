"""Every corpus file parses: one case per file of IPC 2020 (all .hddl, and the feature-test
plans), vision2htn/planning_files and vision2htn/outputs-sample.

The case list is collected at import time from HDDL_CORPORA; without it a single case skips
with the reason (or fails under HDDL_REQUIRE_CORPORA=1).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import hddl
from conftest import corpora_root, require_corpora
from hddl.parsing import load
from hddl.parsing.plan import load_plan

pytestmark = pytest.mark.corpus


def _collect() -> list[str]:
    root = corpora_root()
    if root is None:
        return []
    files = [p for p in (root / "ipc2020").rglob("*.hddl")]
    files += [p for p in (root / "ipc2020").rglob("plans/*") if p.is_file()]
    for sub in ("vision2htn/planning_files", "vision2htn/outputs-sample"):
        files += [p for p in (root / sub).rglob("*") if p.is_file()]
    return sorted({str(p.relative_to(root)) for p in files})


CASES = _collect()


def _is_plan(rel: str) -> bool:
    return "/plans/" in rel


@pytest.mark.parametrize("rel", CASES or ["<no corpora>"])
def test_corpus_file_parses(rel: str) -> None:
    root = require_corpora()
    path = root / rel
    if _is_plan(rel):
        plan, report = load_plan(path)
        assert plan is not None and report.ok, report.to_text()
        assert plan.roots, "a feature-test plan has a root"
        return
    parsed = load(path)
    node = parsed.node
    if rel.endswith("overcooked/overcooked_predefined_tasks.pddl"):
        # the file's `:parameter` typo: recovered with a located warning
        assert [(d.code, d.span.line, d.span.column) for d in parsed.report] == [("H006", 44, 5)]
        assert isinstance(node, hddl.TaskAnnotations)
        get_to = node.task("t-get-to")
        assert get_to is not None and [p.name for p in get_to.parameters] == ["?a", "?l"]
        return
    assert parsed.report.ok and not parsed.report.warnings, parsed.report.to_text()
    assert node is not None
    _sane(rel, node, path)


def _sane(rel: str, node: object, path: Path) -> None:
    if isinstance(node, hddl.Domain):
        assert "problem" not in path.name.lower(), rel
        assert node.name
        assert node.actions or node.methods, "a domain declares actions or methods"
        if node.methods:
            assert node.tasks, "a domain with methods declares compound tasks"
            assert all(node.task(m.task) is not None for m in node.methods), "method heads are tasks"
    elif isinstance(node, hddl.Problem):
        assert node.domain
        assert node.init or node.htn is not None, "a problem has an initial state or network"
        if rel.startswith("ipc2020"):
            assert node.htn is not None and (node.htn.network.subtasks or node.goal is not None)
        else:
            assert node.init and node.goal is not None
    elif isinstance(node, hddl.TaskAnnotations):
        assert node.tasks and all(t.effect is not None for t in node.tasks)
    else:  # pragma: no cover
        raise AssertionError(f"unexpected node {type(node).__name__}")
