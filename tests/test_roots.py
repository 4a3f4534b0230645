"""Root tasks: marked / top / all / auto, on hand-built domains and on the study's outputs."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

import hddl
from conftest import require_corpora
from hddl.ast import Domain, Method, Subtask, Task, TaskNetwork
from hddl.roots import root_tasks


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


# expected roots per generated domain of the study: marked by name (root_...), by a
# "; ROOT TASK" comment (gemini's), and the tasks no method uses (top)
_SAMPLE_ROOTS: dict[str, dict[str, list[str]]] = {
    "blocksworld_hard_openai_noTask_noExample.hddl": {
        "marked": ["root_relocate_block", "root_clear_and_restack"],
        "top": ["root_relocate_block", "root_clear_and_restack", "put_on_block"],
    },
    "blocksworld_intermediate_gemini_withTask_noExample.hddl": {
        "marked": ["t-Make-On-Table", "t-Make-On"],
        "top": ["t-Make-On-Table", "t-Make-On"],
    },
    "blocksworld_null_claude_noTask_noExample.hddl": {
        "marked": ["root_build_tower_3", "root_build_tower_4"],
        "top": ["root_build_tower_3", "root_build_tower_4"],
    },
    "overcooked_basic_openai_withTask_withExample.hddl": {
        "marked": ["root-serve-dish"],
        "top": ["root-serve-dish", "t-get-item"],
    },
    "overcooked_intermediate_gemini_withTask_noExample.hddl": {
        "marked": ["t-serve-dish"],
        "top": ["t-serve-dish"],
    },
    "overcooked_null_claude_noTask_noExample.hddl": {
        "marked": ["root_deliver_dish"],
        "top": [
            "root_deliver_dish",
            "fetch_ingredient_from_pile",
            "fetch_ingredient_from_table",
            "pass_item_via_table",
        ],
    },
}


def _sample(name: str) -> Domain:
    root = require_corpora()
    return hddl.parse_domain(Path(root) / "vision2htn" / "outputs-sample" / name)


@pytest.mark.corpus
@pytest.mark.parametrize("name", sorted(_SAMPLE_ROOTS))
def test_sample_outputs_roots(name: str) -> None:
    d = _sample(name)
    expected = _SAMPLE_ROOTS[name]
    assert _names(root_tasks(d, "marked")) == expected["marked"]
    assert _names(root_tasks(d, "top")) == expected["top"]
    assert _names(root_tasks(d)) == expected["marked"]
    assert _names(root_tasks(d, "all")) == [t.name for t in d.tasks]


@pytest.mark.corpus
def test_sample_outputs_without_marks_fall_back_to_top() -> None:
    # the same domain with its root marks taken away: auto then means top
    d = _sample("overcooked_intermediate_gemini_withTask_noExample.hddl")
    unmarked = replace(d, tasks=tuple(replace(t, comments=()) for t in d.tasks))
    assert root_tasks(unmarked, "marked") == []
    assert _names(root_tasks(unmarked)) == ["t-serve-dish"]
