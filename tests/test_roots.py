"""Root tasks: marked / top / all / auto, on hand-built domains and on the study's outputs."""

from __future__ import annotations

from pathlib import Path

import pytest

import hddl
from hddl.ast import Domain, Method, Subtask, Task, TaskNetwork
from hddl.roots import root_tasks

from conftest import require_corpora


def _method(name: str, task: str, *subtasks: str) -> Method:
    return Method(name, (), task, (), TaskNetwork(tuple(Subtask(s) for s in subtasks)))


def _names(tasks: list[Task]) -> list[str]:
    return [t.name for t in tasks]


def test_marked_by_name_is_case_insensitive() -> None:
    d = Domain("d", tasks=(Task("a"), Task("ROOT-b"), Task("myRootTask")))
    assert _names(root_tasks(d, "marked")) == ["ROOT-b", "myRootTask"]
    assert _names(root_tasks(d)) == ["ROOT-b", "myRootTask"]


def test_marked_by_comment() -> None:
    d = Domain("d", tasks=(Task("a"), Task("b", comments=("; ROOT TASK",)), Task("c")))
    assert _names(root_tasks(d, "marked")) == ["b"]


def test_top_ignores_tasks_used_as_subtasks() -> None:
    d = Domain(
        "d",
        tasks=(Task("go"), Task("deliver"), Task("fetch")),
        methods=(_method("m1", "deliver", "fetch", "Go"), _method("m2", "fetch", "go")),
    )
    assert _names(root_tasks(d, "top")) == ["deliver"]
    assert _names(root_tasks(d, "auto")) == ["deliver"]


def test_auto_falls_back_to_all_when_every_task_is_a_subtask() -> None:
    d = Domain(
        "d",
        tasks=(Task("a"), Task("b")),
        methods=(_method("m1", "a", "b"), _method("m2", "b", "a")),
    )
    assert root_tasks(d, "top") == []
    assert _names(root_tasks(d, "auto")) == ["a", "b"]
    assert _names(root_tasks(d, "all")) == ["a", "b"]


def test_empty_domain() -> None:
    assert root_tasks(Domain("d")) == []


def test_unknown_mode() -> None:
    with pytest.raises(ValueError, match="unknown root-task mode"):
        root_tasks(Domain("d"), "bottom")


def test_public_api() -> None:
    assert hddl.root_tasks is root_tasks


# expected roots per generated domain of the study (auto mode): marked where the model marked
# them, otherwise the tasks no method uses
_SAMPLE_ROOTS = {
    "blocksworld_hard_openai_noTask_noExample.hddl": ["root_relocate_block", "root_clear_and_restack"],
    "blocksworld_intermediate_gemini_withTask_noExample.hddl": ["t-Make-On-Table", "t-Make-On"],
    "blocksworld_null_claude_noTask_noExample.hddl": ["root_build_tower_3", "root_build_tower_4"],
    "overcooked_basic_openai_withTask_withExample.hddl": ["root-serve-dish"],
}


def _sample(name: str) -> Domain:
    root = require_corpora()
    path = Path(root) / "vision2htn" / "outputs-sample" / name
    return hddl.parse_domain(path.read_text(), str(path))  # type: ignore[no-any-return]


@pytest.mark.corpus
@pytest.mark.parametrize("name", sorted(_SAMPLE_ROOTS))
def test_sample_outputs_auto_roots(name: str) -> None:
    d = _sample(name)
    assert _names(root_tasks(d)) == _SAMPLE_ROOTS[name]
    assert _names(root_tasks(d, "marked")) == _SAMPLE_ROOTS[name]


@pytest.mark.corpus
@pytest.mark.parametrize(
    "name",
    [
        "overcooked_intermediate_gemini_withTask_noExample.hddl",
        "overcooked_null_claude_noTask_noExample.hddl",
    ],
)
def test_sample_outputs_modes_are_consistent(name: str) -> None:
    d = _sample(name)
    all_ = root_tasks(d, "all")
    assert _names(all_) == [t.name for t in d.tasks]
    marked, top = root_tasks(d, "marked"), root_tasks(d, "top")
    expected = marked or top or all_
    assert root_tasks(d, "auto") == expected
    used = {s.task.casefold() for m in d.methods for s in m.subtasks}
    assert all(t.name.casefold() not in used for t in top)
